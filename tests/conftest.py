import os

import pytest
import softbody


@pytest.fixture(scope="session")
def cores() -> int:
    return os.cpu_count() or 1


def cpu_sim(cfg, threads=None) -> softbody.Simulation:
    return softbody.Simulation(cfg, backend="cpu", threads=threads)
