"""One grid over many MPI ranks (docs/distributed.md): ``DistributedSimulation``."""

from .bands import Band
from .simulation import DistributedSimulation

__all__ = ["Band", "DistributedSimulation"]
