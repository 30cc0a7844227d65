"""softbody.Ensemble: each member bit-identical to an independent Simulation of its Config
driven by the same calls, on the CPU for every thread count and on "cuda" (a GPU, or the
host emulation: tests/host_emulation/run_parity.sh); divergence, copies, save/load,
errors. The independent Simulations run on the CPU: "cuda" is bit-identical to it."""

from __future__ import annotations

import numpy as np
import pytest
import softbody
from softbody import ConfigError, Ensemble, SimulationDiverged, StateError

SHAPE = (12, 10)
_CUDA = "cuda" in softbody.available_backends()
_NEEDS_CUDA = pytest.mark.skipif(
    not _CUDA, reason="no CUDA device (GPU machine, or tests/host_emulation/run_parity.sh)"
)


def cuda(*rest):
    """A parameter set whose first value is backend "cuda", skipped without one."""
    return pytest.param("cuda", *rest, marks=_NEEDS_CUDA, id="-".join(["cuda", *map(str, rest)]))


CUDA = cuda()
#: (backend, threads) of the ensemble under test.
ENGINES = [("cpu", 1), ("cpu", 2), ("cpu", 3), ("cpu", 4), cuda(None)]


def bits(a: np.ndarray) -> np.ndarray:
    """Float32 arrays as their bit patterns (so -0.0 != 0.0); others as they are."""
    a = np.ascontiguousarray(a)
    return a.view(np.uint32) if a.dtype == np.float32 else a


def configs(shape=SHAPE) -> list[softbody.Config]:
    """Members differing in every value an ensemble lets differ."""
    rows, cols = shape
    base = softbody.Config(rows=rows, cols=cols)
    return [
        base,
        base.replace(spring_coeff=14.0, damping_coeff=0.05, seed=7, external_magnitude=0.02),
        base.replace(mass=0.02, rest_length=0.9, dt=0.005, pin="top"),
        base.replace(gravity=3.7, gravity_enabled=False, seed=3, external_magnitude=0.01),
        base.replace(spacing=0.8, pin="none", seed=11, external_magnitude=0.05),
    ]


def assert_same(ens: Ensemble, b: int, sim: softbody.Simulation) -> None:
    assert ens.step_counts[b] == sim.step_count
    assert np.array_equal(bits(ens.positions[b]), bits(sim.positions)), f"member {b}"
    assert np.array_equal(bits(ens.velocities[b]), bits(sim.velocities)), f"member {b}"
    assert np.array_equal(ens.pinned[b], sim.pinned)
    assert np.array_equal(ens.forces[b], sim.forces)
    copy = ens[b]
    assert copy.step_count == sim.step_count
    assert np.array_equal(bits(copy.previous_positions), bits(sim.previous_positions))


def drive(target, b: int | None) -> None:
    """The same call sequence on an ensemble (b None: every member) or member b's
    independent Simulation."""
    members = range(5) if b is None else [b]
    target.step(23)
    for m in members:
        row, col = 3 + m % 4, 2 + m
        for fx, fy in ((0.01 * (m + 1), -0.02), (0.003, 0.0)):
            if b is None:
                target.apply_force(m, row, col, fx, fy)
            else:
                target.apply_force(row, col, fx, fy)
        target.pin(m, 5, m) if b is None else target.pin(5, m)
    target.step(40)
    for m in (m for m in members if m in (1, 3)):
        if b is None:
            target.set_gravity_enabled(m, m != 1)
            target.set_external_magnitude(m, 0.04)
        else:
            target.gravity_enabled = m != 1
            target.external_magnitude = 0.04
    target.step(7)
    if b is None:
        target.clear_forces(2)
    elif b == 2:
        target.clear_forces()
    target.step(65)


def step_sim(sim: softbody.Simulation, n: int) -> None:
    """n steps, or up to a divergence (where an ensemble member freezes)."""
    try:
        sim.step(n)
    except SimulationDiverged:
        pass


@pytest.mark.parametrize(("backend", "threads"), ENGINES)
def test_members_match_independent_simulations(backend, threads):
    cfgs = configs()
    ens = Ensemble(cfgs, backend=backend, threads=threads)
    drive(ens, None)
    for b, cfg in enumerate(cfgs):
        sim = softbody.Simulation(cfg, threads=1)
        drive(sim, b)
        assert_same(ens, b, sim)
    assert ens.diverged == {}


