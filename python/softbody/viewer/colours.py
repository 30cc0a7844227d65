"""The viewer's colours and the strain scale that maps a spring's stretch to one (no Qt).

A spring's strain is length / rest_length - 1: grey at 0, red at +scale and beyond,
blue at -min(scale, 100%) and beyond (a spring cannot shrink by more than its length,
so the blue end never lies past -100%). The scale is fixed by the user, or follows
the cloth without changing its meaning every second: it starts at 50%, grows (a step
of the 1-2-5 ladder above the 98th percentile of the stretch, its median over the
last half second, so a frame or two of a jerk or a divergence does not move it), and
once the cloth settles takes the step above the stretch then and stays there, until
the run starts over. The legend says which.
"""

from __future__ import annotations

import math

import numpy as np

from .options import check_strain_scale

BACKGROUND = (0.07, 0.08, 0.10, 1.0)
PLAIN_COLOUR = (0.55, 0.80, 1.00, 1.0)
NEUTRAL_COLOUR = (0.80, 0.82, 0.85)  # strain 0
STRETCH_COLOUR = (1.00, 0.22, 0.10)  # strain >= +scale
COMPRESS_COLOUR = (0.20, 0.50, 1.00)  # strain <= -scale
PIN_COLOUR = (1.0, 0.80, 0.15, 1.0)
GRAB_COLOUR = (0.30, 1.0, 0.45, 1.0)
OBSTACLE_COLOUR = (0.80, 0.45, 0.95, 1.0)  # the floor's and circles' outlines
OBSTACLE_FILL = (0.15, 0.12, 0.20, 1.0)  # inside them

DEFAULT_STRAIN_SCALE = 0.5  # the auto scale's start, and what tests of fixed colour use
SCALE_PERCENTILE = 98.0  # the auto scale covers this share of the springs unsaturated
SCALE_LADDER = tuple(m * 10.0**e for e in range(-2, 1) for m in (1.0, 2.0, 5.0))  # 1%..500%
SCALE_MEDIAN_OF = 5  # samples (half a second of readout refreshes) the growth looks at
MAX_COMPRESSION = 1.0  # no spring shrinks by more than 100%
SAMPLE_SIDE = 64  # the auto scale looks at about SAMPLE_SIDE^2 points' springs


def strain_colours(strain, scale: float = DEFAULT_STRAIN_SCALE) -> np.ndarray:
    """RGBA float colours for strains (what the spring shader computes)."""
    s = np.asarray(strain, dtype=np.float64)
    t = np.clip(np.where(s > 0, s / scale, s / min(scale, MAX_COMPRESSION)), -1.0, 1.0)[..., None]
    neutral = np.asarray(NEUTRAL_COLOUR)
    rgb = (
        neutral
        + np.maximum(t, 0) * (np.asarray(STRETCH_COLOUR) - neutral)
        + np.maximum(-t, 0) * (np.asarray(COMPRESS_COLOUR) - neutral)
    )
    return np.concatenate([rgb, np.ones_like(t)], axis=-1)


def sample_strains(
    positions: np.ndarray, rest_length: float, broken: np.ndarray | None = None
) -> np.ndarray:
    """Strains of the structural springs leaving a strided subset of about SAMPLE_SIDE^2
    points; with ``broken`` (Simulation.broken_springs), torn springs are left out (a
    torn spring's ends drift metres apart, which would set the scale past any
    intact spring's strain)."""
    rows, cols = positions.shape[:2]
    sr = max(1, math.ceil(rows / SAMPLE_SIDE))
    sc = max(1, math.ceil(cols / SAMPLE_SIDE))
    p = positions.astype(np.float64, copy=False)
    parts = []
    if cols > 1:
        d = p[::sr, 1::sc] - p[::sr, : cols - 1 : sc]
        length = np.hypot(d[..., 0], d[..., 1])
        if broken is not None:
            length = length[(broken[::sr, : cols - 1 : sc] & 1) == 0]
        parts.append(length.ravel())
    if rows > 1:
        d = p[1::sr, ::sc] - p[: rows - 1 : sr, ::sc]
        length = np.hypot(d[..., 0], d[..., 1])
        if broken is not None:
            length = length[(broken[: rows - 1 : sr, ::sc] & 2) == 0]
        parts.append(length.ravel())
    if not parts:
        return np.zeros(0)
    length = np.concatenate(parts)
    return length / rest_length - 1.0 if rest_length > 0 else length


class StrainScale:
    """The strain that gets the full colour: fixed, or following the cloth."""

    def __init__(self, fixed: float | None = None) -> None:
        check_strain_scale(fixed)
        self.fixed = fixed
        self.value = fixed if fixed is not None else DEFAULT_STRAIN_SCALE
        self.settled = False  # auto: the cloth settled and the scale stays put
        self._moved = False  # the cloth has moved since the start
        self._levels: list[float] = []

    @property
    def auto(self) -> bool:
        return self.fixed is None

    @property
    def compress(self) -> float:
        """The compression drawn full blue (as a positive number)."""
        return min(self.value, MAX_COMPRESSION)

    def update(self, strains: np.ndarray, settled: bool = False) -> float:
        """Follow a sample of strains (auto mode; ``settled``: the cloth has all but
        stopped, so the scale is set for good); returns the scale."""
        if self.fixed is not None or self.settled or len(strains) == 0:
            return self.value
        level = float(np.percentile(np.maximum(strains, 0.0), SCALE_PERCENTILE))
        if settled and self._moved:  # a cloth still at its start has not settled yet
            self.value, self.settled = _step_above(level), True
            return self.value
        self._moved = self._moved or not settled
        self._levels = [*self._levels[1 - SCALE_MEDIAN_OF :], level]
        typical = float(np.median(self._levels))
        if typical > self.value:
            self.value = _step_above(typical)
        return self.value

    def restart(self) -> None:
        """The run started over: follow the cloth again from the start."""
        if self.fixed is None:
            self.value, self.settled, self._moved = DEFAULT_STRAIN_SCALE, False, False
            self._levels = []

    def label(self) -> str:
        """The legend's stretch end, e.g. '5%' or '120%'."""
        return _percent(self.value)

    def compress_label(self) -> str:
        return _percent(self.compress)

    def mode(self) -> str:
        """What the legend says of the scale."""
        if not self.auto:
            return "fixed scale"
        return "auto, fixed once settled" if self.settled else "auto, grows with the cloth"


def _step_above(level: float) -> float:
    return next((s for s in SCALE_LADDER if s >= level), SCALE_LADDER[-1])


def _percent(x: float) -> str:
    p = 100.0 * x
    return f"{p:.2g}%" if p < 1 else f"{p:.0f}%"
