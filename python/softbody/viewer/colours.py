"""The viewer's colours and the strain scale that maps a spring's stretch to one (no Qt).

A spring's strain is length / rest_length - 1: grey at 0, red at +scale and beyond,
blue at -scale and beyond. The scale either is fixed by the user or follows the cloth:
a step of the 1-2-5 ladder just above the 98th percentile of |strain|, so a 256x256
cloth whose top springs stretch by 80% does not read as solid red, and the legend's
numbers stay put while the cloth moves.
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

DEFAULT_STRAIN_SCALE = 0.5  # before the first sample, and what tests of fixed colour use
SCALE_PERCENTILE = 98.0  # the auto scale covers this share of the springs unsaturated
SCALE_SHRINK_BELOW = 0.4  # the auto scale steps down only when the percentile drops below this
SCALE_LADDER = tuple(m * 10.0**e for e in range(-4, 2) for m in (1.0, 2.0, 5.0))
SAMPLE_SIDE = 64  # the auto scale looks at about SAMPLE_SIDE^2 points' springs


def strain_colours(strain, scale: float = DEFAULT_STRAIN_SCALE) -> np.ndarray:
    """RGBA float colours for strains (what the spring shader computes)."""
    t = np.clip(np.asarray(strain, dtype=np.float64) / scale, -1.0, 1.0)[..., None]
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
    """The |strain| that gets the full colour: fixed, or following the cloth."""

    def __init__(self, fixed: float | None = None) -> None:
        check_strain_scale(fixed)
        self.fixed = fixed
        self.value = fixed if fixed is not None else DEFAULT_STRAIN_SCALE

    @property
    def auto(self) -> bool:
        return self.fixed is None

    def update(self, strains: np.ndarray) -> float:
        """Follow a sample of strains (auto mode); returns the scale."""
        if self.fixed is not None or len(strains) == 0:
            return self.value
        level = float(np.percentile(np.abs(strains), SCALE_PERCENTILE))
        if level > self.value or level < SCALE_SHRINK_BELOW * self.value:
            self.value = next((s for s in SCALE_LADDER if s >= level), SCALE_LADDER[-1])
        return self.value

    def label(self) -> str:
        """The legend's end value, e.g. '5%' or '120%'."""
        return _percent(self.value)


def _percent(x: float) -> str:
    p = 100.0 * x
    return f"{p:.2g}%" if p < 1 else f"{p:.0f}%"