@pytest.mark.parametrize("threads", [1, 2, 3, 4])
def test_many_members_in_lane_groups_match_independent_simulations(threads):
    # Enough members for a lane group per thread (L = 8 or 16; 70 is no multiple of
    # either), one of them diverging mid-call, the first five driven by every call.
    cfgs = [c.replace(seed=c.seed + 100 * i) for i, c in enumerate(configs() * 14)]
    bad, pos = unstable()
    cfgs[9] = bad
    ens = Ensemble(cfgs, threads=threads)
    if softbody._core.simd_level() != "baseline":
        assert ens._core.stepping == "lanes"
    ens.set_state(9, pos)
    drive(ens, None)
    for b, cfg in enumerate(cfgs):
        sim = softbody.Simulation(cfg, threads=1)
        if b == 9:
            sim.set_state(pos)
        drive_or_freeze(sim, b)
        assert_same(ens, b, sim)
    assert list(ens.diverged) == [9]


def drive_or_freeze(sim: softbody.Simulation, b: int) -> None:
    """``drive`` for member b (only members 0-4 get calls beyond step), stopping at a
    divergence as a frozen member does."""
    try:
        if b < 5:
            drive(sim, b)
        else:
            for n in (23, 40, 7, 65):
                sim.step(n)
    except SimulationDiverged:
        pass


@pytest.mark.parametrize("threads", [2, 4])
def test_large_members_banded_over_the_pool(threads):
    # Fewer members than threads, each large enough to be cut into bands.
    cfgs = [c.replace(rows=128, cols=130) for c in configs()[:2]]
    ens = Ensemble(cfgs, threads=threads)
    ens.step(45)
    for b, cfg in enumerate(cfgs):
        sim = softbody.Simulation(cfg, threads=3)
        sim.step(45)
        assert_same(ens, b, sim)


def unstable(shape=SHAPE) -> tuple[softbody.Config, np.ndarray]:
    cfg = softbody.Config(rows=shape[0], cols=shape[1], spring_coeff=1e9, dt=1.0, pin="none")
    pos = softbody.grid.rest_positions(cfg)
    pos[2, 2, 0] += 0.3
    return cfg, pos


@pytest.mark.parametrize(("backend", "threads"), [("cpu", 1), ("cpu", 2), ("cpu", 4), cuda(None)])
def test_one_member_diverges_the_others_go_on(backend, threads):
    cfgs = configs()
    bad, pos = unstable()
    cfgs[2] = bad
    ens = Ensemble(cfgs, backend=backend, threads=threads)
    ens.set_state(2, pos)
    froze = ens.step(300)
    sim = softbody.Simulation(bad)
    sim.set_state(pos)
    with pytest.raises(SimulationDiverged) as info:
        sim.step(300)
    assert froze == ens.diverged == {2: info.value.step}
    assert_same(ens, 2, sim)
    assert np.all(np.isfinite(ens.positions))
    ens.step(50)  # frozen: member 2 stays, the others go on
    assert ens.diverged == {2: info.value.step}
    assert_same(ens, 2, sim)
    for b in (0, 1, 3, 4):
        other = softbody.Simulation(cfgs[b])
        other.step(350)
        assert_same(ens, b, other)


@pytest.mark.parametrize(("backend", "threads"), [("cpu", 2), cuda(None)])
def test_a_member_whose_velocity_overflows_freezes(backend, threads):
    # Finite positions whose velocity (p - p_prev) / dt passes float32's largest: member
    # 1 is one hard-pushed light point (test_api.py has the closed form); member 0 the
    # same grid at rest, which goes on.
    cfg = softbody.Config(
        rows=1, cols=1, pin="none", mass=1e-20, dt=1e-6, gravity=0.0, damping_coeff=0.0
    )
    ens = Ensemble([cfg.replace(mass=1.0), cfg], backend=backend, threads=threads)
    sim = softbody.Simulation(cfg)
    for target in (ens, sim):
        args = (1,) if target is ens else ()
        target.apply_force(*args, 0, 0, 1e24, 0.0)
    with pytest.raises(SimulationDiverged) as info:
        sim.step(100)
    assert ens.step(100) == {1: info.value.step} == {1: 6}
    assert_same(ens, 1, sim)
    assert np.all(np.isfinite(ens.velocities))
    assert ens.step_counts.tolist() == [100, 6]


@pytest.mark.parametrize("backend", ["cpu", CUDA])
def test_member_copy_continues_like_the_member(backend):
    cfgs = configs()
    ens = Ensemble(cfgs, backend=backend, threads=2)
    drive(ens, None)
    copy = ens[3]
    assert copy.backend == backend
    assert copy.config == cfgs[3] and copy.gravity_enabled is True
    assert copy.external_magnitude == 0.04
    copy.step(31)
    ens.step(31)
    assert np.array_equal(bits(ens.positions[3]), bits(copy.positions))
    with pytest.raises(ConfigError, match="member"):
        ens[5]


