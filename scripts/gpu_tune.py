#!/usr/bin/env python3
"""Times the stepping kernels' shapes on the GPU and checks each against the
one-thread-per-mass kernel, to choose the tables in softbody/backends/cuda_loader.py.

Families:
  point     point_kernel, one thread per mass, one step per launch (the reference)
  fused     fused_kernel<K, P, WARPS>: K steps per launch, a warp per strip
  resident  resident_kernel<K, TX, TY, THREADS>: every step of a call in one launch
  cluster   cluster_kernel<BLOCKS, THREADS, PER, MAXC>: every step in one thread-block
            cluster (compute capability 9.0+); BLOCKS > 8 asks for a non-portable size

Each shape runs a fixed number of steps from a perturbed grid and must give the point
kernel's bits (both modes: they share the arithmetic of a point); then a CUDA graph of
its launches (resident, cluster: one launch of --resident-steps steps) is timed with CUDA events,
median of repeats. Prints one line per shape and writes JSON to --out.

    python scripts/gpu_tune.py --sizes 1024 4096 --families fused --ks 4 6 --out tune.json
    python scripts/gpu_tune.py --sizes 64 256 --families resident --resident 8:8:8:576
    git show HEAD~1:cuda/softbody.cu > /tmp/old.cu
    python scripts/gpu_tune.py --sizes 64 --families resident --baseline /tmp/old.cu
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.append(str(Path(__file__).resolve().parents[1] / "python"))

CHECK_STEPS = 24  # a multiple of every K below
ONE_LAUNCH = ("resident", "cluster")  # families that run every step in one launch
NON_PORTABLE_CLUSTER = 14  # CU_FUNC_ATTRIBUTE_NON_PORTABLE_CLUSTER_SIZE_ALLOWED


def kernel_name(shape: tuple) -> str:
    fam = shape[0]
    if fam == "point":
        return "softbody::point_kernel<false, false>"
    if fam == "resident":
        k, tx, ty, nt = shape[1:]
        return f"softbody::resident_kernel<{k}, {tx}, {ty}, {nt}, false>"
    if fam == "cluster":
        cb, nt, per, maxc = shape[1:]
        return f"softbody::cluster_kernel<{cb}, {nt}, {per}, {maxc}, false>"
    k, p, warps = shape[1:4]
    return f"softbody::{fam}_kernel<{k}, {p}, {warps}, false, false>"


def shapes_for(args) -> list[tuple]:
    """("point",), (family, K, P, WARPS, segment rows), ("resident", K, TX, TY, THREADS)
    or ("cluster", BLOCKS, THREADS, PER, MAXC)."""
    out: list[tuple] = []
    for fam in args.families:
        if fam == "point":
            out.append(("point",))
        elif fam == "resident":
            out += [("resident", *(int(v) for v in s.split(":"))) for s in args.resident]
        elif fam == "cluster":
            out += [("cluster", *(int(v) for v in s.split(":"))) for s in args.cluster]
        else:
            for k, p, w, seg in itertools.product(args.ks, args.ps, args.warps, args.segments):
                if 32 * p - 2 * k >= 8 and CHECK_STEPS % k == 0:
                    out.append((fam, k, p, w, seg))
    for s in args.shapes:  # family:K:P:WARPS:SEG
        fam, *vals = s.split(":")
        out.append((fam, *(int(v) for v in vals)))
    return out


class Grid:
    """One mode's kernels on one n x n grid: perturbed state, buffers, launches."""

    def __init__(self, cp, kern, n: int, stream, multiprocessors: int, pin: str = "none") -> None:
        from softbody import Config, _core, contract
        from softbody.backends import cuda

        self.cp, self.kern, self.n, self.stream = cp, kern, n, stream
        self.multiprocessors = multiprocessors
        c = dict(_core.step_constants(Config(rows=n, cols=n), True, 0.0))
        self.gravity_step = c["gravity_step"]
        raw = _core.phys_struct(Config(rows=n, cols=n))
        self.phys = np.frombuffer(raw, dtype=cuda.PHYS_DTYPE).copy()
        rng = np.random.default_rng(n)
        base = np.stack(np.meshgrid(np.arange(n), -np.arange(n)), axis=-1).astype(np.float32)
        self.cur0 = base + rng.normal(0, 0.05, base.shape).astype(np.float32)
        self.prev0 = self.cur0 + rng.normal(0, 0.01, base.shape).astype(np.float32)
        self.bufs = [cp.empty((n, n, 2), dtype=cp.float32) for _ in range(6)]
        self.table = cp.asarray(np.array([b.data.ptr for b in self.bufs], dtype=np.uint64))
        # Pinned points as the engine marks them: a mask bit, and the row's flag.
        mask = np.zeros((n, n), dtype=np.uint8)
        if pin == "corners":
            mask[0, 0] = mask[0, n - 1] = contract.SPECIAL_PINNED
        elif pin == "top":
            mask[0, :] = contract.SPECIAL_PINNED
        self.mask = cp.asarray(mask)
        self.row_flags = cp.asarray((mask != 0).any(axis=1).astype(np.uint8))
        self.idx = cp.full(16, np.iinfo(np.int32).max, dtype=cp.int32)
        self.force = cp.zeros((16, 2), dtype=cp.float32)
        self.spec = np.zeros(1, dtype=cuda.SPECIALS_DTYPE)
        self.spec["mask"], self.spec["row_flags"] = self.mask.data.ptr, self.row_flags.data.ptr
        self.spec["index"], self.spec["force"] = self.idx.data.ptr, self.force.data.ptr
        self.spec["count"] = 16
        self.status = cp.zeros(cuda.STATUS_WORDS + 16, dtype=cp.int32)
        self.barrier = cp.zeros(2, dtype=cp.uint32)
        self.ctrl = cp.zeros(cuda.CONTROL_DTYPE.itemsize, dtype=cp.uint8)
        self.control_dtype = cuda.CONTROL_DTYPE

    def set_ctrl(self, perm, step0: int = 0) -> None:
        v = np.zeros(1, dtype=self.control_dtype)
        v["step0"], v["gravity_step"], v["perm"] = step0, self.gravity_step, perm
        self.ctrl.set(v.view(np.uint8), stream=self.stream)

    def blocks(self, shape) -> int | None:
        """Resident: its block count, or None when it needs more than one per SM;
        cluster: its block count, or None when the grid does not fit."""
        if shape[0] == "cluster":
            from softbody.backends import cuda_loader

            fits = cuda_loader.ClusterShape(*shape[1:]).fits(self.n, self.n)
            return shape[1] if fits else None
        k, tx, ty, _ = shape[1:]
        count = -(-self.n // tx) * -(-self.n // ty)
        return count if count <= self.multiprocessors else None

    def launch(self, shape, slots=(0, 1, 2, 3), n_steps: int = 0):
        """(grid, block, args) of one launch of ``shape``."""
        from softbody.backends import cuda_loader

        n = self.n
        b = self.bufs
        if shape[0] == "cluster":  # (in, A) of the resident kernel's (in, A, B)
            args = (self.phys, *b[:4], self.spec, self.ctrl, np.int64(n_steps), self.status)
            return (shape[1], 1, 1), (shape[2], 1, 1), args
        if shape[0] == "resident":
            args = (
                self.phys,
                *b[:6],
                self.spec,
                self.ctrl,
                np.int64(n_steps),
                self.status,
                self.barrier,
            )
            return (self.blocks(shape), 1, 1), (shape[4], 1, 1), args
        if shape[0] == "point":
            grid = (-(-n * n // cuda_loader.POINT_BLOCK), 1, 1)
            block, seg = (cuda_loader.POINT_BLOCK, 1, 1), 0
        else:
            _, k, p, w, seg = shape
            warps = -(-n // (32 * p - 2 * k)) * -(-n // seg)
            grid, block = (-(-warps // w), 1, 1), (32 * w, 1, 1)
        args = (
            self.phys,
            self.table,
            self.bufs[0],
            *[np.int32(s) for s in slots],
            self.spec,
            self.ctrl,
            np.int32(0),
            np.int32(0),
            self.status,
            np.int32(seg),
        )
        return grid, block, args

    def steps_of(self, shape) -> int:
        return 1 if shape[0] == "point" else 0 if shape[0] in ONE_LAUNCH else shape[1]

    def reset_status(self) -> None:
        with self.stream:
            self.status.fill(0)
            self.status[1:2].fill(np.iinfo(np.int32).max)
            self.barrier.fill(0)

    def run(self, shape, steps: int) -> np.ndarray:
        """``steps`` steps from (prev0, cur0); the final positions on the host."""
        name = kernel_name(shape)
        self.bufs[0].set(self.prev0, stream=self.stream)
        self.bufs[1].set(self.cur0, stream=self.stream)
        if shape[0] in ONE_LAUNCH:
            self.set_ctrl((0, 1, 2, 3))
            self.reset_status()
            grid, block, args = self.launch(shape, n_steps=steps)
            with self.stream:
                self.kern[name](grid, block, args)
            if shape[0] == "cluster":
                return self.bufs[3].get(stream=self.stream)
            last_pass = -(-steps // shape[1]) - 1
            return self.bufs[3 if last_pass % 2 == 0 else 5].get(stream=self.stream)
        k = self.steps_of(shape)
        state = [0, 1]
        for s0 in range(0, steps, k):
            free = [b for b in range(4) if b not in state]
            self.set_ctrl((state[0], state[1], free[0], free[1]), s0)
            slots = (0, 1, 1, 2) if k == 1 else (0, 1, 2, 3)
            grid, block, args = self.launch(shape, slots)
            with self.stream:
                self.kern[name](grid, block, args)
            state = [state[1], free[0]] if k == 1 else [free[0], free[1]]
        return self.bufs[state[1]].get(stream=self.stream)

    def time(self, shape, repeat_s: float, repeats: int, resident_steps: int):
        """(point-steps per repeat, seconds of each repeat) by CUDA events."""
        cp, name, stream = self.cp, kernel_name(shape), self.stream
        self.bufs[0].set(self.prev0, stream=stream)
        self.bufs[1].set(self.cur0, stream=stream)
        self.set_ctrl((0, 1, 2, 3))
        e0, e1 = cp.cuda.Event(), cp.cuda.Event()
        if shape[0] in ONE_LAUNCH:
            grid, block, args = self.launch(shape, n_steps=resident_steps)

            def go():
                self.reset_status()
                with stream:
                    self.kern[name](grid, block, args)

            work = self.n * self.n * resident_steps
        else:
            k = self.steps_of(shape)
            grid, block, args = self.launch(shape, (0, 1, 1, 2) if k == 1 else (0, 1, 2, 3))

            def capture(count):
                with stream:
                    stream.begin_capture()
                    for _ in range(count):
                        self.kern[name](grid, block, args)
                    return stream.end_capture()

            g = capture(4)
            g.launch(stream=stream)
            e0.record(stream)
            g.launch(stream=stream)
            e1.record(stream)
            e1.synchronize()
            per = cp.cuda.get_elapsed_time(e0, e1) / 1e3 / 4
            count = int(min(2000, max(4, repeat_s / max(per, 1e-7))))
            g = capture(count)

            def go():
                g.launch(stream=stream)

            work = self.n * self.n * k * count
        go()
        times = []
        for _ in range(repeats):
            e0.record(stream)
            go()
            e1.record(stream)
            e1.synchronize()
            times.append(cp.cuda.get_elapsed_time(e0, e1) / 1e3)
        return work, times


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[1024, 2048, 4096, 8192])
    p.add_argument("--modes", nargs="+", default=["parity", "fast"])
    p.add_argument("--families", nargs="+", default=["point", "fused"])
    p.add_argument("--ks", type=int, nargs="+", default=[2, 4, 6])
    p.add_argument("--ps", type=int, nargs="+", default=[1, 2])
    p.add_argument("--warps", type=int, nargs="+", default=[4])
    p.add_argument("--segments", type=int, nargs="+", default=[32, 64, 128, 256])
    p.add_argument("--shapes", nargs="*", default=[], help="more: family:K:P:WARPS:SEG")
    from softbody.backends import cuda_loader

    p.add_argument(
        "--resident",
        nargs="+",
        default=[f"{s.depth}:{s.tx}:{s.ty}:{s.threads}" for s in cuda_loader.RESIDENT_SHAPES],
        help="K:TX:TY:THREADS",
    )
    p.add_argument(
        "--cluster",
        nargs="+",
        default=[
            f"{s.blocks}:{s.threads}:{s.per_thread}:{s.max_cols}"
            for s in cuda_loader.CLUSTER_SHAPES
        ],
        help="BLOCKS:THREADS:PER:MAXC",
    )
    p.add_argument("--resident-steps", type=int, default=2000, help="steps per resident launch")
    p.add_argument("--repeat-s", type=float, default=0.02, help="seconds per timed repeat")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--budget-s", type=float, default=1e9, help="stop after this long")
    p.add_argument("--out", default=None)
    p.add_argument("--list", action="store_true", help="print the kernel names, ';'-separated")
    p.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="another softbody.cu (an earlier commit's): its kernels of --baseline-families "
        "are timed beside this checkout's in the same run",
    )
    p.add_argument("--baseline-families", nargs="+", default=["resident"])
    p.add_argument("--pin", choices=("none", "corners", "top"), default="none")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    shapes = shapes_for(args)
    names = sorted({kernel_name(s) for s in shapes} | {kernel_name(("point",))})
    if args.list:
        print(";".join(names))
        return 0
    import cupy as cp
    from softbody.backends import cuda_loader, nvrtc

    results: list[dict] = []
    props = cp.cuda.runtime.getDeviceProperties(0)
    device = props["name"].decode() if isinstance(props["name"], bytes) else str(props["name"])
    capability = int(cp.cuda.Device().compute_capability)
    api = nvrtc.CupyNvrtc()
    target = cuda_loader.target_for(capability, tuple(api.supported_archs()))
    from softbody.bench.hardware import device_copy_bandwidth

    copy_gbps = device_copy_bandwidth()["gbps"]
    print(f"{device}: device copy {copy_gbps:.0f} GB/s", flush=True)

    def save() -> None:
        if args.out:
            Path(args.out).write_text(json.dumps(results, indent=1))

    stream = cp.cuda.Stream(non_blocking=True)
    for mode in args.modes:
        t0 = time.perf_counter()
        source, options = cuda_loader.read_source(), cuda_loader.nvrtc_options(mode, target)
        path, lowered = nvrtc.cached_module(
            api, source, cuda_loader.SOURCE_NAME, options, tuple(names)
        )
        module = cp.RawModule(path=str(path))
        kern = {n: module.get_function(lowered[n]) for n in names}
        kerns = {"checkout": kern}
        if args.baseline is not None:
            base = [n for n in names if any(f"::{f}_kernel<" in n for f in args.baseline_families)]
            text = f'#line 1 "baseline.cu"\n{args.baseline.read_text(encoding="utf-8")}'
            bpath, blow = nvrtc.cached_module(api, text, "baseline.cu", options, tuple(base))
            bmod = cp.RawModule(path=str(bpath))
            kerns["baseline"] = {n: bmod.get_function(blow[n]) for n in base}
        took = time.perf_counter() - t0
        print(f"{mode}: {len(names)} kernels compiled in {took:.1f} s", flush=True)
        for n in args.sizes:
            g = Grid(cp, kern, n, stream, int(props["multiProcessorCount"]), args.pin)
            g.kern = kern
            ref = g.run(("point",), CHECK_STEPS)
            moved = float(np.max(np.abs(ref.astype(np.float64) - g.cur0)))
            assert moved > 1e-4, f"the reference did not move ({moved})"
            runs = [
                (shape, label)
                for shape in shapes
                for label in kerns
                if kernel_name(shape) in kerns[label]
            ]
            for shape, label in runs:
                if time.perf_counter() - t_start > args.budget_s:
                    print("budget spent: stopping", flush=True)
                    break
                if shape[0] in ONE_LAUNCH and g.blocks(shape) is None:
                    continue
                g.kern = kerns[label]
                kf = g.kern[kernel_name(shape)]
                try:
                    if shape[0] == "cluster" and shape[1] > 8:  # a non-portable size
                        cp.cuda.driver.funcSetAttribute(kf.kernel.ptr, NON_PORTABLE_CLUSTER, 1)
                    got = g.run(shape, CHECK_STEPS)
                except Exception as exc:  # a shape the card cannot launch: say so, go on
                    print(f"{mode:6} {n:5} {shape}: {exc}", flush=True)
                    continue
                same = bool(np.array_equal(got.view(np.uint32), ref.view(np.uint32)))
                diff = float(np.max(np.abs(got.astype(np.float64) - ref)))
                work, times = g.time(shape, args.repeat_s, args.repeats, args.resident_steps)
                t = float(np.median(times))
                rec = {
                    "source": label,
                    "pin": args.pin,
                    "device": device,
                    "mode": mode,
                    "size": n,
                    "family": shape[0],
                    "shape": list(shape[1:]),
                    "regs": kf.num_regs,
                    "local_bytes": kf.local_size_bytes,
                    "point_steps_per_s": work / t,
                    "point_steps_per_s_spread": [work / max(times), work / min(times)],
                    "us_per_step": t / (work / (n * n)) * 1e6,
                    "bits_equal_point": same,
                    "max_diff_point": diff,
                    "copy_gbps": copy_gbps,
                }
                results.append(rec)
                print(
                    f"{mode:6} {n:5} {shape[0]:8} {label[:4]} {str(shape[1:]):20} regs={kf.num_regs:3} "
                    f"local={kf.local_size_bytes:3}: {work / t / 1e9:7.1f} G "
                    f"{rec['us_per_step']:8.3f} us/step same={same} diff={diff:.1e}",
                    flush=True,
                )
            del g
            cp.get_default_memory_pool().free_all_blocks()
            save()
    save()
    best: dict = {}
    for r in results:
        key = (r["mode"], r["size"], f"{r['family']} {r['source']}")
        if key not in best or r["point_steps_per_s"] > best[key]["point_steps_per_s"]:
            best[key] = r
    for (mode, n, fam), r in sorted(best.items()):
        rate = r["point_steps_per_s"] / 1e9
        print(f"best {mode} {n} {fam}: {r['shape']} {rate:.1f} G {r['us_per_step']:.3f} us/step")
    return 0


if __name__ == "__main__":
    sys.exit(main())
