"""The one exception tree. Both backends and the native module raise these types.

Every error softbody raises on purpose is a :class:`SoftbodyError`; each is also the
built-in type a caller would expect (``ValueError``, ``RuntimeError``, ``MemoryError``),
so ``except ValueError`` keeps working. I/O failures stay ``OSError``.
"""

from __future__ import annotations

#: Longest value repr an error message quotes (a 400-digit integer is cut short).
MAX_REPR = 80


def short_repr(value: object) -> str:
    """``repr(value)``, shortened to at most MAX_REPR characters."""
    try:
        text = repr(value)
    except Exception:  # a value whose repr fails is still named by its type
        text = f"<{type(value).__name__} object>"
    if len(text) > MAX_REPR:
        text = f"{text[: MAX_REPR - 20]}...{text[-15:]} ({len(text)} characters)"
    return text


class SoftbodyError(Exception):
    """Base class of every error softbody raises on purpose."""


class ConfigError(SoftbodyError, ValueError):
    """A configuration or argument value outside its allowed range.

    ``field`` names the parameter, ``value`` is what was given, ``allowed`` the range.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}={short_repr(value)} is not allowed: expected {allowed}")


class StateError(SoftbodyError, ValueError):
    """An array or saved state with the wrong shape, dtype or contents; or a native
    engine called from a second thread while the first is inside ``step`` ("busy")."""


class BackendUnavailableError(SoftbodyError, RuntimeError):
    """The requested backend cannot run here; the message says how to fix it."""


class SimulationDiverged(SoftbodyError, RuntimeError):
    """A step produced a non-finite position or velocity; the state is kept from before it."""

    def __init__(self, step: int, message: str) -> None:
        self.step = step
        super().__init__(message)


class OutOfMemoryError(SoftbodyError, MemoryError):
    """An allocation was refused; ``bytes`` is the size asked for."""

    def __init__(self, bytes: int, what: str) -> None:
        self.bytes = bytes
        self.what = what
        super().__init__(
            f"could not allocate {bytes} bytes ({bytes / 2**20:.1f} MiB) for {what}: "
            "choose a smaller grid or free memory"
        )
