#!/usr/bin/env python3
"""The same cloth in Taichi (a peer, timed beside softbody in one run).

The specification's algorithm as a Taichi user would write it: float32 fields, one
kernel per step that reads the previous state and writes the next (four springs per
point with sqrt and division, damper, gravity, top corners pinned). Prints
point-steps/s (median of repeats, with the spread) per grid size and writes JSON.

    python scripts/peer_taichi.py --arch cpu --threads 2 --sizes 64 256 1024 2048
    python scripts/peer_taichi.py --arch cuda --sizes 1024 4096 8192

Taichi is not a dependency of softbody: install it into its own environment
(``pip install taichi==1.7.4``); this script needs nothing from softbody.
"""

import argparse
import json
import platform
import statistics
import time


def measure(ti, n: int, args) -> dict:
    k, rest, damping, mass, g, dt = 10.0, 1.0, 0.03, 0.01, 9.81, 0.01
    cur = ti.Vector.field(2, ti.f32, shape=(n, n))
    prev = ti.Vector.field(2, ti.f32, shape=(n, n))
    nxt = ti.Vector.field(2, ti.f32, shape=(n, n))

    @ti.kernel
    def reset():
        for r, c in cur:
            cur[r, c] = ti.Vector([c * 1.0, -r * 1.0])
            prev[r, c] = cur[r, c]

    @ti.kernel
    def step(src: ti.template(), old: ti.template(), dst: ti.template()):
        for r, c in src:
            p = src[r, c]
            v = (p - old[r, c]) / dt
            f = -damping * v + ti.Vector([0.0, -g * mass])
            for dr, dc in ti.static(((0, -1), (0, 1), (-1, 0), (1, 0))):
                rr, cc = r + dr, c + dc
                if 0 <= rr < n and 0 <= cc < n:
                    d = src[rr, cc] - p
                    dist = d.norm()
                    if dist > 0:
                        f += k * (dist - rest) * d / dist
            a = f / mass
            q = p + v * dt + 0.5 * a * dt * dt
            if r == 0 and (c == 0 or c == n - 1):
                q = p
            dst[r, c] = q

    bufs = [prev, cur, nxt]

    def run(steps: int) -> None:
        for _ in range(steps):
            step(bufs[1], bufs[0], bufs[2])
            bufs[0], bufs[1], bufs[2] = bufs[1], bufs[2], bufs[0]
        ti.sync()

    reset()
    run(2)
    steps = 1
    while True:
        t0 = time.perf_counter()
        run(steps)
        took = time.perf_counter() - t0
        if took >= args.min_repeat_s / 4:
            break
        steps *= 4
    steps = max(1, int(steps * args.min_repeat_s / max(took, 1e-9)))
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        run(steps)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    rate = n * n * steps / med
    rec = {
        "backend": f"taichi-{args.arch}",
        "rows": n,
        "cols": n,
        "threads": args.threads,
        "steps": steps,
        "times_s": times,
        "point_steps_per_s": rate,
        "point_steps_per_s_min": n * n * steps / max(times),
        "point_steps_per_s_max": n * n * steps / min(times),
    }
    print(
        f"taichi {args.arch} {n}^2: {rate / 1e9:.3f} G point-steps/s "
        f"[{rec['point_steps_per_s_min'] / 1e9:.3f}-"
        f"{rec['point_steps_per_s_max'] / 1e9:.3f}]",
        flush=True,
    )
    return rec


def gpu_name() -> str | None:
    """The card's name, so that a CUDA result says which card gave it."""
    import subprocess

    try:
        out = subprocess.run(
            ["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip().splitlines()[0] if out.stdout.strip() else None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arch", choices=("cpu", "cuda"), default="cpu")
    p.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    p.add_argument("--sizes", type=int, nargs="+", default=[64, 256, 1024, 2048])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--min-repeat-s", type=float, default=0.2)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)

    import taichi as ti

    init = {"arch": ti.cpu if args.arch == "cpu" else ti.cuda, "default_fp": ti.f32}
    if args.arch == "cpu" and args.threads:
        init["cpu_max_num_threads"] = args.threads
    ti.init(**init, offline_cache=False)
    records = [measure(ti, n, args) for n in args.sizes]
    if args.out:
        doc = {
            "kind": "peer",
            "peer": f"taichi {ti.__version__}",
            "arch": args.arch,
            "machine": platform.node(),
            "processor": platform.processor(),
            "device": gpu_name() if args.arch == "cuda" else None,
            "records": records,
        }
        with open(args.out, "w") as f:
            json.dump(doc, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
