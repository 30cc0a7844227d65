"""What a result was measured on: hardware, software and the machine's copy bandwidth.

Everything here is read-only and hostname-free: a result names its machine by a label
built from the CPU model and core count (and the GPU), never by its host name.
"""

from __future__ import annotations

import importlib.util
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

MIB = 1 << 20
COPY_BYTES = 512 * MIB  # per array: beyond any last-level cache (some VMs report 300 MB)
COPY_REPEATS = 5
GPU_COPY_BYTES = 1024 * MIB


# --- CPU and memory ---------------------------------------------------------------
def available_cores() -> int:
    """Logical CPUs this process may run on (what rayon's default pool uses)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _cpuinfo() -> list[dict[str, str]]:
    path = Path("/proc/cpuinfo")
    if not path.exists():  # pragma: no cover - not Linux
        return []
    blocks = []
    for block in path.read_text().split("\n\n"):
        entry = {}
        for line in block.splitlines():
            key, sep, value = line.partition(":")
            if sep:
                entry[key.strip()] = value.strip()
        if entry:
            blocks.append(entry)
    return blocks


def _meminfo_bytes(key: str) -> int | None:
    path = Path("/proc/meminfo")
    if not path.exists():  # pragma: no cover - not Linux
        return None
    for line in path.read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024  # the file says kB, meaning KiB
    return None


def _cgroup_cpu_limit() -> float | None:
    """CPUs allowed by a cgroup v2 quota (containers), or None when unlimited."""
    path = Path("/sys/fs/cgroup/cpu.max")
    try:
        quota, period = path.read_text().split()
    except (OSError, ValueError):
        return None
    if quota == "max":
        return None
    return int(quota) / int(period)


def cpu_info() -> dict[str, object]:
    blocks = _cpuinfo()
    first = blocks[0] if blocks else {}
    cores = {(b.get("physical id"), b.get("core id")) for b in blocks if "core id" in b}
    flags = set(first.get("flags", "").split())
    return {
        "model": first.get("model name") or platform.processor() or "unknown",
        "logical_cpus": os.cpu_count(),
        "available_cpus": available_cores(),
        "physical_cores": len(cores) or None,
        "sockets": len({b.get("physical id") for b in blocks if "physical id" in b}) or None,
        "cgroup_cpu_limit": _cgroup_cpu_limit(),
        "cache": first.get("cache size"),
        "simd": sorted(flags & {"sse4_2", "avx", "avx2", "fma", "avx512f", "neon", "asimd"}),
        "arch": platform.machine(),
        "memory_bytes": _meminfo_bytes("MemTotal"),
    }


# --- GPU --------------------------------------------------------------------------
def _nvidia_smi() -> dict[str, object] | None:
    exe = shutil.which("nvidia-smi")
    if exe is None:
        return None
    query = "name,driver_version,memory.total,clocks.max.sm,clocks.max.mem"
    try:
        out = subprocess.run(
            [exe, f"--query-gpu={query}", "--format=csv,noheader,nounits"],
            capture_output=True,
            text=True,
            timeout=20,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    lines = [line for line in out.splitlines() if line.strip()]
    if not lines:
        return None
    name, driver, mem_mib, sm_mhz, mem_mhz = (f.strip() for f in lines[0].split(","))
    return {
        "name": name,
        "driver": driver,
        "memory_bytes": int(float(mem_mib)) * MIB if mem_mib.replace(".", "").isdigit() else None,
        "max_sm_clock_mhz": sm_mhz,
        "max_mem_clock_mhz": mem_mhz,
        "count": len(lines),
    }


def _cupy_device() -> dict[str, object] | None:
    try:
        import cupy
    except Exception:  # noqa: BLE001 - any import failure means "no CuPy here"
        return None
    try:
        rt = cupy.cuda.runtime
        props = rt.getDeviceProperties(0)
        name = props["name"]
        return {
            "name": name.decode() if isinstance(name, bytes) else str(name),
            "compute_capability": f"{props['major']}.{props['minor']}",
            "multiprocessors": props["multiProcessorCount"],
            "memory_bytes": props["totalGlobalMem"],
            "cuda_runtime": rt.runtimeGetVersion(),
            "cuda_driver_api": rt.driverGetVersion(),
            "count": rt.getDeviceCount(),
        }
    except Exception:  # noqa: BLE001 - no device, no driver: no GPU to report
        return None


def gpu_info() -> dict[str, object] | None:
    """The first GPU as nvidia-smi and CuPy see it, or None when there is none."""
    smi = _nvidia_smi()
    dev = _cupy_device()
    if smi is None and dev is None:
        return None
    info: dict[str, object] = {}
    info.update(dev or {})
    info.update(smi or {})  # nvidia-smi's name and driver string are the familiar ones
    return info


# --- software ---------------------------------------------------------------------
def _command_version(*cmd: str) -> str | None:
    exe = shutil.which(cmd[0])
    if exe is None:
        return None
    try:
        out = subprocess.run(
            [exe, *cmd[1:]], capture_output=True, text=True, timeout=10, check=True
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return out.strip().splitlines()[0] if out.strip() else None


def _git_revision() -> dict[str, object] | None:
    here = Path(__file__).resolve().parent
    exe = shutil.which("git")
    if exe is None:
        return None
    try:
        rev = subprocess.run(
            [exe, "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            [exe, "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": rev, "dirty": bool(dirty)}


def _engine_info() -> dict[str, object] | None:
    """The native engine's own version and the vector instructions it was built for."""
    try:
        from .. import _core
    except ImportError:
        return None
    simd = getattr(_core, "simd_level", None)
    return {"version": getattr(_core, "__version__", None), "simd": simd() if simd else None}


