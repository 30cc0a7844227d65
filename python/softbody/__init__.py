"""softbody: a 2D mass-spring cloth engine with a Rust CPU engine and a CUDA GPU engine."""

from __future__ import annotations

import importlib

from .backends import available_backends, steps_per_pass_options
from .config import PIN_MODES, Config
from .distributed import DistributedSimulation
from .ensemble import Ensemble
from .errors import (
    BackendUnavailableError,
    ConfigError,
    OutOfMemoryError,
    SimulationDiverged,
    SoftbodyError,
    StateError,
)
from .simulation import Simulation

__version__ = "0.1.0"


def show(sim: Simulation, **options):
    """A live notebook widget of ``sim``, stepping in real time while it is shown
    (``pip install 'softbody[notebook]'``; see :mod:`softbody.notebook`)."""
    # By name, as cli.py loads the viewer: an optional part, loaded on first use.
    return importlib.import_module("softbody.notebook").show(sim, **options)


__all__ = [
    "PIN_MODES",
    "BackendUnavailableError",
    "Config",
    "ConfigError",
    "DistributedSimulation",
    "Ensemble",
    "OutOfMemoryError",
    "SimulationDiverged",
    "Simulation",
    "SoftbodyError",
    "StateError",
    "available_backends",
    "show",
    "steps_per_pass_options",
    "__version__",
]
