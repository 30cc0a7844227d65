"""The cloth terms beyond the specification (shear and bend springs, tearing, wind,
obstacles) on the CPU engine, against the independent float64 reference, closed forms
and symmetry. All of them off, the engine is the specification's, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import softbody
from conftest import bits
from reference import Reference


@pytest.mark.parametrize("pin", ["top", "corners"])
@pytest.mark.parametrize(
    "shear,bend", [(4.0, 0.0), (0.0, 2.0), (4.0, 2.0)], ids=["shear", "bend", "both"]
)
def test_shear_and_bend_agree_with_the_float64_reference(pin, shear, bend):
    cfg = softbody.Config(rows=21, cols=17, pin=pin, shear_coeff=shear, bend_coeff=bend)
    sim = softbody.Simulation(cfg)
    ref = Reference(cfg, pinned=sim.pinned)
    sim.step(300)
    ref.step(300)
    err = np.abs(sim.positions.astype(np.float64) - ref.p).max()
    # float32 rounding over 300 steps lands near 1e-4 m; leaving the extra springs out
    # moves the cloth by metres, so the bound catches a missing or mis-wired term.
    assert err < 5e-4, err
    plain = Reference(cfg.replace(shear_coeff=0.0, bend_coeff=0.0), pinned=sim.pinned)
    plain.step(300)
    assert np.abs(plain.p - ref.p).max() > 50 * 5e-4


def test_one_diagonal_spring_between_two_masses_follows_the_discrete_solution():
    # A 2x2 grid with only shear springs: two independent diagonal pairs, each two masses
    # on one spring of rest length sqrt(2) (spacing 1).
    stretch = 0.1
    cfg = softbody.Config(
        rows=2,
        cols=2,
        pin="none",
        spring_coeff=0.0,
        shear_coeff=10.0,
        damping_coeff=0.0,
        gravity_enabled=False,
    )
    sim = softbody.Simulation(cfg)
    s = stretch / math.sqrt(2.0)  # along the diagonal (1, -1)
    start = np.array(
        [[[0.0, 0.0], [1.0, 0.0]], [[0.0, -1.0], [1.0 + s, -1.0 - s]]], dtype=np.float32
    )
    sim.set_state(start)
    omega2 = 2 * cfg.shear_coeff / cfg.mass
    theta = math.acos(1 - omega2 * cfg.dt**2 / 4)
    x1 = stretch * (1 - 0.5 * omega2 * cfg.dt**2)
    c = (x1 - stretch * math.cos(theta)) / math.sin(theta)
    xs = []
    for _ in range(1000):
        sim.step(1)
        p = sim.positions.astype(np.float64)
        xs.append(np.linalg.norm(p[1, 1] - p[0, 0]) - math.sqrt(2.0))
        # The other diagonal was at rest and stays there.
        assert np.linalg.norm(p[1, 0] - p[0, 1]) == pytest.approx(math.sqrt(2.0), abs=1e-5)
    n = np.arange(1, 1001)
    np.testing.assert_allclose(xs, stretch * np.cos(n * theta) + c * np.sin(n * theta), atol=5e-5)


def test_a_cloth_draped_over_a_circle_never_enters_it():
    circle = (7.5, -12.0, 4.0)
    cfg = softbody.Config(rows=10, cols=16, pin="none", circles=(circle,), friction=0.3)
    sim = softbody.Simulation(cfg)
    touched = 0
    for _ in range(500):
        sim.step(1)
        d = np.hypot(sim.positions[..., 0] - circle[0], sim.positions[..., 1] - circle[1])
        assert d.min() >= circle[2] * (1 - 1e-6)
        touched += int((d < circle[2] * 1.01).sum())
    assert touched > 0  # it did reach the circle


def test_a_floor_stops_the_cloth():
    cfg = softbody.Config(rows=6, cols=8, pin="none", floor=-20.0)
    sim = softbody.Simulation(cfg)
    sim.step(800)
    y = sim.positions[..., 1]
    assert y.min() >= -20.0 and np.isclose(y.min(), -20.0)


def test_wind_drag_pushes_the_cloth_downwind():
    still = softbody.Simulation(softbody.Config(rows=8, cols=8))
    windy = softbody.Simulation(
        softbody.Config(rows=8, cols=8, wind_velocity=(5.0, 0.0), wind_drag=0.01)
    )
    for sim in (still, windy):
        sim.step(300)
    assert windy.positions[..., 0].mean() > still.positions[..., 0].mean() + 0.1


def test_a_symmetric_pull_tears_symmetric_springs_identically_on_every_thread_count():
    rows, cols = 9, 11
    cfg = softbody.Config(rows=rows, cols=cols, pin="top", tear_strain=0.4, shear_coeff=2.0)
    runs = {}
    for threads in (1, 2, 3):
        sim = softbody.Simulation(cfg, threads=threads)
        sim.apply_force(rows - 1, cols // 2, 0.0, -40.0)
        sim.step(400)
        runs[threads] = (bits(sim.positions), sim.broken_springs)
    first_pos, broken = runs[1]
    for threads in (2, 3):
        assert np.array_equal(runs[threads][0], first_pos) and np.array_equal(
            runs[threads][1], broken
        )
    assert int(np.unpackbits(broken).sum()) > 0
    # Mirror the grid left-right: a right spring of column c is the one of cols-2-c, a
    # down-right diagonal becomes a down-left one, and down springs map to themselves.
    right = (broken & 1) != 0
    down = (broken & 2) != 0
    down_right, down_left = (broken & 4) != 0, (broken & 8) != 0
    assert np.array_equal(down, down[:, ::-1])
    assert np.array_equal(right[:, :-1], right[:, :-1][:, ::-1])
    assert np.array_equal(down_right[:, :-1], down_left[:, 1:][:, ::-1])


def test_torn_springs_are_saved_and_continue_bit_for_bit(tmp_path):
    cfg = softbody.Config(rows=8, cols=9, pin="top", tear_strain=0.3)
    sim = softbody.Simulation(cfg)
    sim.apply_force(7, 4, 0.0, -30.0)
    sim.step(300)
    assert sim.broken_spring_count > 0
    sim.save(tmp_path / "torn.npz")
    back = softbody.Simulation.load(tmp_path / "torn.npz")
    assert back.broken_spring_count == sim.broken_spring_count
    sim.step(100)
    back.step(100)
    assert np.array_equal(bits(back.positions), bits(sim.positions))
    assert np.array_equal(back.broken_springs, sim.broken_springs)


def test_defaults_take_the_specifications_path():
    cfg = softbody.Config(rows=16, cols=16)
    assert not cfg.has_extras and softbody.Simulation(cfg).steps_per_pass > 1
    assert softbody.Simulation(cfg).broken_springs is None
    on = softbody.Config(rows=16, cols=16, shear_coeff=1.0)
    assert on.has_extras and softbody.Simulation(on).steps_per_pass == 1


@pytest.mark.parametrize(
    "field,value",
    [
        ("shear_coeff", -1.0),
        ("shear_coeff", math.inf),
        ("bend_coeff", -0.5),
        ("bend_coeff", math.nan),
        ("tear_strain", 0.0),
        ("tear_strain", -0.1),
        ("tear_strain", math.inf),
        ("wind_drag", -1.0),
        ("wind_velocity", (1.0,)),
        ("wind_velocity", (math.nan, 0.0)),
        ("floor", math.inf),
        ("friction", -0.1),
        ("friction", 1.5),
        ("circles", [(0.0, 0.0)]),
        ("circles", [(0.0, 0.0, 0.0)]),
        ("circles", [(0.0, 0.0, 1.0)] * 17),
    ],
)
def test_every_new_field_is_validated(field, value):
    with pytest.raises(softbody.ConfigError) as info:
        softbody.Config(**{field: value})
    assert info.value.field == field


@pytest.mark.parametrize("backend", ["cuda", "cuda-fast"])
def test_the_cuda_backends_take_the_extras(backend):
    # They run the extended step (tests/test_cuda_extras.py); where CUDA is missing the
    # error says why, as for any config, not that the extras are refused.
    from softbody.backends import cuda

    cfg = softbody.Config(rows=4, cols=4, bend_coeff=1.0)
    reason = cuda.unavailable_reason()
    if reason is not None:
        with pytest.raises(softbody.BackendUnavailableError) as info:
            softbody.Simulation(cfg, backend=backend)
        assert "not available" in str(info.value) and "beyond" not in str(info.value)
    else:
        sim = softbody.Simulation(cfg, backend=backend)
        assert sim.backend == backend and sim.engine.extended and sim.steps_per_pass == 1


def test_reset_mends_torn_springs():
    cfg = softbody.Config(rows=8, cols=9, pin="top", tear_strain=0.3)
    sim = softbody.Simulation(cfg)
    sim.apply_force(7, 4, 0.0, -30.0)
    sim.step(300)
    assert sim.broken_spring_count > 0
    sim.reset()
    assert sim.broken_spring_count == 0 and sim.step_count == 0


def test_with_config_carries_the_exact_state_to_another_config():
    cfg = softbody.Config(rows=9, cols=10, pin="top", tear_strain=0.3, seed=4)
    sim = softbody.Simulation(cfg)
    sim.apply_force(8, 5, 0.0, -30.0)
    sim.step(250)
    assert sim.broken_spring_count > 0
    stiffer = sim.with_config(cfg.replace(shear_coeff=2.0))
    assert stiffer.step_count == sim.step_count and stiffer.config.shear_coeff == 2.0
    assert np.array_equal(bits(stiffer.positions), bits(sim.positions))
    assert np.array_equal(stiffer.broken_springs, sim.broken_springs)
    # Back to the same config: it continues exactly as the original.
    same = sim.with_config(cfg)
    sim.step(40)
    same.step(40)
    assert np.array_equal(bits(same.positions), bits(sim.positions))
    with pytest.raises(softbody.StateError, match="torn springs"):
        sim.with_config(cfg.replace(tear_strain=None))
    with pytest.raises(softbody.StateError, match="grid"):
        sim.with_config(cfg.replace(rows=10))


@pytest.mark.parametrize(
    "field,value", [("circles", np.array(3)), ("wind_velocity", np.array(2.0))]
)
def test_zero_dimensional_arrays_are_rejected_by_name(field, value):
    with pytest.raises(softbody.ConfigError) as info:
        softbody.Config(**{field: value})
    assert info.value.field == field
