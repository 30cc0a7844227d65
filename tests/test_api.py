"""The Simulation API on the CPU backend: validation, state, pins, forces, persistence."""

from __future__ import annotations

import numpy as np
import pytest
import softbody
from conftest import bits
from softbody import ConfigError, SimulationDiverged, StateError


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("rows", 0),
        ("cols", -3),
        ("rows", 2.5),
        ("rows", True),
        ("spacing", 0.0),
        ("spring_coeff", -1.0),
        ("spring_coeff", float("nan")),
        ("rest_length", float("inf")),
        ("damping_coeff", -0.1),
        ("mass", 0.0),
        ("gravity", -9.81),
        ("external_magnitude", -1.0),
        ("dt", 0.0),
        ("dt", 2.0),
        ("pin", "left"),
        ("seed", -1),
        ("seed", 1 << 64),
        ("gravity_enabled", "yes"),
    ],
)
def test_bad_config_names_field_value_and_range(field, value):
    with pytest.raises(ConfigError) as info:
        softbody.Config(**{field: value})
    err = info.value
    assert isinstance(err, ValueError)
    assert err.field == field
    assert field in str(err) and repr(value) in str(err) and "expected" in str(err)


def test_too_many_points_is_rejected_before_any_allocation():
    with pytest.raises(ConfigError, match="rows\\*cols"):
        softbody.Config(rows=65536, cols=65536)


def test_defaults_are_the_specifications():
    c = softbody.Config()
    assert (c.spring_coeff, c.rest_length, c.damping_coeff, c.mass, c.gravity, c.dt) == (
        10.0,
        1.0,
        0.03,
        0.01,
        9.81,
        0.01,
    )
    assert c.pin == "corners" and c.gravity_enabled
    sim = softbody.Simulation(softbody.Config(rows=3, cols=4))
    pos = sim.positions
    assert pos.dtype == np.float32 and pos.shape == (3, 4, 2) and pos.flags.c_contiguous
    assert pos[2, 3].tolist() == [3.0, -2.0]
    assert sim.pinned.tolist()[0] == [True, False, False, True]


def test_bad_arguments_are_clear_errors():
    sim = softbody.Simulation(softbody.Config(rows=4, cols=5))
    with pytest.raises(ConfigError, match="threads"):
        softbody.Simulation(softbody.Config(), threads=0)
    with pytest.raises(ConfigError, match="backend"):
        softbody.Simulation(softbody.Config(), backend="tpu")
    with pytest.raises(ConfigError, match="n="):
        sim.step(-1)
    with pytest.raises(ConfigError, match="row"):
        sim.apply_force(4, 0, 1.0, 0.0)
    with pytest.raises(ConfigError, match="fx"):
        sim.apply_force(0, 0, float("nan"), 0.0)
    with pytest.raises(StateError, match="float32"):
        sim.set_state(np.zeros((4, 5, 2)))
    with pytest.raises(StateError, match="shape"):
        sim.set_state(np.zeros((5, 4, 2), np.float32))
    with pytest.raises(StateError, match="finite"):
        sim.set_state(np.full((4, 5, 2), np.nan, np.float32))
    with pytest.raises(StateError, match="bool"):
        sim.set_pinned(np.zeros((4, 5), np.int8))
    assert sim.step_count == 0  # nothing ran


def test_reading_state_gives_copies():
    sim = softbody.Simulation(softbody.Config(rows=3, cols=3))
    pos = sim.positions
    pos[:] = 99
    assert sim.positions.max() < 99
    sim.pinned[:] = False
    assert sim.pinned.any()


def test_gravity_can_be_switched_at_any_step():
    cfg = softbody.Config(rows=1, cols=1, pin="none", damping_coeff=0.0)
    sim = softbody.Simulation(cfg)
    sim.step(10)
    sim.gravity_enabled = False
    v = sim.velocities.copy()
    sim.step(10)
    np.testing.assert_allclose(sim.velocities, v, rtol=1e-5)  # no force: constant velocity
    with pytest.raises(ConfigError):
        sim.gravity_enabled = "off"


def test_user_force_moves_a_point_and_clearing_it_stops():
    cfg = softbody.Config(rows=1, cols=1, pin="none", damping_coeff=0.0, gravity_enabled=False)
    sim = softbody.Simulation(cfg)
    sim.apply_force(0, 0, 0.02, 0.0)
    sim.apply_force(0, 0, 0.01, 0.0)  # forces on a point add up
    sim.step(1)
    assert sim.velocities[0, 0, 0] == pytest.approx(0.5 * 0.03 / cfg.mass * cfg.dt, rel=1e-5)
    sim.clear_forces(0, 0)
    v = sim.velocities
    sim.step(5)
    np.testing.assert_allclose(sim.velocities, v, rtol=1e-5)  # no force: v stays (to rounding)
    assert np.all(sim.forces == 0)


