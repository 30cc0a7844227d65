"""Soak: 10^6 steps through every kind of call, memory flat (CI runs it: ./scripts/test.sh)."""

from __future__ import annotations

import numpy as np
import pytest
import softbody


def rss_kib() -> int:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))


@pytest.mark.slow
def test_a_million_steps_keep_memory_flat(tmp_path):
    cfg = softbody.Config(rows=16, cols=16, external_magnitude=0.005, seed=4)
    sim = softbody.Simulation(cfg, threads=2)
    rounds, per_round = 1000, 1000
    rss = {}
    for r in range(rounds):
        for _ in range(200):  # the viewer's pattern: many small calls
            sim.step(1)
        sim.apply_force(8, 8, 0.001, 0.0)
        sim.step(300)
        sim.clear_forces(8, 8)
        sim.pin(15, 15, r % 2 == 0)
        sim.gravity_enabled = r % 3 != 0
        _ = sim.positions, sim.velocities, sim.pinned, sim.forces
        sim.step(per_round - 500)
        if r % 100 == 50:
            sim.save(tmp_path / "soak.npz")
            sim = softbody.Simulation.load(tmp_path / "soak.npz", threads=2)
        if r in (100, rounds - 1):
            rss[r] = rss_kib()
    assert sim.step_count == rounds * per_round == 10**6
    assert np.all(np.isfinite(sim.positions))
    growth = rss[rounds - 1] - rss[100]
    print(f"RSS after 100 rounds {rss[100]} KiB, after {rounds}: {rss[rounds - 1]} KiB")
    assert growth < 4096, f"RSS grew by {growth} KiB over 900,000 steps"
