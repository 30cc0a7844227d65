"""Fuzzing the API (hypothesis): Config, every Simulation method, and load() of damaged files.

Every rejection must be a SoftbodyError naming what was wrong (a ConfigError its field),
a failed call must change nothing, and nothing may crash or raise anything else.
"""

from __future__ import annotations

import tempfile
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import softbody
from conftest import snapshot
from softbody import ConfigError, SimulationDiverged, SoftbodyError, StateError
from softbody.simulation import MAX_STEPS_PER_CALL

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

FUZZ = settings(
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

#: Values no field should accept, or only some: odd types, edges, overflows.
ODD = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=4),
    st.sampled_from(
        [
            10**400,
            -(10**400),
            np.int32(65536),
            np.int32(-1),
            np.int8(127),
            np.uint64(2**64 - 1),
            np.int64(46341),
            np.float32(1e-45),
            np.float16(2.0),
            np.float64("nan"),
            np.bool_(True),
            np.array([1.0]),
            np.array(3),
            Fraction(1, 3),
            Decimal("1.5"),
            complex(1, 0),
            b"1",
            [1],
            [[1.0], [1.0, 2.0]],  # ragged
            {"a": 1},
            object(),
            "corners",
        ]
    ),
)


def mostly(good, bad, tenths: int = 7):
    """`good` in about tenths/10 of the draws, `bad` in the rest."""
    return st.integers(0, 9).flatmap(lambda k: good if k < tenths else bad)


def field_values(name: str):
    good = {
        "rows": st.integers(1, 48),
        "cols": st.integers(1, 48),
        "pin": st.sampled_from(softbody.PIN_MODES),
        "gravity_enabled": st.booleans(),
        "seed": st.integers(0, 2**64 - 1),
        "dt": st.floats(1e-4, 1.0),
        "mass": st.floats(1e-3, 1e3),
        "spacing": st.floats(1e-3, 10.0),
        "rest_length": st.one_of(st.none(), st.floats(0.0, 10.0)),
    }.get(name, st.floats(0.0, 1e3))
    return mostly(good, ODD, 8)


CONFIG_KWARGS = st.fixed_dictionaries(
    {}, optional={name: field_values(name) for name in softbody.Config.field_names()}
)


def check_rejection(exc: BaseException, names: set[str]) -> None:
    """A rejection is a SoftbodyError; a ConfigError names one of the given fields."""
    assert isinstance(exc, SoftbodyError), repr(exc)
    if isinstance(exc, ConfigError):
        assert exc.field in names, (exc.field, names)
        assert exc.field in str(exc) and "expected" in str(exc)


@settings(FUZZ, max_examples=3000)
@given(CONFIG_KWARGS)
def test_fuzz_config(kwargs):
    try:
        cfg = softbody.Config(**kwargs)
    except Exception as exc:  # noqa: BLE001 - the point is to see what it is
        check_rejection(exc, set(kwargs) | {"rows*cols"})
        event(f"rejected: {type(exc).__name__}")
        return
    event("accepted")
    for name in ("rows", "cols", "seed"):
        assert type(getattr(cfg, name)) is int
    for name in ("spacing", "spring_coeff", "rest_length", "damping_coeff", "mass", "dt"):
        assert type(getattr(cfg, name)) is float and np.isfinite(getattr(cfg, name))
    assert type(cfg.gravity_enabled) is bool and type(cfg.pin) is str
    assert cfg.points <= 1 << 30
    assert softbody.Config(**cfg.to_dict()) == cfg
    if cfg.points <= 64 * 64:
        sim = softbody.Simulation(cfg, threads=1)
        try:
            sim.step(3)
        except SimulationDiverged:
            pass
        assert np.all(np.isfinite(sim.positions))


@settings(FUZZ, max_examples=2000)
@given(
    st.fixed_dictionaries(
        {"rows": st.integers(1, 8), "cols": st.integers(1, 8), "seed": st.integers(0, 9)}
    ),
    st.sampled_from(softbody.Config.field_names()),
    ODD,
)
def test_fuzz_config_one_bad_field(good, name, value):
    """A valid config with one field changed: a rejection blames exactly that field."""
    kwargs = {**good, name: value}
    try:
        softbody.Config(**kwargs)
    except Exception as exc:  # noqa: BLE001
        check_rejection(exc, {name, "rows*cols"} if name in ("rows", "cols") else {name})
        event("rejected")
        return
    event("accepted")


# --- Simulation methods ----------------------------------------------------------------
ROWS, COLS = 3, 4
INDEX = mostly(st.integers(0, 2), st.one_of(st.integers(-2, 5), ODD))
FLOAT = mostly(st.floats(-2.0, 2.0), st.one_of(st.floats(-1e31, 1e31), ODD))
FLAG = mostly(st.booleans(), ODD)
STATE = mostly(
    hnp.arrays(np.float32, (ROWS, COLS, 2), elements=st.floats(-5, 5, width=32)),
    st.one_of(
        hnp.arrays(np.float32, (ROWS, COLS, 2)),  # any float32, NaN and inf included
        hnp.arrays(np.float64, (ROWS, COLS, 2), elements=st.floats(-5, 5)),
        hnp.arrays(np.float32, st.sampled_from([(COLS, ROWS, 2), (ROWS, COLS), (1,)])),
        ODD,
    ),
    6,
)
MASK = mostly(
    hnp.arrays(np.bool_, (ROWS, COLS)),
    st.one_of(
        hnp.arrays(np.int8, (ROWS, COLS), elements=st.integers(0, 1)),
        hnp.arrays(np.bool_, (COLS, ROWS)),
        ODD,
    ),
)


