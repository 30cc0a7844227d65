import signal

import numpy as np
import pytest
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
