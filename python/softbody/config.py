"""Validated parameters of a simulation (the specification's constants)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError

PIN_MODES = ("corners", "top", "none")
MAX_POINTS = 1 << 30  # keeps every index inside int32 on the GPU
MAX_SIDE = 1 << 16
U64_MAX = (1 << 64) - 1
#: The smallest positive value the float32 engines can divide by without losing it.
F32_TINY = float(np.finfo(np.float32).tiny)


@dataclass(frozen=True)
class Config:
    """Everything about a run that does not change while it runs.

    Units are SI: metres, seconds, kilograms, newtons. ``rest_length=None`` means
    "equal to ``spacing``". Every field is checked on construction; a bad one raises
    :class:`ConfigError` naming the field, the value and the allowed range.
    """

    rows: int = 32
    cols: int = 32
    spacing: float = 1.0  # m, distance between neighbouring points at rest
    spring_coeff: float = 10.0  # N/m
    rest_length: float | None = None  # m, springRelaxDistance
    damping_coeff: float = 0.03  # N s/m
    mass: float = 0.01  # kg per point
    gravity: float = 9.81  # m/s^2, toward -y
    gravity_enabled: bool = True  # initial state of the G key
    external_magnitude: float = 0.0  # N, scale of the random force
    dt: float = 0.01  # s, fixed time step
    pin: str = "corners"  # which points are fixed at the start
    seed: int = 0  # random external force stream
    # True when rest_length was left to follow spacing (kept through replace()).
    _rest_follows_spacing: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_int("rows", self.rows, 1, MAX_SIDE)
        _check_int("cols", self.cols, 1, MAX_SIDE)
        if self.rows * self.cols > MAX_POINTS:
            raise ConfigError("rows*cols", self.rows * self.cols, f"at most {MAX_POINTS} points")
        _check_real("spacing", self.spacing, F32_TINY, 1e6)
        if self.rest_length is None:
            object.__setattr__(self, "rest_length", float(self.spacing))
            object.__setattr__(self, "_rest_follows_spacing", True)
        _check_real("spring_coeff", self.spring_coeff, 0.0, 1e9)
        _check_real("rest_length", self.rest_length, 0.0, 1e6)
        _check_real("damping_coeff", self.damping_coeff, 0.0, 1e9)
        _check_real("mass", self.mass, F32_TINY, 1e9)
        _check_real("gravity", self.gravity, 0.0, 1e6)
        _check_real("external_magnitude", self.external_magnitude, 0.0, 1e9)
        _check_real("dt", self.dt, F32_TINY, 1.0)
        if not isinstance(self.gravity_enabled, bool):
            raise ConfigError("gravity_enabled", self.gravity_enabled, "True or False")
        if self.pin not in PIN_MODES:
            raise ConfigError("pin", self.pin, f"one of {', '.join(PIN_MODES)}")
        _check_int("seed", self.seed, 0, U64_MAX)
        for name in (
            "spacing",
            "rest_length",
            "spring_coeff",
            "damping_coeff",
            "mass",
            "gravity",
            "external_magnitude",
            "dt",
        ):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("rows", "cols", "seed"):
            object.__setattr__(self, name, int(getattr(self, name)))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def points(self) -> int:
        return self.rows * self.cols

    def replace(self, **changes: object) -> Config:
        """A copy with some fields changed (validated again).

        A rest_length that was left to follow spacing keeps following it.
        """
        if self._rest_follows_spacing and "rest_length" not in changes:
            changes["rest_length"] = None
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, object]:
        return {name: getattr(self, name) for name in self.field_names()}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)


def _check_int(name: str, value: object, low: int, high: int) -> None:
    is_int = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if not is_int or not low <= int(value) <= high:  # type: ignore[call-overload]
        raise ConfigError(name, value, f"an integer in [{low}, {high}]")


def _check_real(name: str, value: object, low: float, high: float) -> None:
    allowed = f"a finite number in [{low:g}, {high:g}]"
    if isinstance(value, (bool, str, bytes)):
        raise ConfigError(name, value, allowed)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(name, value, allowed) from None
    too_low = x < low
    if not math.isfinite(x) or too_low or x > high:
        raise ConfigError(name, value, allowed)
