"""softbody: a 2D mass-spring cloth engine with a Rust CPU engine and a CUDA GPU engine."""

from __future__ import annotations

from .backends import available_backends, steps_per_pass_options
from .config import PIN_MODES, Config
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

__all__ = [
    "PIN_MODES",
    "BackendUnavailableError",
    "Config",
    "ConfigError",
    "Ensemble",
    "OutOfMemoryError",
    "SimulationDiverged",
    "Simulation",
    "SoftbodyError",
    "StateError",
    "available_backends",
    "steps_per_pass_options",
    "__version__",
]