def test_pins_can_be_set_by_mode_mask_and_point():
    sim = softbody.Simulation(softbody.Config(rows=5, cols=6))
    sim.set_pin_mode("top")
    assert sim.pinned[0].all() and not sim.pinned[1:].any()
    sim.pin(3, 3)
    sim.pin(0, 0, False)
    sim.step(50)
    top = softbody.Simulation(softbody.Config(rows=5, cols=6)).positions
    assert np.array_equal(sim.positions[0, 1:], top[0, 1:])
    assert np.array_equal(sim.positions[3, 3], top[3, 3])
    assert not np.array_equal(sim.positions[0, 0], top[0, 0])


def test_set_state_velocities_are_used_and_read_back():
    cfg = softbody.Config(
        rows=2, cols=3, pin="none", gravity_enabled=False, damping_coeff=0.0, spring_coeff=0.0
    )
    sim = softbody.Simulation(cfg)
    pos = sim.positions
    vel = np.full_like(pos, 0.5)
    sim.set_state(pos, vel)
    assert np.array_equal(sim.velocities, vel)
    sim.step(4)
    np.testing.assert_allclose(sim.positions, pos + 4 * 0.5 * cfg.dt, rtol=1e-6)


def test_divergence_raises_naming_the_step_and_keeps_the_last_finite_state():
    cfg = softbody.Config(rows=6, cols=6, spring_coeff=1e9, dt=1.0, pin="none")
    sim = softbody.Simulation(cfg)
    pos = sim.positions
    pos[2, 2, 0] += 0.3
    sim.set_state(pos)
    with pytest.raises(SimulationDiverged) as info:
        sim.step(10_000)
    assert info.value.step == sim.step_count < 10_000
    assert f"step {sim.step_count}" in str(info.value)
    assert np.all(np.isfinite(sim.positions)) and np.all(np.isfinite(sim.velocities))


def test_save_and_load_round_trip_bit_for_bit(tmp_path):
    cfg = softbody.Config(rows=9, cols=7, external_magnitude=0.01, seed=11)
    straight = softbody.Simulation(cfg, threads=2)
    saved = softbody.Simulation(cfg, threads=1)
    for sim in (straight, saved):
        sim.apply_force(4, 4, 0.01, 0.0)
        sim.pin(8, 6)
        sim.step(120)
        sim.gravity_enabled = False
    saved.save(tmp_path / "run.npz")
    loaded = softbody.Simulation.load(tmp_path / "run.npz", threads=3)
    assert loaded.config == cfg and loaded.step_count == 120 and not loaded.gravity_enabled
    assert np.array_equal(bits(loaded.positions), bits(saved.positions))
    assert np.array_equal(bits(loaded.velocities), bits(saved.velocities))
    assert np.array_equal(loaded.pinned, saved.pinned)
    assert np.array_equal(loaded.forces, saved.forces)
    straight.step(80)
    loaded.step(80)
    assert np.array_equal(bits(loaded.positions), bits(straight.positions))
    assert np.array_equal(bits(loaded.velocities), bits(straight.velocities))


def test_reset_returns_to_the_configured_start():
    cfg = softbody.Config(rows=4, cols=4)
    sim = softbody.Simulation(cfg)
    start = sim.positions
    sim.apply_force(1, 1, 1.0, 1.0)
    sim.set_pin_mode("none")
    sim.gravity_enabled = False
    sim.step(30)
    sim.reset()
    assert sim.step_count == 0 and sim.gravity_enabled and np.array_equal(sim.positions, start)
    assert np.array_equal(sim.pinned, softbody.Simulation(cfg).pinned)
    assert not sim.forces.any()


def test_cuda_absent_is_a_clear_error_and_cpu_keeps_working():
    if "cuda" in softbody.available_backends():
        pytest.skip("a CUDA GPU is present here")
    with pytest.raises(softbody.BackendUnavailableError, match="cuda"):
        softbody.Simulation(softbody.Config(rows=2, cols=2), backend="cuda")
    assert "cpu" in softbody.available_backends()
    softbody.Simulation(softbody.Config(rows=2, cols=2)).step(3)