def _long_run(n) -> bool:
    """A step count the engine accepts but that would run for minutes on this grid."""
    integral = isinstance(n, (int, np.integer)) and not isinstance(n, (bool, np.bool_))
    return integral and 10_000 < n <= MAX_STEPS_PER_CALL


#: Odd step counts: everything but valid long runs (rejections up to 2**70 stay in).
ODD_STEPS = ODD.filter(lambda n: not _long_run(n))
OPS = st.one_of(
    st.tuples(
        st.just("step"), mostly(st.integers(0, 40), st.one_of(st.integers(-3, -1), ODD_STEPS))
    ),
    st.tuples(st.just("pin"), INDEX, INDEX, FLAG),
    st.tuples(st.just("apply_force"), INDEX, INDEX, FLOAT, FLOAT),
    st.tuples(st.just("clear_forces"), st.one_of(st.none(), INDEX), st.one_of(st.none(), INDEX)),
    st.tuples(st.just("set_pin_mode"), mostly(st.sampled_from(softbody.PIN_MODES), ODD)),
    st.tuples(st.just("set_pinned"), MASK),
    st.tuples(st.just("set_state"), STATE, st.one_of(st.none(), STATE)),
    st.tuples(st.just("gravity_enabled"), FLAG),
    st.tuples(st.just("external_magnitude"), mostly(st.floats(0, 1.0), ODD)),
    st.tuples(st.just("reset")),
    st.tuples(st.just("save_load")),
)
#: The names a rejected call may blame: its parameters, as the API names them.
BLAME = {
    "step": {"n"},
    "pin": {"row", "col", "pinned"},
    "apply_force": {"row", "col", "fx", "fy", "fx/fy"},
    "clear_forces": {"row", "col", "row/col"},
    "set_pin_mode": {"pin"},
    "set_pinned": {"pinned"},
    "set_state": {"positions", "velocities"},
    "gravity_enabled": {"gravity_enabled"},
    "external_magnitude": {"external_magnitude"},
}


def apply(sim: softbody.Simulation, op: tuple, scratch: Path) -> softbody.Simulation:
    name, *args = op
    if name in ("gravity_enabled", "external_magnitude"):
        setattr(sim, name, args[0])
    elif name == "save_load":
        sim.save(scratch / "state.npz")
        loaded = softbody.Simulation.load(scratch / "state.npz", threads=1)
        assert snapshot(loaded) == snapshot(sim)
        return loaded
    else:
        getattr(sim, name)(*args)
    return sim


@settings(FUZZ, max_examples=500)
@given(st.lists(OPS, min_size=1, max_size=12), st.floats(0.0, 0.05))
def test_fuzz_simulation_methods(ops, external):
    cfg = softbody.Config(rows=ROWS, cols=COLS, external_magnitude=external, seed=5)
    sim = softbody.Simulation(cfg, threads=1)
    with tempfile.TemporaryDirectory() as scratch:
        for op in ops:
            before = snapshot(sim)
            try:
                sim = apply(sim, op, Path(scratch))
                event(f"{op[0]}: done")
            except SimulationDiverged:
                assert np.all(np.isfinite(sim.positions))
                event(f"{op[0]}: diverged")
            except Exception as exc:  # noqa: BLE001
                check_rejection(exc, BLAME[op[0]])
                event(f"{op[0]}: rejected")
                if isinstance(exc, StateError):
                    assert any(word in str(exc) for word in BLAME[op[0]]), exc
                assert snapshot(sim) == before, f"{op[0]} failed but changed the state"
    # The engine and the Python-side copy agree: a twin built from the copy steps alike.
    twin = sim.to_backend("cpu", threads=2)
    outcomes = []
    for s in (sim, twin):
        try:
            s.step(7)
            outcomes.append(None)
        except SimulationDiverged as exc:
            outcomes.append(exc.step)
    assert outcomes[0] == outcomes[1]
    assert snapshot(sim) == snapshot(twin)


# --- load() of damaged files ---------------------------------------------------------
def _good_save() -> bytes:
    sim = softbody.Simulation(softbody.Config(rows=ROWS, cols=COLS, external_magnitude=0.01))
    sim.apply_force(1, 1, 0.5, 0.25)
    sim.step(9)
    with tempfile.TemporaryDirectory() as d:
        sim.save(Path(d) / "good.npz")
        return (Path(d) / "good.npz").read_bytes()


GOOD_SAVE = _good_save()


@settings(FUZZ, max_examples=1500)
@given(
    st.lists(st.tuples(st.integers(0, len(GOOD_SAVE) - 1), st.integers(1, 255)), max_size=6),
    st.integers(0, len(GOOD_SAVE)),
)
def test_fuzz_load_of_damaged_files(flips, keep):
    data = bytearray(GOOD_SAVE[:keep] if keep < len(GOOD_SAVE) and not flips else GOOD_SAVE)
    for at, mask in flips:
        data[at] ^= mask
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "damaged.npz"
        path.write_bytes(bytes(data))
        try:
            sim = softbody.Simulation.load(path, threads=1)
        except (StateError, ConfigError) as exc:
            assert str(path) in str(exc)
            event(f"rejected: {type(exc).__name__}")
            return
    event("loaded")
    # It loaded: then it is a valid state (a flip in padding or a header's spare bytes).
    assert np.all(np.isfinite(sim.positions)) and sim.shape == (ROWS, COLS)
    sim.step(2)
