"""The extended step (shear and bend springs, tearing, wind with drag, a floor and circles
with friction) on the CUDA engine, against the CPU engine bit for bit.

Both CUDA backends run the one exact extended kernel (cuda/softbody.cu
``extended_kernel``) when a config has any term beyond the specification, so "cuda"
and "cuda-fast" must both equal "cpu" in every bit: positions, velocities, previous
positions, torn springs, the step a run diverges at. GPU tests carry the ``gpu`` mark
and skip, with the reason, where CuPy or a CUDA device is missing; the tests at the end
need neither and run everywhere (CI).
"""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest
import softbody
from conftest import assert_diverges_alike
from reference import Reference
from softbody import _core, contract
from softbody.backends import cuda
from test_cuda_parity import assert_same_bits

REASON = cuda.unavailable_reason()
needs_cuda = pytest.mark.skipif(REASON is not None, reason=f"CUDA backend unavailable: {REASON}")

#: Every term alone and the combinations that interact (tearing with each spring
#: family, the obstacles together, everything at once). ``pull`` is the user force of
#: the run's middle segment (N, on the bottom middle point): strong where springs tear.
TERMS: dict[str, dict] = {
    "shear": dict(shear_coeff=4.0),
    "bend": dict(bend_coeff=2.0),
    "shear+bend": dict(shear_coeff=4.0, bend_coeff=2.0),
    "tear": dict(tear_strain=0.3),
    "tear+shear+bend": dict(tear_strain=0.25, shear_coeff=3.0, bend_coeff=1.0),
    "wind": dict(wind_velocity=(5.0, 1.5), wind_drag=0.01),
    "floor": dict(floor=-19.0, friction=0.4),
    "circles": dict(circles=((8.0, -21.0, 3.0), (1.0, -10.0, 1.5)), friction=0.3),
    "floor+circles": dict(floor=-19.5, circles=((8.0, -18.0, 2.5),), friction=1.0),
    "everything": dict(
        shear_coeff=4.0,
        bend_coeff=1.5,
        tear_strain=0.35,
        wind_velocity=(3.0, -1.0),
        wind_drag=0.02,
        floor=-19.0,
        circles=((8.0, -17.0, 2.0), (14.0, -12.0, 1.0)),
        friction=0.5,
    ),
}
PULL = {"tear": (0.0, -40.0), "tear+shear+bend": (0.0, -60.0), "everything": (0.0, -60.0)}


def config(terms: str, rows: int = 21, cols: int = 17, pin: str = "top", **more):
    fields = dict(rows=rows, cols=cols, pin=pin, external_magnitude=0.002, seed=5)
    return softbody.Config(**{**fields, **TERMS[terms], **more})


def compare(cpu: softbody.Simulation, others: dict, when: str) -> None:
    pos, vel, prev = cpu.positions, cpu.velocities, cpu.previous_positions
    broken = cpu.broken_springs
    for label, sim in others.items():
        assert sim.step_count == cpu.step_count, (label, when)
        assert_same_bits(pos, sim.positions, f"positions {label} {when}")
        assert_same_bits(vel, sim.velocities, f"velocities {label} {when}")
        got_prev = sim.previous_positions
        assert (prev is None) == (got_prev is None), (label, when)
        if prev is not None:
            assert_same_bits(prev, got_prev, f"previous positions {label} {when}")
        got = sim.broken_springs
        assert (broken is None) == (got is None), (label, when)
        if broken is not None:
            assert got.dtype == np.uint8 and got.shape == broken.shape
            assert np.array_equal(broken, got), f"broken springs {label} {when}"
        assert sim.broken_spring_count == cpu.broken_spring_count, (label, when)


def cuda_engines(cfg: softbody.Config) -> dict[str, softbody.Simulation]:
    sims = {
        "cuda": softbody.Simulation(cfg, backend="cuda"),
        "cuda-fast": softbody.Simulation(cfg, backend="cuda-fast"),
    }
    for label, sim in sims.items():
        assert sim.backend == label and sim.engine.extended and sim.steps_per_pass == 1
    return sims


