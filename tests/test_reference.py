"""The CPU engine against the independent float64 reference, and across thread counts."""

from __future__ import annotations

import numpy as np
import pytest
import softbody
from reference import Reference


def test_grid_agrees_with_the_float64_reference():
    cfg = softbody.Config(rows=33, cols=47, external_magnitude=0.01, seed=7)
    sim = softbody.Simulation(cfg, threads=2)
    ref = Reference(cfg, pinned=sim.pinned)
    for s in range(500):
        if s == 250:
            sim.gravity_enabled = ref.gravity_enabled = False
        if s == 100:
            sim.apply_force(20, 30, 0.05, 0.02)
            ref.forces[20, 30] = [0.05, 0.02]
        if s == 300:
            sim.clear_forces()
            ref.forces[:] = 0
        sim.step(1)
        ref.step(1)
    err = np.abs(sim.positions.astype(np.float64) - ref.p).max()
    # float32 rounding over 500 steps: observed 2.3e-4 m at most (3e-5 median) on a grid
    # 46 m wide; leaving out the user force changes positions by 8e-3 m and the random
    # force by 7e-3 m, so this bound catches either missing.
    assert err < 6e-4, err
    verr = np.abs(sim.velocities.astype(np.float64) - ref.v).max()
    assert verr < 2e-2, verr
    moved = np.abs(ref.p - Reference(cfg).p).max()
    assert moved > 1.0  # the run really did something


@pytest.fixture(scope="module")
def threaded_runs(cores):
    cfg = softbody.Config(rows=61, cols=45, external_magnitude=0.003, seed=3)
    runs = {}
    for threads in sorted({1, 2, 3, cores, 4 * cores}):
        sim = softbody.Simulation(cfg, threads=threads)
        assert sim.threads == threads
        sim.apply_force(30, 10, 0.03, -0.01)
        sim.step(150)
        sim.gravity_enabled = False
        sim.step(150)
        runs[threads] = (sim.positions, sim.velocities)
    return runs


def test_result_is_bit_identical_for_every_thread_count(threaded_runs):
    pos1, vel1 = threaded_runs[1]
    for threads, (pos, vel) in threaded_runs.items():
        assert np.array_equal(pos.view(np.uint32), pos1.view(np.uint32)), threads
        assert np.array_equal(vel.view(np.uint32), vel1.view(np.uint32)), threads


def test_default_threads_is_one_per_core(cores):
    assert softbody.Simulation(softbody.Config(rows=4, cols=4)).threads == cores