@pytest.mark.parametrize(
    ("backend", "into"),
    [("cpu", "cpu"), cuda("cpu"), pytest.param("cpu", "cuda", marks=_NEEDS_CUDA)],
)
def test_save_load_round_trip_is_bit_exact_and_continues(tmp_path, backend, into):
    cfgs = configs()
    bad, pos = unstable()
    cfgs[4] = bad
    ens = Ensemble(cfgs, backend=backend, threads=2)
    sims = [softbody.Simulation(c) for c in cfgs]
    ens.set_state(4, pos)
    sims[4].set_state(pos)

    def step(n):
        ens.step(n)
        for sim in sims:
            step_sim(sim, n)

    step(40)
    ens.apply_force(1, 3, 3, 0.05, 0.01)
    sims[1].apply_force(3, 3, 0.05, 0.01)
    ens.set_gravity_enabled(2, False)
    sims[2].gravity_enabled = False
    step(13)
    ens.set_state(0, ens.positions[0], ens.velocities[0] * 0.5)  # velocity mode at save
    sims[0].set_state(sims[0].positions, sims[0].velocities * 0.5)
    path = tmp_path / "ens.npz"
    ens.save(path)
    back = Ensemble.load(path, threads=3, backend=into)
    for name in ("positions", "velocities", "pinned", "forces", "step_counts"):
        assert np.array_equal(bits(getattr(back, name)), bits(getattr(ens, name))), name
    assert np.array_equal(back.gravity_enabled, ens.gravity_enabled)
    assert np.array_equal(back.external_magnitude, ens.external_magnitude)
    assert back.diverged == ens.diverged and 4 in back.diverged
    assert back.configs == ens.configs
    back.step(19)
    for b, sim in enumerate(sims):
        step_sim(sim, 19)
        assert_same(back, b, sim)


def test_bad_inputs_name_member_and_field(tmp_path):
    cfgs = configs()
    with pytest.raises(ConfigError, match=r"configs\[1\]\.rows\*cols"):
        Ensemble([cfgs[0], cfgs[0].replace(rows=5)])
    with pytest.raises(ConfigError, match=r"configs\[1\]"):
        Ensemble([cfgs[0], cfgs[0].replace(shear_coeff=1.0)])
    with pytest.raises(ConfigError, match=r"configs\[0\]"):
        Ensemble(["nope"])  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="configs"):
        Ensemble([])
    with pytest.raises(ConfigError, match="backend.*cpu, cuda"):
        Ensemble(cfgs, backend="metal")
    with pytest.raises(ConfigError, match="threads"):
        Ensemble(cfgs, threads=0)
    ens = Ensemble(cfgs, threads=2)
    cases = [
        (ConfigError, r"members\[1\]\.fx", lambda: ens.apply_force(1, 0, 0, float("nan"), 0)),
        (ConfigError, r"members\[2\]\.row", lambda: ens.apply_force(2, 99, 0, 1, 0)),
        (ConfigError, r"members\[3\]\.col", lambda: ens.pin(3, 0, -1)),
        (ConfigError, r"members\[0\]\.pinned", lambda: ens.pin(0, 0, 0, "yes")),
        (ConfigError, r"members\[4\]\.gravity_enabled", lambda: ens.set_gravity_enabled(4, 2)),
        (ConfigError, r"members\[1\]\.external", lambda: ens.set_external_magnitude(1, -1)),
        (ConfigError, r"^member=", lambda: ens.clear_forces(7)),
        (StateError, "member 1: positions", lambda: ens.set_state(1, np.zeros((2, 2, 2)))),
        (StateError, "pinned", lambda: ens.set_pinned(np.zeros((5, 3, 3), bool))),
        (ConfigError, "^n=", lambda: ens.step(-1)),
    ]
    before = ens.positions, ens.forces, ens.pinned
    for kind, pattern, call in cases:
        with pytest.raises(kind, match=pattern):
            call()
    for a, b in zip(before, (ens.positions, ens.forces, ens.pinned), strict=True):
        assert np.array_equal(a, b)
    if not _CUDA:
        with pytest.raises(softbody.BackendUnavailableError, match="cuda"):
            Ensemble(cfgs, backend="cuda")
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a zip")
    with pytest.raises(StateError):
        Ensemble.load(broken)
    single = tmp_path / "single.npz"
    softbody.Simulation(cfgs[0]).save(single)
    with pytest.raises(StateError, match="ensemble"):
        Ensemble.load(single)
