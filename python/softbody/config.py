"""Validated parameters of a simulation (the specification's constants)."""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from .contract import MAX_CIRCLES, MAX_POINTS, MAX_SIDE, real_range
from .errors import ConfigError

PIN_MODES = ("corners", "top", "none")
U64_MAX = (1 << 64) - 1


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
    # Beyond the specification, all off by default (docs/step-contract.md, "Extended step").
    shear_coeff: float = 0.0  # N/m, springs along both diagonals of every quad
    bend_coeff: float = 0.0  # N/m, springs to the second neighbour along rows and columns
    tear_strain: float | None = None  # a spring stretched beyond this strain breaks for good
    wind_velocity: tuple[float, float] = (0.0, 0.0)  # m/s, the air's velocity
    wind_drag: float = 0.0  # N s/m, drag on each point's velocity relative to the air
    floor: float | None = None  # m, height of a floor the cloth stays on or above
    circles: tuple[tuple[float, float, float], ...] = ()  # (x, y, radius), m
    friction: float = 0.5  # share of a contact step's motion lost, in [0, 1]
    # True when rest_length was left to follow spacing (kept through replace()).
    _rest_follows_spacing: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Each value is checked, then stored as a plain Python int/float/bool/str, so a
        # fixed-width NumPy integer can never wrap around in rows*cols.
        put = object.__setattr__
        put(self, "rows", check_int("rows", self.rows, 1, MAX_SIDE))
        put(self, "cols", check_int("cols", self.cols, 1, MAX_SIDE))
        if self.rows * self.cols > MAX_POINTS:
            raise ConfigError("rows*cols", self.rows * self.cols, f"at most {MAX_POINTS} points")
        put(self, "spacing", check_real("spacing", self.spacing, *real_range("spacing")))
        if self.rest_length is None:
            put(self, "rest_length", self.spacing)
            put(self, "_rest_follows_spacing", True)
        for name in _REAL_FIELDS:
            put(self, name, check_real(name, getattr(self, name), *real_range(name)))
        put(self, "gravity_enabled", check_flag("gravity_enabled", self.gravity_enabled))
        if not isinstance(self.pin, str) or self.pin not in PIN_MODES:
            raise ConfigError("pin", self.pin, f"one of {', '.join(PIN_MODES)}")
        put(self, "pin", str(self.pin))
        put(self, "seed", check_int("seed", self.seed, 0, U64_MAX))
        for name in ("shear_coeff", "bend_coeff", "wind_drag", "friction"):
            put(self, name, check_real(name, getattr(self, name), *real_range(name)))
        for name in ("tear_strain", "floor"):
            if getattr(self, name) is not None:
                low, high = real_range(name)
                allowed = f"None or a finite number in [{low:g}, {high:g}]"
                put(self, name, check_real(name, getattr(self, name), low, high, allowed))
        put(self, "wind_velocity", _pair("wind_velocity", self.wind_velocity))
        put(self, "circles", _circles(self.circles))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def points(self) -> int:
        return self.rows * self.cols

    @property
    def has_extras(self) -> bool:
        """True when any term beyond the specification is on (shear, bend, tearing,
        wind drag, floor, circles): the engines then take their extended path."""
        return bool(
            self.shear_coeff
            or self.bend_coeff
            or self.tear_strain is not None
            or self.wind_drag
            or self.floor is not None
            or self.circles
        )

    def replace(self, **changes: object) -> Config:
        """A copy with some fields changed (validated again).

        A rest_length that was left to follow spacing keeps following it.
        """
        names = self.field_names()
        for name, value in changes.items():
            if name not in names:
                raise ConfigError(name, value, f"a field of Config: {', '.join(names)}")
        if self._rest_follows_spacing and "rest_length" not in changes:
            changes["rest_length"] = None
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]  # validated

    def to_dict(self) -> dict[str, object]:
        return {name: getattr(self, name) for name in self.field_names()}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)


#: The fields beyond the specification (a save file may lack them: their defaults apply).
EXTRA_FIELDS = (
    "shear_coeff",
    "bend_coeff",
    "tear_strain",
    "wind_velocity",
    "wind_drag",
    "floor",
    "circles",
    "friction",
)


def _sized(value: object, n: int) -> bool:
    """True when ``value`` is a sequence of n items (not a string; a 0-d array is none)."""
    if isinstance(value, (str, bytes)):
        return False
    try:
        return len(value) == n  # type: ignore[arg-type]
    except TypeError:
        return False


def _pair(name: str, value: object) -> tuple[float, float]:
    low, high = real_range(name)
    allowed = f"two finite numbers in [{low:g}, {high:g}]"
    if not _sized(value, 2):
        raise ConfigError(name, value, allowed)
    x, y = (check_real(name, v, low, high, allowed) for v in value)  # type: ignore[attr-defined]
    return (x, y)


def _circles(value: object) -> tuple[tuple[float, float, float], ...]:
    allowed = f"up to {MAX_CIRCLES} (x, y, radius) triples, radius > 0"
    try:
        items = list(value)  # type: ignore[call-overload]
    except TypeError:  # not iterable (a number, a 0-d array)
        raise ConfigError("circles", value, allowed) from None
    if isinstance(value, (str, bytes)):
        raise ConfigError("circles", value, allowed)
    out = []
    for c in items:
        if not _sized(c, 3):
            raise ConfigError("circles", value, allowed)
        try:
            x, y = (check_real("circles", v, *real_range("circle_centre"), allowed) for v in c[:2])
            r = check_real("circles", c[2], *real_range("circle_radius"), allowed)
        except ConfigError:
            raise ConfigError("circles", value, allowed) from None
        out.append((x, y, r))
    if len(out) > MAX_CIRCLES:
        raise ConfigError("circles", value, allowed)
    return tuple(out)


#: The real-valued fields of the specification checked after spacing (their ranges are
#: the contract's, softbody.contract.RANGES).
_REAL_FIELDS = (
    "spring_coeff",
    "rest_length",
    "damping_coeff",
    "mass",
    "gravity",
    "external_magnitude",
    "dt",
)


def check_int(name: str, value: object, low: int, high: int, allowed: str | None = None) -> int:
    """``value`` as a Python int in [low, high] (an int or NumPy integer, never a bool)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(name, value, allowed or f"an integer in [{low}, {high}]")
    x = int(value)
    if not low <= x <= high:
        raise ConfigError(name, value, allowed or f"an integer in [{low}, {high}]")
    return x


def check_real(
    name: str, value: object, low: float, high: float, allowed: str | None = None
) -> float:
    """``value`` as a finite Python float in [low, high]: a real number (int, float,
    NumPy scalar, Fraction...), not a bool, string or array, and not too large for a
    float (``10**400`` is named here, not an OverflowError)."""
    allowed = allowed or f"a finite number in [{low:g}, {high:g}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ConfigError(name, value, allowed)
    try:
        x = float(value)
    except (OverflowError, TypeError, ValueError):
        raise ConfigError(name, value, allowed) from None
    if not (math.isfinite(x) and low <= x <= high):
        raise ConfigError(name, value, allowed)
    return x


def check_flag(name: str, value: object) -> bool:
    """``value`` as a Python bool: only True/False (or NumPy's), never 0, 1 or "False"."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(name, value, "True or False (a bool)")
    return bool(value)