def scripted_run(cfg: softbody.Config, sims: dict, pull=(0.5, -2.0), check=None) -> None:
    """About 400 steps through every control: random force on and off, gravity off and
    on, a user force and its removal, set_state (a velocity-mode step), a new pin.
    ``check(when)`` runs after each segment."""
    rows, cols = cfg.rows, cfg.cols
    every = list(sims.values())

    def run(n: int, when: str) -> None:
        for sim in every:
            sim.step(n)
        if check is not None:
            check(when)

    if check is not None:
        check("at the start")
    run(120, "after 120 steps (random force, gravity on)")
    for sim in every:
        sim.gravity_enabled = False
        sim.external_magnitude = 0.0
    run(40, "after gravity and the random force were switched off")
    for sim in every:
        sim.apply_force(rows - 1, cols // 2, *pull)
        sim.gravity_enabled = True
    run(100, "with a user force")
    for sim in every:
        sim.clear_forces()
        sim.external_magnitude = 0.002
    run(40, "after the user force was removed")
    rng = np.random.default_rng(rows * 7919 + cols)
    base = every[0].positions
    pos = (base + rng.normal(0, 0.01, base.shape)).astype(np.float32)
    vel = rng.normal(0, 0.1, base.shape).astype(np.float32)
    for sim in every:
        sim.set_state(pos, vel)
    if check is not None:
        check("after set_state")
    run(1, "one step after set_state (velocity mode)")
    run(49, "after set_state")
    for sim in every:
        sim.pin(rows - 1, 0)
    run(50, "after pinning a bottom corner")


def lockstep(cfg: softbody.Config, pull=(0.5, -2.0)):
    cpu = softbody.Simulation(cfg, backend="cpu")
    gpus = cuda_engines(cfg)
    scripted_run(cfg, {"cpu": cpu, **gpus}, pull, check=lambda when: compare(cpu, gpus, when))
    assert cpu.step_count == 400
    return cpu


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("pin", ["top", "corners"])
@pytest.mark.parametrize("terms", list(TERMS))
def test_every_term_bit_for_bit_with_the_cpu(terms, pin):
    cfg = config(terms, pin=pin)
    pull = PULL.get(terms, (0.5, -2.0))
    cpu = lockstep(cfg, pull)
    assert np.isfinite(cpu.positions).all()
    if cfg.tear_strain is not None:
        assert cpu.broken_spring_count > 0, "the pull tears springs"
    # The term mattered: without it the same run ends elsewhere.
    plain = softbody.Simulation(config("shear", pin=pin, shear_coeff=0.0))
    scripted_run(cfg, {"plain": plain}, pull)
    assert not np.array_equal(plain.positions, cpu.positions)


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("rows,cols", [(1, 1), (1, 7), (7, 1), (2, 2), (3, 3), (2, 5), (130, 97)])
def test_every_grid_shape_with_everything_on(rows, cols):
    cfg = config("everything", rows=rows, cols=cols, pin="corners")
    lockstep(cfg, PULL["everything"])


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("friction", [0.3, 1.0])
def test_a_cloth_sliding_on_the_floor_and_over_circles(friction):
    # Many contacts (every point on the floor for most of the run, moving sideways): a
    # friction step rounded differently would show within a few steps.
    cfg = softbody.Config(
        rows=4,
        cols=120,
        pin="none",
        floor=-50.0,
        circles=((30.0, -52.0, 3.0), (70.0, -49.0, 1.0)),
        friction=friction,
        shear_coeff=2.0,
    )
    cpu = softbody.Simulation(cfg)
    gpus = cuda_engines(cfg)
    start = cpu.positions
    start[..., 1] -= 46.0 - start[..., 0] * 0.005  # a strip just above the floor, tilted
    vel = np.zeros_like(start)
    vel[..., 0] = 4.0  # sliding to the right, into the circles
    for sim in (cpu, *gpus.values()):
        sim.set_state(start, vel)
        sim.step(300)
    compare(cpu, gpus, "after 300 steps on the floor")
    y = cpu.positions[..., 1]
    assert (y == np.float32(-50.0)).sum() > cfg.cols // 2  # lying on it


@pytest.mark.gpu
@needs_cuda
def test_tearing_matches_step_by_step():
    # One step per call: the torn bits of every step, not only at checkpoints.
    cfg = config("tear+shear+bend", rows=9, cols=11)
    cpu = softbody.Simulation(cfg)
    gpus = cuda_engines(cfg)
    sims = [cpu, *gpus.values()]
    for sim in sims:
        sim.apply_force(8, 5, 0.0, -60.0)
    counts = []
    for s in range(300):
        for sim in sims:
            sim.step(1)
        compare(cpu, gpus, f"after step {s + 1}")
        counts.append(cpu.broken_spring_count)
    assert counts[-1] > 0 and counts[0] == 0  # it tore during the run


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("terms", ["shear+bend", "floor+circles", "wind"])
@pytest.mark.parametrize("pre_steps", [0, 3])
def test_divergence_is_reported_at_the_same_step(terms, pre_steps):
    cfg = config(terms, rows=24, cols=31, spring_coeff=2000.0, dt=0.1, external_magnitude=0.0)
    sims = {"cpu": softbody.Simulation(cfg), **cuda_engines(cfg)}
    assert_diverges_alike(sims, pre_steps, compare)


@pytest.mark.gpu
@needs_cuda
def test_a_diverging_step_commits_no_torn_springs():
    # (A tearing cloth shreds before it overflows, so the failure is set up: a point far
    # away makes its springs' squared lengths infinite; they would tear in this step,
    # and the intact ones make the neighbours non-finite.)
    cfg = config("tear+shear+bend", rows=10, cols=9)
    cpu = softbody.Simulation(cfg)
    gpus = cuda_engines(cfg)
    sims = [cpu, *gpus.values()]
    for sim in sims:
        sim.apply_force(9, 4, 0.0, -60.0)
        sim.step(150)
    torn_before = cpu.broken_springs
    assert torn_before.any()
    far = cpu.positions
    far[2, 3] = (1e30, 1e30)
    for sim in sims:
        sim.set_state(far)
        with pytest.raises(softbody.SimulationDiverged) as info:
            sim.step(10)
        assert info.value.step == 150
        assert np.array_equal(sim.broken_springs, torn_before)
    compare(cpu, gpus, "after the failed step")


@pytest.mark.gpu
@needs_cuda
def test_divergence_in_velocity_mode():
    cfg = config("shear+bend", rows=8, cols=9)
    cpu = softbody.Simulation(cfg)
    gpus = cuda_engines(cfg)
    vel = np.full((8, 9, 2), 3e38, dtype=np.float32)
    failed = set()
    for sim in (cpu, *gpus.values()):
        sim.step(3)
        sim.set_state(sim.positions, vel)
        with pytest.raises(softbody.SimulationDiverged) as info:
            sim.step(10)
        failed.add(info.value.step)
    assert len(failed) == 1 and min(failed) >= 3, failed
    compare(cpu, gpus, "after a failed velocity-mode step")


def torn(backend: str) -> softbody.Simulation:
    sim = softbody.Simulation(config("tear+shear+bend", rows=10, cols=9), backend=backend)
    sim.apply_force(9, 4, 0.0, -60.0)
    sim.step(250)
    assert sim.broken_spring_count > 0
    return sim


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("saver,loader", [("cuda", "cpu"), ("cpu", "cuda"), ("cuda", "cuda")])
def test_save_on_one_engine_load_on_the_other(tmp_path, saver, loader):
    original = torn(saver)
    reference = torn("cpu")
    compare(reference, {saver: original}, "before saving")
    original.save(tmp_path / "torn.npz")
    back = softbody.Simulation.load(tmp_path / "torn.npz", backend=loader)
    assert back.backend == loader
    for sim in (original, back, reference):
        sim.step(150)
    compare(reference, {f"saved on {saver}": original, f"loaded on {loader}": back}, "after")


@pytest.mark.gpu
@needs_cuda
def test_to_backend_and_with_config_carry_torn_springs():
    cpu = torn("cpu")
    gpu = cpu.to_backend("cuda")
    assert gpu.backend == "cuda" and np.array_equal(gpu.broken_springs, cpu.broken_springs)
    stiffer = {"cpu": cpu.with_config(cpu.config.replace(bend_coeff=3.0))}
    stiffer["cuda"] = gpu.with_config(gpu.config.replace(bend_coeff=3.0))
    assert stiffer["cuda"].backend == "cuda"
    for sim in (cpu, gpu, *stiffer.values()):
        sim.step(120)
    compare(cpu, {"cuda": gpu}, "after to_backend")
    compare(stiffer["cpu"], {"cuda": stiffer["cuda"]}, "after with_config")
    back = gpu.to_backend("cpu")
    compare(cpu, {"back on cpu": back}, "after the way back")
    with pytest.raises(softbody.StateError, match="torn springs"):
        gpu.with_config(gpu.config.replace(tear_strain=None))


@pytest.mark.gpu
@needs_cuda
def test_switching_terms_on_and_off_on_a_running_cuda_cloth():
    # The viewer's keys: the specification's fast path -> extras -> back, bit for bit.
    plain_cfg = softbody.Config(rows=33, cols=20, external_magnitude=0.002, seed=5)
    sims = {b: softbody.Simulation(plain_cfg, backend=b) for b in ("cpu", "cuda")}
    for sim in sims.values():
        sim.step(100)
    assert not sims["cuda"].engine.extended
    on = plain_cfg.replace(shear_coeff=4.0, floor=-30.0)
    sims = {b: sim.with_config(on) for b, sim in sims.items()}
    assert sims["cuda"].engine.extended
    for sim in sims.values():
        sim.step(150)
    compare(sims["cpu"], {"cuda": sims["cuda"]}, "with the extras on")
    sims = {b: sim.with_config(plain_cfg) for b, sim in sims.items()}
    assert not sims["cuda"].engine.extended
    for sim in sims.values():
        sim.step(150)
    compare(sims["cpu"], {"cuda": sims["cuda"]}, "with the extras off again")


@pytest.mark.gpu
@needs_cuda
def test_broken_springs_are_checked_like_on_the_cpu():
    cfg = config("tear", rows=4, cols=5)
    gpu = softbody.Simulation(cfg, backend="cuda")
    bad = np.zeros((4, 5), np.uint8)
    bad[3, 4] = 1  # the last point owns no spring to its right
    with pytest.raises(softbody.ConfigError) as info:
        gpu.engine.set_broken_springs(bad)
    assert info.value.field == "broken"
    with pytest.raises(softbody.StateError):
        gpu.engine.set_broken_springs(np.zeros((4, 4), np.uint8))
    none = softbody.Simulation(config("shear", rows=4, cols=5), backend="cuda")
    assert none.broken_springs is None and none.broken_spring_count == 0


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("backend", ["cuda", "cuda-fast"])
@pytest.mark.parametrize(
    "shear,bend", [(4.0, 0.0), (0.0, 2.0), (4.0, 2.0)], ids=["shear", "bend", "both"]
)
def test_shear_and_bend_agree_with_the_float64_reference(backend, shear, bend):
    # tests/test_extras.py's bound for the CPU engine: both CUDA backends run the same
    # exact kernel, so they meet it too (and equal the CPU, checked above).
    cfg = softbody.Config(rows=21, cols=17, pin="top", shear_coeff=shear, bend_coeff=bend)
    sim = softbody.Simulation(cfg, backend=backend)
    ref = Reference(cfg, pinned=sim.pinned)
    sim.step(300)
    ref.step(300)
    err = np.abs(sim.positions.astype(np.float64) - ref.p).max()
    assert err < 5e-4, err


# --- no GPU needed -----------------------------------------------------------------------
def test_extra_constants_come_from_the_native_module_rounded_once():
    from softbody import _core

    cfg = softbody.Config(
        rows=3,
        cols=4,
        dt=0.004,
        mass=0.02,
        damping_coeff=0.05,
        **{**TERMS["everything"], "circles": ((1.0, -2.0, 0.7),)},
    )
    named, circles = _core.extra_constants(cfg, True)
    got = dict(named)
    gain = 0.004**2 / (2 * 0.02)
    f32 = np.float32
    assert got["shear_gain"] == f32(cfg.shear_coeff * gain)
    assert got["neg_bend_gain_rest"] == f32(-cfg.bend_coeff * 2.0 * gain)
    assert got["neg_drag_gain"] == f32(-(0.05 + cfg.wind_drag) * 0.004 / (2 * 0.02))
    assert got["drift_y"] == f32(-9.81 * 0.004**2 / 2 + cfg.wind_drag * -1.0 * gain)
    assert got["tear_d2_bend"] == f32((2.0 * 1.35) ** 2)
    assert got["floor"] == f32(-19.0) and got["keep"] == f32(0.5)
    assert circles == [[1.0, -2.0, f32(0.7), f32(0.7 * 0.7)]]
    plain = softbody.Config(rows=3, cols=4, dt=0.004, mass=0.02, damping_coeff=0.05)
    off, _ = _core.extra_constants(plain, True)
    off = dict(off)
    assert off["tear_d2_structural"] == np.inf and off["floor"] == -np.inf
    # The native module validates too (any object with the fields, not only a Config).
    fields = {f.name: getattr(plain, f.name) for f in dataclasses.fields(plain)}
    with pytest.raises(softbody.ConfigError) as info:
        _core.extra_constants(types.SimpleNamespace(**{**fields, "shear_coeff": -1.0}), True)
    assert info.value.field == "shear_coeff"


def test_the_kernel_struct_holds_the_native_constants():
    from softbody import _core

    cfg = config("everything", rows=6, cols=7)
    step = dict(_core.step_constants(cfg, False, 0.002))
    raw = _core.extended_struct(cfg, False, 0.002)
    x = np.frombuffer(raw, dtype=cuda.EXTENDED_DTYPE)[0]
    named, circles = _core.extra_constants(cfg, False)
    extra = dict(named)
    assert (x["seed"], x["rows"], x["cols"]) == (5, 6, 7)
    terms = contract.TERM_SHEAR | contract.TERM_BEND | contract.TERM_TEAR
    assert x["features"] == terms | contract.TERM_OBSTACLES
    for name in ("gain", "spring_gain", "neg_spring_gain_rest", "external_gain", "dt"):
        assert x[name] == np.float32(step[name]), name
    for name in ("shear_gain", "neg_shear_gain_rest", "bend_gain", "neg_bend_gain_rest"):
        assert x[name] == np.float32(extra[name]), name
    for name in ("neg_drag_gain", "wind_x", "drift_y", "keep"):
        assert x[name] == np.float32(extra[name]), name
    assert x["floor_y"] == np.float32(extra["floor"])
    assert list(x["tear_d2"]) == [
        np.float32(extra[f"tear_d2_{f}"]) for f in ("structural", "shear", "bend")
    ]
    assert x["circle_count"] == 2
    np.testing.assert_array_equal(x["circles"][:2], np.asarray(circles, np.float32))
    assert not x["circles"][2:].any()
    assert cuda.EXTENDED_DTYPE.itemsize == len(raw) == 96 + 16 * contract.MAX_CIRCLES


@pytest.mark.parametrize("shear,bend", [(False, False), (True, False), (False, True), (True, True)])
def test_possible_broken_bits_are_what_the_cpu_engine_accepts(shear, bend):
    rows, cols = 4, 5
    cfg = softbody.Config(
        rows=rows,
        cols=cols,
        tear_strain=0.3,
        shear_coeff=2.0 if shear else 0.0,
        bend_coeff=2.0 if bend else 0.0,
    )
    cpu = softbody.Simulation(cfg).engine
    possible = _core.possible_broken_bits(rows, cols, shear, bend)
    cpu.set_broken_springs(possible.copy())  # every owned spring: accepted
    for i in range(rows * cols):
        extra = np.zeros((rows, cols), np.uint8)
        extra.reshape(-1)[i] = ~possible.reshape(-1)[i] & 63
        if extra.any():
            with pytest.raises(softbody.ConfigError):
                cpu.set_broken_springs(extra)
