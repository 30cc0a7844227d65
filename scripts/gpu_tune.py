#!/usr/bin/env python3
"""Times stream_kernel shapes (steps per launch K, columns per lane P, warps per block,
rows per warp) on the GPU, raw launches timed with CUDA events, to choose the table in
softbody/backends/cuda_loader.py. Prints one line per shape and writes JSON to --out.

    python scripts/gpu_tune.py --sizes 4096 8192 --out tune.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))


def main(argv: list[str] | None = None) -> int:
    import cupy as cp
    from softbody.backends import cuda, cuda_loader

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[4096, 8192])
    p.add_argument("--modes", nargs="+", default=["parity", "fast"])
    p.add_argument("--shapes", nargs="+", default=None, help="K:P:WARPS, e.g. 8:2:4")
    p.add_argument("--segments", type=int, nargs="+", default=[64, 128, 256])
    p.add_argument("--launches", type=int, default=10)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    shapes = (
        [tuple(int(v) for v in s.split(":")) for s in args.shapes]
        if args.shapes
        else [
            (k, pp, w)
            for k, pp, w in itertools.product((4, 6, 8, 10), (1, 2, 3), (2, 4, 8))
            if 32 * pp - 2 * k >= 16 and k * pp <= 24
        ]
    )
    names = {s: f"softbody::stream_kernel<{s[0]}, {s[1]}, {s[2]}, false, false>" for s in shapes}
    results = []
    for mode in args.modes:
        module = cp.RawModule(
            code=cuda_loader.read_source(),
            options=cuda_loader.COMPILE_OPTIONS[mode],
            backend="nvrtc",
            name_expressions=list(names.values()),
        )
        for n in args.sizes:
            rng = np.random.default_rng(0)
            base = np.stack(np.meshgrid(np.arange(n), -np.arange(n)), axis=-1).astype(np.float32)
            bufs = [
                cp.asarray(base + rng.normal(0, 0.01, base.shape).astype(np.float32))
                for _ in range(4)
            ]
            table = cp.asarray(np.array([b.data.ptr for b in bufs], dtype=np.uint64))
            mask = cp.zeros((n, n), dtype=cp.uint8)
            row_flags = cp.zeros(n, dtype=cp.uint8)
            spec = np.zeros(1, dtype=cuda.SPECIALS_DTYPE)
            idx = cp.zeros(16, dtype=cp.int32)
            force = cp.zeros((16, 2), dtype=cp.float32)
            spec["mask"], spec["row_flags"] = mask.data.ptr, row_flags.data.ptr
            spec["index"], spec["force"] = idx.data.ptr, force.data.ptr
            from softbody import _core

            consts = dict(
                _core.step_constants(n, n, 10.0, 1.0, 0.03, 0.01, 9.81, 0.01, 0, True, 0.0)
            )
            phys = np.zeros(1, dtype=cuda.PHYS_DTYPE)
            for key in (
                "dt",
                "gain",
                "spring_gain",
                "rest_length",
                "neg_damp_gain",
                "neg_spring_gain_rest",
            ):
                phys[key] = consts[key]
            phys["rows"], phys["cols"] = n, n
            ctrl_v = np.zeros(1, dtype=cuda.CONTROL_DTYPE)
            ctrl_v["gravity_step"] = consts["gravity_step"]
            ctrl_v["perm"] = (0, 1, 2, 3)
            ctrl = cp.asarray(ctrl_v.view(np.uint8))
            status = cp.zeros(cuda.STATUS_WORDS + 16, dtype=cp.int32)
            for (k, pp, warps), seg in itertools.product(shapes, args.segments):
                kern = module.get_function(names[(k, pp, warps)])
                owned = 32 * pp - 2 * k
                nwarps = -(-n // owned) * -(-n // seg)
                launch = (
                    (-(-nwarps // warps), 1, 1),
                    (32 * warps, 1, 1),
                    (
                        phys,
                        table,
                        bufs[0],
                        np.int32(0),
                        np.int32(1),
                        np.int32(2),
                        np.int32(3),
                        spec,
                        ctrl,
                        np.int32(0),
                        np.int32(0),
                        status,
                        np.int32(seg),
                    ),
                )
                kern(*launch)
                cp.cuda.Device().synchronize()
                start, stop = cp.cuda.Event(), cp.cuda.Event()
                times = []
                for _ in range(5):
                    start.record()
                    for _ in range(args.launches):
                        kern(*launch)
                    stop.record()
                    stop.synchronize()
                    times.append(cp.cuda.get_elapsed_time(start, stop) / 1e3)
                t = float(np.median(times))
                rate = n * n * k * args.launches / t
                rec = {
                    "mode": mode,
                    "size": n,
                    "k": k,
                    "points_per_lane": pp,
                    "warps": warps,
                    "segment_rows": seg,
                    "regs": kern.num_regs,
                    "local_bytes": kern.local_size_bytes,
                    "point_steps_per_s": rate,
                    "spread": [min(times), max(times)],
                    "finite": bool(cp.isfinite(bufs[3]).all()),
                }
                results.append(rec)
                print(
                    f"{mode:6} {n:5} K={k:2} P={pp} W={warps} seg={seg:3} regs={kern.num_regs:3} "
                    f"local={kern.local_size_bytes:3}: {rate / 1e9:7.1f} G",
                    flush=True,
                )
            del bufs
            cp.get_default_memory_pool().free_all_blocks()
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))
    best = {}
    for r in results:
        key = (r["mode"], r["size"])
        if key not in best or r["point_steps_per_s"] > best[key]["point_steps_per_s"]:
            best[key] = r
    for (mode, n), r in sorted(best.items()):
        print(
            f"best {mode} {n}: K={r['k']} P={r['points_per_lane']} W={r['warps']} "
            f"seg={r['segment_rows']} {r['point_steps_per_s'] / 1e9:.1f} G"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