def test_float32_underflow_and_strings_are_rejected():
    for field, value in (("mass", 1e-50), ("dt", 1e-45), ("spacing", "2.0")):
        with pytest.raises(ConfigError, match=field):
            softbody.Config(**{field: value})
    sim = softbody.Simulation(softbody.Config(rows=2, cols=2))
    with pytest.raises(ConfigError, match="fx"):
        sim.apply_force(0, 0, "1.5", 0.0)
    sim.apply_force(0, 0, 9e29, 0.0)
    with pytest.raises(ConfigError, match="total force"):
        sim.apply_force(0, 0, 9e29, 0.0)  # the sum would leave the allowed range
    assert sim.forces[0, 0, 0] == np.float32(9e29)  # the rejected call changed nothing


def test_rest_length_left_to_spacing_keeps_following_it():
    assert softbody.Config(spacing=2.0).replace(spacing=3.0).rest_length == 3.0
    assert softbody.Config(spacing=2.0, rest_length=1.5).replace(spacing=3.0).rest_length == 1.5


def test_save_writes_exactly_the_path_given_and_load_checks_the_file(tmp_path):
    sim = softbody.Simulation(softbody.Config(rows=3, cols=3))
    sim.save(tmp_path / "run")
    assert (tmp_path / "run").exists()
    assert softbody.Simulation.load(tmp_path / "run").step_count == 0
    np.savez(tmp_path / "other.npz", positions=sim.positions)
    with pytest.raises(StateError, match="not a softbody save"):
        softbody.Simulation.load(tmp_path / "other.npz")


def test_a_step_whose_velocity_overflows_is_a_divergence():
    # Finite positions (below 1e34 m) whose velocity (p - p_prev) / dt passes float32's
    # largest (3.4e38 m/s): one free point pushed hard, dt = 1e-6 s, no damping.
    cfg = softbody.Config(
        rows=1, cols=1, pin="none", mass=1e-20, dt=1e-6, gravity=0.0, damping_coeff=0.0
    )
    sim = softbody.Simulation(cfg)
    sim.apply_force(0, 0, 1e24, 0.0)
    sim.step(5)
    x5 = sim.positions[0, 0, 0]
    sim.step(1)
    x6, v6 = sim.positions[0, 0, 0], sim.velocities[0, 0, 0]
    # The next step, by the specification's formula in float32: finite, its velocity not.
    gain = np.float32(dict(softbody._core.step_constants(cfg, False, 0.0))["gain"])
    with np.errstate(over="ignore"):
        x7 = x6 + ((x6 - x5) + gain * np.float32(1e24))
        assert np.isfinite(x7) and np.isinf((x7 - x6) / np.float32(cfg.dt))
    with pytest.raises(softbody.SimulationDiverged) as info:
        sim.step(10)
    assert info.value.step == 6 and sim.step_count == 6
    assert sim.positions[0, 0, 0] == x6 and sim.velocities[0, 0, 0] == v6
    assert np.isfinite(sim.velocities).all()


def test_divergence_leaves_exactly_the_last_committed_state():
    cfg = softbody.Config(rows=6, cols=6, spring_coeff=1e9, dt=1.0, pin="none")
    pos = softbody.Simulation(cfg).positions
    pos[2, 2, 0] += 0.3

    def started():
        sim = softbody.Simulation(cfg, threads=2)
        sim.set_state(pos)
        return sim

    sim = started()
    with pytest.raises(SimulationDiverged):
        sim.step(10_000)
    fresh = started()
    fresh.step(sim.step_count)  # the same number of steps, stopped before the bad one
    assert np.array_equal(bits(sim.positions), bits(fresh.positions))
    assert np.array_equal(bits(sim.velocities), bits(fresh.velocities))


def test_to_backend_carries_the_state_so_the_run_continues_bit_for_bit():
    cfg = softbody.Config(rows=7, cols=9, external_magnitude=0.01, seed=5)
    straight = softbody.Simulation(cfg, threads=1)
    moved = softbody.Simulation(cfg, threads=2)
    for sim in (straight, moved):
        sim.apply_force(3, 4, 0.02, 0.01)
        sim.pin(6, 8)
        sim.step(60)
        sim.gravity_enabled = False
    moved = moved.to_backend("cpu", threads=3)
    assert moved.step_count == 60 and not moved.gravity_enabled
    straight.step(60)
    moved.step(60)
    assert np.array_equal(bits(moved.positions), bits(straight.positions))
    assert np.array_equal(bits(moved.velocities), bits(straight.velocities))
