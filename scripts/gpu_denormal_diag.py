"""Where the CUDA parity engine first differs from the CPU engine in the grab scenario.

Found on an H200 (2026-12-13): after 60 grabbed steps of a 40x30 cloth, 2 coordinates
near 1e-36 m differ (cpu -1.5622958e-36, cuda -1.581329e-36); the CPU engine matches an
independent NumPy float32 emulation bit for bit there. Variants: "grab" (the viewer's
pattern), "recapture" (a fresh CUDA graph every step), "constant" (one force, never
changed). Run on the GPU machine after scripts/gpu_session.sh has installed the engine.
"""

import numpy as np
import softbody


def run(variant, steps=60):
    cfg = softbody.Config(rows=40, cols=30)
    cpu, gpu = softbody.Simulation(cfg), softbody.Simulation(cfg, backend="cuda")
    first = None
    for s in range(steps):
        for sim in (cpu, gpu):
            if variant != "constant":
                sim.clear_forces(20, 10)
                sim.apply_force(20, 10, 0.01 * (s % 7), -0.02)
            elif s == 0:
                sim.apply_force(20, 10, 0.01, -0.02)
            if variant == "recapture" and sim is gpu:
                sim.engine._graphs.clear()
            sim.step(1)
        d = cpu.positions.view(np.uint32) != gpu.positions.view(np.uint32)
        if d.any() and first is None:
            w = np.argwhere(d)[:4].tolist()
            first = (
                s,
                int(d.sum()),
                w,
                [repr(cpu.positions[tuple(x)]) for x in w],
                [repr(gpu.positions[tuple(x)]) for x in w],
            )
    print(variant, "captures", gpu.engine.graph_captures, "first mismatch", first)


for v in ("grab", "recapture", "constant"):
    run(v)
