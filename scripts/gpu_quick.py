#!/usr/bin/env python3
"""Quick GPU timing through the public API: point-steps/s of each backend and
steps_per_pass at a few sizes (CUDA events on sim.stream), the small-grid call pattern
(fresh simulation, one warm-up call, five calls of step(2000), us per step each), and
the device copy bandwidth. For tuning between full `softbody bench gpu` runs.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def main() -> int:
    import cupy as cp
    import softbody
    from softbody.bench.hardware import device_copy_bandwidth

    out = {"device": cp.cuda.runtime.getDeviceProperties(0)["name"].decode(), "records": []}
    gbps = device_copy_bandwidth()["gbps"]
    out["device_copy_gbps"] = gbps
    print(f"device copy: {gbps:.0f} GB/s", flush=True)
    s, e = cp.cuda.Event(), cp.cuda.Event()
    sizes = [int(a) for a in sys.argv[1:]] or [1024, 4096, 8192]
    for backend in ("cuda", "cuda-fast"):
        for n in sizes:
            for k in (None, *softbody.steps_per_pass_options(backend)):
                sim = softbody.Simulation(
                    softbody.Config(rows=n, cols=n), backend=backend, steps_per_pass=k
                )
                steps = max(64, int(2e10 / (n * n * 50)) // 64 * 64)
                sim.step(steps)
                times = []
                for _ in range(5):
                    s.record(sim.stream)
                    sim.step(steps)
                    e.record(sim.stream)
                    e.synchronize()
                    times.append(cp.cuda.get_elapsed_time(s, e) / 1e3)
                rate = n * n * steps / np.median(times)
                rec = {
                    "backend": backend,
                    "size": n,
                    "steps_per_pass": k,
                    "resolved": sim.steps_per_pass,
                    "point_steps_per_s": rate,
                    "min": n * n * steps / max(times),
                    "max": n * n * steps / min(times),
                }
                out["records"].append(rec)
                print(
                    f"{backend:9} {n:5}^2 k={k!s:4} ({sim.steps_per_pass}): {rate / 1e9:7.1f} G "
                    f"[{rec['min'] / 1e9:.1f}-{rec['max'] / 1e9:.1f}] {24 * rate / 1e9:.0f} GB/s model",
                    flush=True,
                )
                del sim
    for backend in ("cuda", "cuda-fast"):
        for n in (64, 256):
            sim = softbody.Simulation(softbody.Config(rows=n, cols=n), backend=backend)
            sim.step(2000)
            per = []
            for _ in range(5):
                s.record(sim.stream)
                sim.step(2000)
                e.record(sim.stream)
                e.synchronize()
                per.append(cp.cuda.get_elapsed_time(s, e) * 1e3 / 2000)
            out["records"].append(
                {"backend": backend, "size": n, "pattern": "5 x step(2000)", "us_per_step": per}
            )
            print(
                f"{backend:9} {n}^2 5 x step(2000): "
                + " ".join(f"{p:.2f}" for p in per)
                + " us/step"
                f" (resident={sim.engine.resident})",
                flush=True,
            )
    if len(sys.argv) > 0:
        with open("/tmp/gpu_quick.json", "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
