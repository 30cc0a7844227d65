import os
import signal

import pytest


@pytest.fixture(scope="session")
def cores() -> int:
    """Logical CPUs this process may use: what the engine's threads=None means."""
    return len(os.sched_getaffinity(0))


@pytest.fixture
def sigint_raises():
    """SIGINT raises KeyboardInterrupt during the test, also where the test runner was
    started with SIGINT ignored (a background job of a non-interactive shell inherits
    SIG_IGN, and Python then installs no handler): else a Ctrl-C test waits forever."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
