"""What a result was measured on (named by a hostname-free label) and the machine's copy
bandwidths, host and device."""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from functools import partial

import numpy as np

from ..machine import available_cpus, cpu_model
from .measure import summarise, timed_call

MIB = 1 << 20
HOST_COPY_BYTES = 512 * MIB  # per array: beyond any last-level cache
DEVICE_COPY_BYTES = 1024 * MIB  # beyond the H100's 50 MB L2 many times over
COPY_REPEATS = 5


def _run(*cmd: str) -> str | None:
    """First line of a command's output, or None when it is missing or fails."""
    if shutil.which(cmd[0]) is None:
        return None
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=20, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return out.strip().splitlines()[0] if out.strip() else None


def cpu_info() -> dict[str, object]:
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        memory = None
    cpu = {"model": cpu_model(), "logical_cpus": os.cpu_count(), "arch": platform.machine()}
    return cpu | {"available_cpus": available_cpus(), "memory_bytes": memory}


def gpu_info() -> dict[str, object] | None:
    """The first CUDA device as CuPy sees it (driver from nvidia-smi), or None."""
    try:
        import cupy  # type: ignore[import-not-found, import-untyped]

        rt = cupy.cuda.runtime
        props = rt.getDeviceProperties(0)
    except Exception:  # noqa: BLE001 - no CuPy, no driver, no device: no GPU to report
        return None
    name = props["name"].decode() if isinstance(props["name"], bytes) else str(props["name"])
    driver = _run("nvidia-smi", "--query-gpu=driver_version", "--format=csv,noheader")
    gpu = {"name": name, "driver": driver, "memory_bytes": props["totalGlobalMem"]}
    gpu |= {"compute_capability": f"{props['major']}.{props['minor']}"}
    gpu |= {"multiprocessors": props["multiProcessorCount"], "cuda_runtime": rt.runtimeGetVersion()}
    return gpu | {"cuda_driver_api": rt.driverGetVersion()}


def software_info() -> dict[str, object]:
    import softbody

    try:
        from .. import _core

        build = getattr(_core, "build_commit", None)
        engine = {"version": _core.__version__, "simd": _core.simd_level(), "build_commit": build}
    except (ImportError, AttributeError):
        engine = {}
    cupy = sys.modules.get("cupy")
    here = os.path.dirname(__file__)
    commit = _run("git", "-C", here, "rev-parse", "HEAD")
    dirty = _run("git", "-C", here, "status", "--porcelain", "--untracked-files=no")
    info: dict[str, object] = {"python": platform.python_version(), "numpy": np.__version__}
    info |= {"engine": engine or None, "softbody": softbody.__version__}
    info |= {"backends": softbody.available_backends(), "cupy": getattr(cupy, "__version__", None)}
    info["os"] = platform.platform(terse=True)
    return info | {"git": {"commit": commit, "dirty": dirty is not None} if commit else None}


def _slug(text: str) -> str:
    text = re.sub(r"\((r|tm)\)|\bcpu\b|\bprocessor\b|@.*$", " ", text.lower())
    return re.sub(r"[^a-z0-9]+", "-", text).strip("-")


def machine_label(cpu: dict, gpu: dict | None) -> str:
    """A hostname-free name, e.g. ``intel-xeon-2c`` or ``intel-xeon-16c-h100-80gb``."""
    label = f"{_slug(str(cpu['model']))}-{cpu['available_cpus']}c"
    if gpu:  # "NVIDIA H100 80GB HBM3" -> "h100-80gb"
        label += "-" + "-".join(_slug(str(gpu["name"])).removeprefix("nvidia-").split("-")[:2])
    return label


def describe_machine() -> dict[str, object]:
    """Hardware and software of this machine, with its label."""
    cpu, gpu = cpu_info(), gpu_info()
    hardware = {"cpu": cpu, "gpu": gpu}
    return {"label": machine_label(cpu, gpu), "hardware": hardware, "software": software_info()}


def _bandwidth(nbytes: int, copy, stream=None, **extra) -> dict:
    """Times ``copy()`` after one untimed call (pages in, starts workers): GB/s of bytes
    read + written, as STREAM's copy and the 24 B per point-step count; ``gbps`` from
    the fastest repeat (a bound)."""
    copy()
    pairs = [timed_call(copy, stream) for _ in range(COPY_REPEATS)]
    times = [host if event is None else event for host, event in pairs]
    st = summarise(times)
    gbps = {"gbps": 2 * nbytes / min(times) / 1e9, "gbps_median": 2 * nbytes / st["median_s"] / 1e9}
    return {"bytes": nbytes, **extra, "times_s": times, **st, **gbps}


def host_copy_bandwidth(nbytes: int = HOST_COPY_BYTES, threads: int = 1) -> dict:
    """A large NumPy copy, cut into ``threads`` chunks copied in parallel."""
    src = np.ones(nbytes // 8, dtype=np.float64)
    parts = np.array_split(np.zeros_like(src), threads), np.array_split(src, threads)
    with ThreadPoolExecutor(threads) as pool:  # np.copyto releases the GIL
        return _bandwidth(src.nbytes, lambda: list(pool.map(np.copyto, *parts)), threads=threads)


def host_bandwidth(cores: int, nbytes: int = HOST_COPY_BYTES) -> dict:
    """The copy on one thread and on one thread per core; ``gbps`` is the better."""
    single = host_copy_bandwidth(nbytes, 1)
    multi = host_copy_bandwidth(nbytes, cores) if cores > 1 else None
    best = max(single["gbps"], multi["gbps"] if multi else 0.0)
    return {"single_thread": single, "all_cores": multi, "gbps": best}


def device_copy_bandwidth(nbytes: int = DEVICE_COPY_BYTES) -> dict:
    """A device-to-device CuPy copy on a stream of its own, timed with CUDA events."""
    import cupy  # type: ignore[import-not-found, import-untyped]

    with (stream := cupy.cuda.Stream(non_blocking=True)):
        src = cupy.ones(nbytes // 8, dtype=cupy.float64)
        dst = cupy.empty_like(src)
        result = _bandwidth(int(src.nbytes), partial(cupy.copyto, dst, src), stream)
        del src, dst
    cupy.get_default_memory_pool().free_all_blocks()
    return result
