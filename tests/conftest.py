import signal

import numpy as np
import pytest
import softbody
from softbody.machine import available_cpus


def bits(a: np.ndarray) -> np.ndarray:
    """The float32 values' bit patterns: equal arrays of these are bit-identical."""
    return a.view(np.uint32)


def snapshot(sim) -> tuple:
    """Everything a caller can see of a simulation, for "nothing changed" checks."""
    return (
        sim.positions.tobytes(),
        sim.velocities.tobytes(),
        sim.pinned.tobytes(),
        sim.forces.tobytes(),
        sim.step_count,
        sim.gravity_enabled,
        sim.external_magnitude,
    )


@pytest.fixture(scope="session")
def cores() -> int:
    """Logical CPUs this process may use: what the engine's threads=None means."""
    return available_cpus()


@pytest.fixture
def sigint_raises():
    """SIGINT raises KeyboardInterrupt during the test, also where the test runner was
    started with SIGINT ignored (a background job of a non-interactive shell inherits
    SIG_IGN, and Python then installs no handler): else a Ctrl-C test waits forever."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def assert_diverges_alike(sims: dict, pre_steps: int, compare, inexact: tuple = ()) -> dict:
    """After ``pre_steps``, every simulation diverges within one big step() call (not at
    once), the exact ones at the same step as ``sims["cpu"]``, each keeping the state
    from before it (``compare(cpu, others, when)`` checks the exact ones' bits); a
    second call fails at the same step and moves nothing. Returns the failing steps."""
    for sim in sims.values():
        sim.step(pre_steps)
    failed = {}
    for label, sim in sims.items():
        with pytest.raises(softbody.SimulationDiverged) as info:
            sim.step(1000)
        failed[label] = info.value.step
        assert sim.step_count == info.value.step
    assert failed["cpu"] > pre_steps + 2, failed  # diverged in the big call, not at once
    exact = {k: v for k, v in failed.items() if k not in inexact}
    assert set(exact.values()) == {failed["cpu"]}, failed
    cpu = sims["cpu"]
    compare(cpu, {k: s for k, s in sims.items() if k in exact and k != "cpu"}, "after divergence")
    for label, sim in sims.items():
        assert np.isfinite(sim.positions).all() and np.isfinite(sim.velocities).all(), label
        before = sim.positions
        with pytest.raises(softbody.SimulationDiverged) as info:
            sim.step(5)
        assert info.value.step == failed[label]
        assert np.array_equal(bits(before), bits(sim.positions)), f"{label} moved"
    return failed


# --- the viewer's windows (tests marked viewer) -------------------------------------
@pytest.fixture(scope="session")
def gl_env():
    from softbody.viewer import environment

    try:
        environment.application()
        return environment.check_opengl()
    except environment.ViewerUnavailableError as exc:
        pytest.skip(f"the viewer cannot start here: {exc}")


@pytest.fixture
def make_window(gl_env, qtbot, tmp_path):
    if "cpu" not in softbody.available_backends():
        pytest.skip("the CPU engine (softbody._core) is not built")
    from softbody import Config, Simulation
    from softbody.viewer.controller import Controller
    from softbody.viewer.window import ViewerWindow

    windows = []

    def make(cfg=None, size=(640, 480), substeps=10, strain_scale=None, **options):
        sim = Simulation(cfg or Config(rows=8, cols=8), backend="cpu")
        win = ViewerWindow(
            Controller(sim, substeps=substeps, **options),
            output_dir=tmp_path,
            gl_renderer=gl_env.renderer,
            strain_scale=strain_scale,
        )
        windows.append(win)
        win.resize(*size)
        win.show()
        qtbot.waitExposed(win)
        qtbot.waitUntil(lambda: win.frames_drawn > 0, timeout=5000)
        return win

    yield make
    for win in windows:
        win.close()
