"""Random call sequences on the CPU engine and every exact CUDA engine (the default and
each steps_per_pass), compared bit for bit after every call: steps of many lengths,
user forces (the special list growing past its capacity), pins, gravity and random
force switches, set_state and divergence. Run under the host emulation
(run_parity.sh runs it):  python fuzz_parity.py [seed ...]"""

import sys

import numpy as np
import softbody
from softbody.backends import cuda_loader

GRIDS = [(5, 7), (1, 33), (37, 53), (70, 20), (3, 130), (150, 9)]


def same(a, b):
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and np.array_equal(a.view(np.uint32), b.view(np.uint32))


def run(seed: int, calls: int = 40) -> None:
    rng = np.random.default_rng(seed)
    rows, cols = GRIDS[seed % len(GRIDS)]
    cfg = softbody.Config(
        rows=rows,
        cols=cols,
        external_magnitude=float(rng.choice([0.0, 0.003])),
        seed=seed,
        pin=softbody.PIN_MODES[seed % len(softbody.PIN_MODES)],
    )
    sims = {"cpu": softbody.Simulation(cfg, backend="cpu")}
    sims["default"] = softbody.Simulation(cfg, backend="cuda")
    for k in cuda_loader.STEPS_PER_PASS:
        sims[f"steps_per_pass={k}"] = softbody.Simulation(cfg, backend="cuda", steps_per_pass=k)
    log: list[str] = []
    cpu = sims["cpu"]
    for _ in range(calls):
        op = int(rng.integers(0, 11))
        r, c = int(rng.integers(rows)), int(rng.integers(cols))
        if op <= 3:
            n = int(rng.choice([1, 2, 3, 7, 8, 9, 17, 64, 150]))
            log.append(f"step({n})")
            for s in sims.values():
                s.step(n)
        elif op == 4:
            f = rng.normal(0, 0.05, 2)
            log.append(f"apply_force({r}, {c})")
            for s in sims.values():
                s.apply_force(r, c, float(f[0]), float(f[1]))
        elif op == 5:
            one = bool(rng.random() < 0.7)
            log.append(f"clear_forces({r}, {c})" if one else "clear_forces()")
            for s in sims.values():
                if one:
                    s.clear_forces(r, c)
                else:
                    s.clear_forces()
        elif op == 6:
            p = bool(rng.random() < 0.6)
            log.append(f"pin({r}, {c}, {p})")
            for s in sims.values():
                s.pin(r, c, p)
        elif op == 7:
            g, e = bool(rng.random() < 0.5), float(rng.choice([0.0, 0.001, 0.01]))
            log.append(f"gravity {g}, external {e}")
            for s in sims.values():
                s.gravity_enabled, s.external_magnitude = g, e
        elif op == 8:
            base = cpu.positions
            pos = (base + rng.normal(0, 0.01, base.shape)).astype(np.float32)
            vel = rng.normal(0, 0.1, base.shape).astype(np.float32)
            log.append("set_state")
            for s in sims.values():
                s.set_state(pos, vel)
        elif op == 9:
            for _ in range(int(rng.integers(1, 30))):
                rr, cc = int(rng.integers(rows)), int(rng.integers(cols))
                for s in sims.values():
                    s.apply_force(rr, cc, 0.01, -0.01)
            log.append("many forces")
        else:  # springs 1e20 times as long: a divergence, then the state back
            before = cpu.positions, cpu.velocities
            scale = np.float32(rng.choice([1e20, 1e19]))
            n = int(rng.choice([1, 5, 40]))
            log.append(f"diverge x{scale:g} step({n})")
            failed = {}
            for label, s in sims.items():
                s.set_state(before[0] * scale, before[1])
                try:
                    s.step(n)
                    failed[label] = None
                except softbody.SimulationDiverged as exc:
                    failed[label] = exc.step
            assert len(set(failed.values())) == 1, (seed, log, failed)
            log[-1] += f" -> diverged at {failed['cpu']}"
        for label, s in sims.items():
            assert s.step_count == cpu.step_count, (seed, label, log)
            for what in ("positions", "velocities", "previous_positions"):
                ok = same(getattr(cpu, what), getattr(s, what))
                assert ok, f"seed {seed}: {label} {what} differ after {log}"
        if op == 10:
            for s in sims.values():
                s.set_state(*before)
    diverged = sum("diverged at" in e and not e.endswith("None") for e in log)
    print(
        f"seed {seed} ({rows}x{cols}, {cfg.pin}): {calls} calls, {cpu.step_count} steps, "
        f"{diverged} divergences, same bits"
    )


if __name__ == "__main__":
    for seed in [int(a) for a in sys.argv[1:]] or range(6):
        run(seed)
