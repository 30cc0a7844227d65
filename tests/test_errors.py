"""Errors in one place: every error softbody raises on purpose is a SoftbodyError,
the native module's included, and the command line follows one exit status rule."""

from __future__ import annotations

import ast
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import softbody
import softbody._core as core
from softbody import ConfigError, SoftbodyError, StateError
from softbody.cli import main

PACKAGE = Path(softbody.__file__).parent
GOOD = dict(
    rows=4,
    cols=5,
    spring_coeff=10.0,
    rest_length=1.0,
    damping_coeff=0.03,
    mass=0.01,
    gravity=9.81,
    dt=0.01,
    seed=0,
)


def engine(threads=None, **changes):
    # The native engine reads the configuration's fields by name from any object.
    return core.Engine(types.SimpleNamespace(**{**GOOD, **changes}), threads)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"rows": 0}, "rows*cols"),
        ({"rows": -1}, "rows"),
        ({"cols": 2.5}, "cols"),
        ({"rows": "4"}, "rows"),
        ({"rows": 1 << 70}, "rows"),
        ({"rows": 65536, "cols": 65536}, "rows*cols"),
        ({"mass": 0.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"dt": -1.0}, "dt"),
        ({"spring_coeff": 10**400}, "spring_coeff"),
        ({"spring_coeff": "10"}, "spring_coeff"),
        ({"gravity": float("inf")}, "gravity"),
        ({"seed": -1}, "seed"),
        ({"seed": 1 << 64}, "seed"),
        ({"threads": 0}, "threads"),
        ({"threads": -2}, "threads"),
    ],
)
def test_the_native_engine_raises_config_errors_naming_the_field(changes, field):
    with pytest.raises(ConfigError) as info:
        engine(**changes)
    assert info.value.field == field, info.value
    assert "expected" in str(info.value)


def test_the_native_engine_raises_state_errors_for_bad_arrays():
    e = engine()
    pos = np.zeros((4, 5, 2), np.float32)
    bad_calls = [
        lambda: e.set_state(np.zeros((5, 4, 2), np.float32), pos),
        lambda: e.set_state(pos.astype(np.float64), pos),
        lambda: e.set_state(np.zeros((4, 10, 2), np.float32)[:, ::2], pos),  # not contiguous
        lambda: e.set_state([[0.0]], pos),
        lambda: e.set_pinned(np.zeros((4, 5), np.int8)),
        lambda: e.set_pinned(np.zeros((5, 4), bool)),
        lambda: e.set_forces(np.array([-1]), np.zeros((1, 2), np.float32)),
        lambda: e.set_forces(np.array([20]), np.zeros((1, 2), np.float32)),
        lambda: e.set_forces(np.array([1, 2]), np.zeros((1, 2), np.float32)),
        lambda: e.set_forces(np.array([1], np.int32), np.zeros((1, 2), np.float32)),
    ]
    for call in bad_calls:
        with pytest.raises(StateError):
            call()
    for args, field in (
        ((-1, 0, True, 0.0), "n"),
        ((1, -1, True, 0.0), "first_step"),
        ((1, 0, 1, 0.0), "gravity_enabled"),
        ((1, 0, True, float("nan")), "external_magnitude"),
        ((1, 0, True, -1.0), "external_magnitude"),
        ((1, 0, True, 10**400), "external_magnitude"),
    ):
        with pytest.raises(ConfigError) as info:
            e.step(*args)
        assert info.value.field == field
    assert e.step(3, 0, True, 0.0) == 3  # still usable after every refusal


def _every_deliberate_error(tmp_path: Path):
    """One call per kind of error the API raises on purpose."""
    sim = softbody.Simulation(softbody.Config(rows=3, cols=3))
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"junk")
    return [
        lambda: softbody.Config(rows=0),
        lambda: softbody.Config(pin=3),
        lambda: softbody.Config(spring_coeff=10**400),
        lambda: softbody.Simulation("config"),
        lambda: softbody.Simulation(backend="tpu"),
        lambda: softbody.Simulation(threads=1.5),
        lambda: softbody.Simulation(steps_per_pass=0),
        lambda: softbody.steps_per_pass_options("tpu"),
        lambda: sim.step(-1),
        lambda: sim.step(2**41),
        lambda: sim.pin(9, 0),
        lambda: sim.pin(0, 0, "yes"),
        lambda: sim.set_pin_mode("left"),
        lambda: sim.set_pinned(np.ones((3, 3))),
        lambda: sim.set_state(np.zeros((3, 3, 2))),
        lambda: sim.apply_force(0, 0, 1e31, 0.0),
        lambda: sim.apply_force(0, "0", 1.0, 0.0),
        lambda: sim.clear_forces(0, None),
        lambda: setattr(sim, "gravity_enabled", 1),
        lambda: setattr(sim, "external_magnitude", -1.0),
        lambda: softbody.Simulation.load(junk),
        lambda: softbody.Simulation.load(None),
        lambda: sim.save(3),
        lambda: sim.set_state([[1.0], [1.0, 2.0]]),
        lambda: softbody.Config().replace(stiffness=3.0),
        lambda: softbody.grid.pin_mask(3, 3, "left"),
        lambda: engine(rows=0),
        lambda: engine().step(-1, 0, True, 0.0),
        lambda: engine().set_pinned(np.zeros(3, bool)),
    ]


