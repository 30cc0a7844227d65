"""The CPU engine against closed forms of the specification's integrator.

The integrator p' = p + v dt + a dt^2/2, v' = (p' - p)/dt gives v' = v + a dt/2:
every closed form below is solved for exactly this recurrence.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import softbody


def free_point(damping: float, steps: int) -> softbody.Simulation:
    cfg = softbody.Config(rows=1, cols=1, pin="none", damping_coeff=damping)
    sim = softbody.Simulation(cfg)
    sim.step(steps)
    return sim


# float32 note: v = (p' - p) / dt differences two positions of growing size, so the
# relative error grows with the fall (about 6e-5 after 300 steps, 7e-4 after 1000).
@pytest.mark.parametrize("steps", [1, 2, 10, 100, 300])
def test_free_point_without_damping_falls_as_the_integrator_predicts(steps):
    sim = free_point(0.0, steps)
    cfg = sim.config
    # v_n = -g dt n / 2, y_n = -g dt^2 n (n + 1) / 4.
    y = -cfg.gravity * cfg.dt**2 * steps * (steps + 1) / 4
    vy = -cfg.gravity * cfg.dt * steps / 2
    np.testing.assert_allclose(sim.positions[0, 0], [0.0, y], rtol=2e-4, atol=1e-7)
    np.testing.assert_allclose(sim.velocities[0, 0], [0.0, vy], rtol=5e-4, atol=1e-7)


@pytest.mark.parametrize("steps", [5, 200, 300, 3000])
def test_free_point_with_damping_matches_the_geometric_closed_form(steps):
    sim = free_point(0.03, steps)
    cfg = sim.config
    lam = 1 - 0.5 * cfg.dt * cfg.damping_coeff / cfg.mass
    beta = -0.5 * cfg.gravity * cfg.dt
    v = beta * (1 - lam**steps) / (1 - lam)
    y = cfg.dt * beta / (1 - lam) * (steps - lam * (1 - lam**steps) / (1 - lam))
    rtol = 1e-4 if steps <= 300 else 2e-3  # see the float32 note above
    np.testing.assert_allclose(sim.positions[0, 0, 1], y, rtol=rtol)
    np.testing.assert_allclose(sim.velocities[0, 0, 1], v, rtol=rtol)
    if steps == 3000:  # terminal velocity of the damped fall: -m g / d
        terminal = -cfg.mass * cfg.gravity / cfg.damping_coeff
        assert sim.velocities[0, 0, 1] == pytest.approx(terminal, rel=rtol)


def test_hanging_column_settles_to_the_static_extensions_of_its_weight():
    rows = 10
    cfg = softbody.Config(rows=rows, cols=1, pin="top")
    sim = softbody.Simulation(cfg)
    sim.step(20_000)
    y = sim.positions[:, 0, 1].astype(np.float64)
    # Spring i (between points i and i+1) carries the weight of the points below it.
    weight_below = (rows - 1 - np.arange(rows - 1)) * cfg.mass * cfg.gravity
    extension = weight_below / cfg.spring_coeff
    np.testing.assert_allclose(-np.diff(y), cfg.rest_length + extension, atol=2e-5)
    assert np.all(np.abs(sim.velocities) < 1e-4)
    assert np.all(sim.positions[:, 0, 0] == 0.0)


def test_two_masses_on_one_spring_oscillate_at_the_integrators_frequency():
    stretch = 0.1
    cfg = softbody.Config(rows=1, cols=2, pin="none", damping_coeff=0.0, gravity_enabled=False)
    sim = softbody.Simulation(cfg)
    start = np.array([[[0.0, 0.0], [cfg.rest_length + stretch, 0.0]]], dtype=np.float32)
    sim.set_state(start)
    omega2 = 2 * cfg.spring_coeff / cfg.mass  # relative coordinate, reduced mass m/2
    # x' = x + v' dt, v' = v - omega^2 x dt / 2: trace 2 - omega^2 dt^2 / 2, det 1.
    theta = math.acos(1 - omega2 * cfg.dt**2 / 4)
    x1 = stretch * (1 - 0.5 * omega2 * cfg.dt**2)
    c = (x1 - stretch * math.cos(theta)) / math.sin(theta)
    xs = []
    for _ in range(2000):
        sim.step(1)
        p = sim.positions[0]
        xs.append(float(p[1, 0]) - float(p[0, 0]) - cfg.rest_length)
    # The centre of mass stays still but for float32 velocity rounding, which random-walks
    # (v = (p' - p) / dt at |p| ~ 1 carries ~1e-5 m/s per step): ~2e-3 m after 2000 steps.
    assert float(p[0, 0] + p[1, 0]) == pytest.approx(cfg.rest_length + stretch, abs=5e-3)
    n = np.arange(1, 2001)
    expected = stretch * np.cos(n * theta) + c * np.sin(n * theta)
    # Observed within 4e-6 m of 0.1 m; the continuous-time frequency would be 41% off.
    np.testing.assert_allclose(xs, expected, atol=5e-5)
    # The frequency from upward zero crossings agrees with theta / (2 pi dt).
    xs = np.array(xs)
    ups = np.flatnonzero((xs[:-1] < 0) & (xs[1:] >= 0))
    frac = xs[ups] / (xs[ups] - xs[ups + 1])
    crossings = ups + frac
    period_steps = np.diff(crossings).mean()
    assert 1 / (period_steps * cfg.dt) == pytest.approx(theta / (2 * math.pi * cfg.dt), rel=1e-3)
