"""The one exception tree. Both backends raise these types."""

from __future__ import annotations


class SoftbodyError(Exception):
    """Base class of every error softbody raises on purpose."""


class ConfigError(SoftbodyError, ValueError):
    """A configuration or argument value outside its allowed range."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}={value!r} is not allowed: expected {allowed}")


class StateError(SoftbodyError, ValueError):
    """An array handed to a simulation has the wrong shape, dtype or contents."""


class BackendUnavailableError(SoftbodyError, RuntimeError):
    """The requested backend cannot run here; the message says how to fix it."""


class SimulationDiverged(SoftbodyError, RuntimeError):
    """A step produced a non-finite position; the state is kept from before it."""

    def __init__(self, step: int, message: str) -> None:
        self.step = step
        super().__init__(message)