def test_every_deliberate_error_is_a_softbody_error(tmp_path):
    for call in _every_deliberate_error(tmp_path):
        with pytest.raises(SoftbodyError) as info:
            call()
        assert isinstance(info.value, (ConfigError, StateError)), info.value
        assert isinstance(info.value, ValueError)  # `except ValueError` keeps working


def test_a_diverged_step_and_a_missing_backend_are_softbody_errors():
    cfg = softbody.Config(rows=6, cols=6, spring_coeff=1e9, dt=1.0, pin="none")
    sim = softbody.Simulation(cfg)
    pos = sim.positions
    pos[2, 2, 0] += 0.3
    sim.set_state(pos)
    with pytest.raises(softbody.SimulationDiverged) as info:
        sim.step(1000)
    assert isinstance(info.value, SoftbodyError)
    if "cuda" not in softbody.available_backends():
        with pytest.raises(softbody.BackendUnavailableError) as info:
            softbody.Simulation(backend="cuda")
        assert isinstance(info.value, SoftbodyError)


def _divergence(cfg: softbody.Config) -> str:
    sim = softbody.Simulation(cfg)
    pos = sim.positions
    pos[cfg.rows // 2, cfg.cols // 2, 0] += 0.3
    sim.set_state(pos)
    with pytest.raises(softbody.SimulationDiverged) as info:
        sim.step(5000)
    return str(info.value)


def test_a_divergence_says_which_term_to_change_and_which_way():
    # The explicit step diverges once K dt^2/(2m) + c dt/m reaches 4: stiffness and
    # damping both push it there, so the advice names the term that does and says to
    # lower it (raising the damping would make it worse).
    stiff = _divergence(softbody.Config(rows=6, cols=6, spring_coeff=1e9, dt=1.0, pin="none"))
    assert "lower spring_coeff or dt, or raise mass" in stiff
    assert "damping_coeff" not in stiff
    damped = _divergence(softbody.Config(rows=6, cols=6, damping_coeff=5.0, pin="none"))
    assert "damping_coeff·dt/mass" in damped and "lower damping_coeff or dt" in damped
    assert "raise" not in damped.split("lower")[0]


# Files other engineers own raise their own errors; see their issues.
_NOT_CHECKED_HERE = ("viewer", "bench", "backends/cuda")  # the CUDA backend's modules
_BUILTIN_ERRORS = {
    "ValueError",
    "RuntimeError",
    "TypeError",
    "KeyError",
    "IndexError",
    "Exception",
    "OverflowError",
    "NotImplementedError",
    "AssertionError",
}


def test_the_package_raises_no_bare_builtin_errors():
    """A static check: `raise ValueError(...)` and its kind appear nowhere in the facade."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith(_NOT_CHECKED_HERE):
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name) and exc.id in _BUILTIN_ERRORS:
                    found.append(f"{rel}:{node.lineno} raises {exc.id}")
    assert not found, found


# --- the command line's exit status ------------------------------------------------
def test_help_states_the_exit_status_rule(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 done; 1 failed" in out and "2 bad usage" in out


def test_exit_status_follows_the_rule(capsys):
    assert main(["demo", "--rows", "3", "--cols", "3", "--seconds", "0.05"]) == 0
    assert main([]) == 2  # no command
    for argv in (["no-such-command"], ["demo", "--seconds", "nan"], ["demo", "--rows", "x"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2, argv
    assert main(["demo", "--rows", "0"]) == 2  # a value the API rejects
    assert main(["demo", "--backend", "tpu"]) == 2
    if "cuda" not in softbody.available_backends():
        assert main(["demo", "--backend", "cuda"]) == 1  # failed: no GPU here
    err = capsys.readouterr().err
    assert "softbody: error: rows=0 is not allowed" in err


def test_the_installed_command_exits_with_the_rule():
    run = [sys.executable, "-m", "softbody"]
    assert subprocess.run([*run, "info"], capture_output=True).returncode == 0
    bad = subprocess.run([*run, "demo", "--cols", "-4"], capture_output=True, text=True)
    assert bad.returncode == 2 and "cols=-4" in bad.stderr and "Traceback" not in bad.stderr