def software_info() -> dict[str, object]:
    import softbody

    cupy_version = None
    if importlib.util.find_spec("cupy") is not None:
        try:
            import cupy

            cupy_version = cupy.__version__
        except Exception:  # noqa: BLE001 - a CuPy that fails to load has no version to report
            pass
    return {
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "numpy": np.__version__,
        "softbody": softbody.__version__,
        "backends": softbody.available_backends(),
        "engine": _engine_info(),
        "rustc": _command_version("rustc", "--version"),
        "cupy": cupy_version,
        "os": f"{platform.system()} {platform.release()}",
        "git": _git_revision(),
    }


# --- labels -----------------------------------------------------------------------
def _slug(text: str) -> str:
    text = re.sub(r"\((r|tm)\)|\bcpu\b|\bprocessor\b|@.*$", " ", text.lower())
    return re.sub(r"[^a-z0-9]+", "-", text).strip("-")


def gpu_slug(name: str) -> str:
    """``NVIDIA H100 80GB HBM3`` -> ``h100-80gb``."""
    return "-".join(_slug(name).removeprefix("nvidia-").split("-")[:2])


def machine_label(cpu: dict[str, object], gpu: dict[str, object] | None) -> str:
    """A hostname-free name for a machine, e.g. ``intel-xeon-2c`` or ``...-16c-h100-80gb``."""
    label = f"{_slug(str(cpu['model']))}-{cpu['available_cpus']}c"
    if gpu:
        label += "-" + gpu_slug(str(gpu.get("name", "gpu")))
    return label


# --- bandwidth --------------------------------------------------------------------
def _timed_copy(dst: np.ndarray, src: np.ndarray, pool: ThreadPoolExecutor | None, parts: int):
    if pool is None:
        start = time.perf_counter()
        np.copyto(dst, src)
        return time.perf_counter() - start
    bounds = np.linspace(0, src.size, parts + 1).astype(np.int64)
    chunks = [(dst[a:b], src[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    start = time.perf_counter()
    # np.copyto releases the GIL for plain dtypes, so the chunks copy in parallel.
    list(pool.map(lambda pair: np.copyto(*pair), chunks))
    return time.perf_counter() - start


def copy_bandwidth(
    nbytes: int = COPY_BYTES, threads: int = 1, repeats: int = COPY_REPEATS
) -> dict[str, object]:
    """Memory bandwidth of a large numpy copy, in GB/s of bytes read plus written.

    Counted like STREAM's copy (read + write, no write-allocate traffic), which is
    how the 24 bytes per point-step of DESIGN.md are counted too.
    """
    src = np.ones(nbytes // 8, dtype=np.float64)
    dst = np.zeros_like(src)
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    try:
        _timed_copy(dst, src, pool, threads)  # page in both arrays, start the workers
        times = [_timed_copy(dst, src, pool, threads) for _ in range(repeats)]
    finally:
        if pool is not None:
            pool.shutdown()
    best = min(times)
    return {
        "bytes": int(src.nbytes),
        "threads": threads,
        "repeats": repeats,
        "times_s": times,
        "gbps": 2 * src.nbytes / best / 1e9,
        "gbps_median": 2 * src.nbytes / float(np.median(times)) / 1e9,
    }


def host_bandwidth(threads_all: int | None = None, nbytes: int = COPY_BYTES) -> dict[str, object]:
    """Copy bandwidth with one thread and with one thread per core; ``gbps`` is the best."""
    cores = threads_all or available_cores()
    single = copy_bandwidth(nbytes, 1)
    result = {"single_thread": single, "all_cores": None, "gbps": single["gbps"]}
    if cores > 1:
        multi = copy_bandwidth(nbytes, cores)
        result["all_cores"] = multi
        result["gbps"] = max(single["gbps"], multi["gbps"])
    return result


def gpu_copy_bandwidth(
    nbytes: int = GPU_COPY_BYTES, repeats: int = COPY_REPEATS
) -> dict[str, object] | None:
    """Device-to-device copy bandwidth through CuPy (read + write), or None without a GPU."""
    try:
        import cupy
    except Exception:  # noqa: BLE001 - no CuPy, no GPU measurement
        return None
    try:
        src = cupy.ones(nbytes // 8, dtype=cupy.float64)
        dst = cupy.empty_like(src)
        start, stop = cupy.cuda.Event(), cupy.cuda.Event()
        dst[...] = src
        times = []
        for _ in range(repeats):
            start.record()
            dst[...] = src
            stop.record()
            stop.synchronize()
            times.append(cupy.cuda.get_elapsed_time(start, stop) / 1e3)
        del src, dst
        cupy.get_default_memory_pool().free_all_blocks()
    except Exception as exc:  # noqa: BLE001 - report, do not fail the sweep
        return {"error": f"{type(exc).__name__}: {exc}"}
    best = min(times)
    return {
        "bytes": nbytes // 8 * 8,
        "repeats": repeats,
        "times_s": times,
        "gbps": 2 * (nbytes // 8 * 8) / best / 1e9,
    }


def describe_machine() -> dict[str, object]:
    """Hardware and software of this machine, with its label."""
    cpu = cpu_info()
    gpu = gpu_info()
    return {
        "label": machine_label(cpu, gpu),
        "hardware": {"cpu": cpu, "gpu": gpu},
        "software": software_info(),
    }
