#!/usr/bin/env python3
"""GPU benchmark of the CUDA engine: point-steps per second and effective bandwidth.

In one run, on one card: the device-to-device copy bandwidth (a large CuPy copy timed
with CUDA events, bytes read + written), then for each grid size and engine variant
(mode x steps_per_pass) the speed of ``Simulation.step(n)``: warm-up until no new
graph is captured, then ``--repeats`` timed calls, each timed with CUDA events on the
engine's stream (from before the call to after it returned, so the host's per-call
work is inside) and with the host clock. Reports the median with min/max and the
interquartile range, and writes JSON to benches/results/ (or ``--out``).

Bytes counted: the DESIGN.md model, 24 bytes per point-step (read the current and
previous position, write the next, 8 bytes each, once), gives the "model bandwidth"
of any variant; a fused variant moves fewer bytes than that (it reads and writes two
positions plus one mask byte per point per pass of K steps: 33/K bytes per
point-step, halos not counted), recorded as ``min_bytes_per_point_step``.

    python benches/gpu_bench.py                  # all sizes, all variants
    python benches/gpu_bench.py --sizes 64 4096 --variants parity:1 fast:4
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benches" / "results"
SIZES = (64, 256, 1024, 2048, 4096, 8192, 16384)
VARIANTS = ("parity:1", "parity:4", "fast:1", "fast:2", "fast:4", "fast:8")
MODEL_BYTES = 24  # per point-step, DESIGN.md "Measuring"
SMALL_STEPS = 1008  # steps per call on small grids (the <= 5 us/step target is per 1000)
TARGET_POINT_STEPS = 3.0e9  # per timed call on large grids (~30 ms at 100 G/s)


def _import_softbody():
    try:
        import softbody
    except ImportError:
        sys.path.insert(0, str(REPO / "python"))
        import softbody
    return softbody


def hardware(cp) -> dict:
    dev = cp.cuda.Device()
    props = cp.cuda.runtime.getDeviceProperties(dev.id)
    name = props["name"].decode() if isinstance(props["name"], bytes) else str(props["name"])
    info = {
        "card": name,
        "compute_capability": f"{props['major']}.{props['minor']}",
        "multiprocessors": props["multiProcessorCount"],
        "memory_gib": round(props["totalGlobalMem"] / 2**30, 1),
        "l2_mib": round(props["l2CacheSize"] / 2**20, 1),
        "cuda_driver_api": cp.cuda.runtime.driverGetVersion(),
        "cuda_runtime": cp.cuda.runtime.runtimeGetVersion(),
        "nvrtc": ".".join(map(str, cp.cuda.nvrtc.getVersion())),
        "cupy": cp.__version__,
        "python": platform.python_version(),
        "host": platform.node(),
    }
    try:
        out = (
            subprocess.run(
                [
                    "nvidia-smi",
                    "--query-gpu=driver_version,clocks.max.sm,clocks.max.mem",
                    "--format=csv,noheader",
                ],
                capture_output=True,
                text=True,
                timeout=20,
                check=True,
            )
            .stdout.strip()
            .splitlines()[0]
        )
        drv, sm, mem = (x.strip() for x in out.split(","))
        info.update(driver=drv, max_sm_clock=sm, max_mem_clock=mem)
    except Exception as exc:  # no nvidia-smi: keep the API versions
        info["driver"] = f"unknown ({exc.__class__.__name__})"
    return info


def summarise(samples: list[float]) -> dict:
    q = statistics.quantiles(samples, n=4) if len(samples) >= 2 else [samples[0]] * 3
    return {
        "median": statistics.median(samples),
        "min": min(samples),
        "max": max(samples),
        "iqr": q[2] - q[0],
        "n": len(samples),
    }


def copy_bandwidth(cp, nbytes: int = 2 << 30, repeats: int = 20) -> dict:
    """Device-to-device copy of one large buffer: (bytes read + written) / time."""
    src = cp.random.default_rng(1).random(nbytes // 4, dtype=cp.float32)
    dst = cp.empty_like(src)
    start, end = cp.cuda.Event(), cp.cuda.Event()
    for _ in range(3):
        dst[...] = src
    times = []
    for _ in range(repeats):
        start.record()
        dst[...] = src
        end.record()
        end.synchronize()
        times.append(cp.cuda.get_elapsed_time(start, end) / 1e3)
    assert bool((dst[:1000] == src[:1000]).all())
    stats = summarise([2 * nbytes / t / 1e9 for t in times])
    del src, dst
    cp.get_default_memory_pool().free_all_blocks()
    return {"bytes": nbytes, "GBps": stats, "counted": "bytes read + bytes written"}


def steps_for(points: int, quantum: int) -> int:
    if points <= 256 * 256:
        n = SMALL_STEPS
    else:
        n = int(TARGET_POINT_STEPS / points)
    return max(quantum, n // quantum * quantum)


def bench_variant(cp, sim, mode: str, k: int, n: int, repeats: int) -> dict:
    eng = sim.engine
    eng.configure(mode=mode, steps_per_pass=k)
    stream = eng.stream
    for _ in range(8):  # warm up until every graph this rotation needs is captured
        before = eng.graph_captures
        sim.step(n)
        if eng.graph_captures == before:
            break
    start, end = cp.cuda.Event(), cp.cuda.Event()
    ev, wall = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        start.record(stream)
        sim.step(n)
        end.record(stream)
        end.synchronize()
        wall.append(time.perf_counter() - t0)
        ev.append(cp.cuda.get_elapsed_time(start, end) / 1e3)
    points = sim.config.rows * sim.config.cols
    rates = [points * n / t for t in ev]
    rate = summarise(rates)
    return {
        "mode": mode,
        "steps_per_pass": k,
        "rows": sim.config.rows,
        "cols": sim.config.cols,
        "steps_per_call": n,
        "seconds_per_call_event": summarise(ev),
        "seconds_per_call_wall": summarise(wall),
        "step_s": statistics.median(ev) / n,
        "us_per_step_event": statistics.median(ev) / n * 1e6,
        "us_per_step_wall": statistics.median(wall) / n * 1e6,
        "point_steps_per_s": rate,
        "model_GBps": MODEL_BYTES * rate["median"] / 1e9,
        "min_bytes_per_point_step": MODEL_BYTES if k == 1 else 33 / k,
        "finite": bool(cp.isfinite(eng.device_positions).all()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument(
        "--variants",
        nargs="+",
        default=list(VARIANTS),
        help="mode:steps_per_pass, e.g. parity:1 fast:4",
    )
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--out", type=Path, default=None, help="JSON file to write")
    parser.add_argument("--pin", default="corners")
    args = parser.parse_args(argv)

    import cupy as cp

    softbody = _import_softbody()
    from softbody.backends import cuda

    reason = cuda.unavailable_reason()
    if reason:
        print(f"CUDA backend unavailable: {reason}", file=sys.stderr)
        return 2
    hw = hardware(cp)
    print(
        f"# {hw['card']} (driver {hw.get('driver')}, CUDA runtime {hw['cuda_runtime']}, "
        f"CuPy {hw['cupy']})",
        flush=True,
    )
    copy = copy_bandwidth(cp)
    print(
        f"# device-to-device copy: {copy['GBps']['median']:.0f} GB/s (read + write), "
        f"one-pass bound at 24 B/point-step: "
        f"{copy['GBps']['median'] / MODEL_BYTES:.0f} G point-steps/s",
        flush=True,
    )
    variants = []
    for v in args.variants:
        mode, k = v.split(":")
        variants.append((mode, int(k)))
    results, failures = [], []
    free = cp.cuda.runtime.memGetInfo()[0]
    for size in args.sizes:
        points = size * size
        need = points * 8 * 6  # 4 position buffers, velocities, mask, scratch
        if need > 0.8 * free:
            print(
                f"# {size}x{size}: skipped, needs ~{need / 2**30:.1f} GiB of GPU memory", flush=True
            )
            failures.append({"rows": size, "cols": size, "skipped": "GPU memory"})
            continue
        cfg = softbody.Config(rows=size, cols=size, pin=args.pin)
        sim = softbody.Simulation(cfg, backend="cuda")
        n = steps_for(points, 24)
        for mode, k in variants:
            try:
                r = bench_variant(cp, sim, mode, k, n, args.repeats)
            except Exception as exc:  # record and go on: one variant must not sink the run
                failures.append(
                    {"rows": size, "mode": mode, "steps_per_pass": k, "error": repr(exc)}
                )
                print(f"{size:>6} {mode:>6} K={k}: FAILED {exc!r}", flush=True)
                continue
            results.append(r)
            pr = r["point_steps_per_s"]
            print(
                f"{size:>6}² {mode:>6} K={k}: {pr['median'] / 1e9:8.2f} G point-steps/s "
                f"[{pr['min'] / 1e9:.2f}-{pr['max'] / 1e9:.2f}], "
                f"{r['us_per_step_event']:8.3f} us/step (event), "
                f"{r['us_per_step_wall']:8.3f} us/step (wall), "
                f"model {r['model_GBps']:6.0f} GB/s",
                flush=True,
            )
        del sim
        cp.get_default_memory_pool().free_all_blocks()
    report = {
        "what": "softbody CUDA engine, Simulation.step(n) on a square grid, default Config",
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "hardware": hw,
        "copy_bandwidth": copy,
        "bytes_model": "24 bytes per point-step: read cur + prev, write next (float2 each)",
        "timing": "CUDA events around each step(n) call, median of repeats after warm-up",
        "results": results,
        "failures": failures,
    }
    out = args.out
    if out is None:
        RESULTS.mkdir(parents=True, exist_ok=True)
        card = hw["card"].replace(" ", "_").replace("/", "_")
        out = RESULTS / f"gpu_bench_{card}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(f"# wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
