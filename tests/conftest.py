import os

import pytest


@pytest.fixture(scope="session")
def cores() -> int:
    """Logical CPUs this process may use: what the engine's threads=None means."""
    return len(os.sched_getaffinity(0))
