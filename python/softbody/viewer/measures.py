"""What a cloth's state measures (no Qt): its springs' strains, its energies, its sag,
how fast it moves and its inverted cells, read from the public Simulation API.

A spring's strain is length / rest - 1, its rest the family's (structural: rest_length,
shear: its diagonal, bend: twice it). Torn springs are left out: they pull no more.
Energies are in joules; the gravitational one is m·g·y summed, from y = 0 (the top row
at rest), and 0 while gravity is off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import Config
from .geometry import FAMILIES

COEFFICIENT = {"structural": "spring_coeff", "shear": "shear_coeff", "bend": "bend_coeff"}
SETTLED_SPEED_PER_HEIGHT = 0.02  # settled: the RMS speed is below this x height per second


def _pairs(shape: tuple[int, int], dr: int, dc: int) -> tuple[slice, slice, slice, slice]:
    """Slices of the owning points (a) and their partners (b) for a spring direction."""
    rows, cols = shape
    c0, c1 = (0, cols - dc) if dc >= 0 else (-dc, cols)
    return slice(0, rows - dr), slice(c0, c1), slice(dr, rows), slice(c0 + dc, c1 + dc)


def spring_lengths(
    positions: np.ndarray, cfg: Config, broken: np.ndarray | None = None
) -> list[tuple[np.ndarray, float, float]]:
    """(lengths of the intact springs, rest length, coefficient) per family direction
    that is on (structural always; shear and bend where their coefficient is > 0)."""
    p = positions.astype(np.float64, copy=False)
    out = []
    for f in FAMILIES:
        k = float(getattr(cfg, COEFFICIENT[f.kind]))
        if f.kind != "structural" and k == 0:
            continue
        ra, ca, rb, cb = _pairs(p.shape[:2], f.dr, f.dc)
        d = p[rb, cb] - p[ra, ca]
        length = np.hypot(d[..., 0], d[..., 1])
        if broken is not None:
            length = length[(broken[ra, ca] & f.bit) == 0]
        out.append((length.ravel(), cfg.rest_length * f.rest_factor, k))
    return out


def strains(positions: np.ndarray, cfg: Config, broken: np.ndarray | None = None) -> np.ndarray:
    """Every intact spring's strain, all families that are on."""
    parts = [
        length / rest - 1.0 for length, rest, _ in spring_lengths(positions, cfg, broken) if rest
    ]
    return np.concatenate(parts) if parts else np.zeros(0)


def largest_strain(sim) -> float:
    """The largest strain of any intact spring now (0 for a single point)."""
    s = strains(sim.positions, sim.config, sim.broken_springs)
    return float(s.max()) if len(s) else 0.0


@dataclass(frozen=True)
class Energies:
    kinetic: float
    spring: float
    gravitational: float

    @property
    def total(self) -> float:
        return self.kinetic + self.spring + self.gravitational


def energies(sim) -> Energies:
    cfg = sim.config
    v = sim.velocities.astype(np.float64)
    kinetic = 0.5 * cfg.mass * float((v * v).sum())
    spring = sum(
        0.5 * k * float(((length - rest) ** 2).sum())
        for length, rest, k in spring_lengths(sim.positions, cfg, sim.broken_springs)
    )
    y = sim.positions[..., 1].astype(np.float64)
    g = cfg.gravity if sim.gravity_enabled else 0.0
    return Energies(kinetic, spring, cfg.mass * g * float(y.sum()))


def sag(sim) -> float:
    """How far the lowest point hangs below the cloth's top at rest (y = 0), m."""
    return -float(sim.positions[..., 1].min())


def rms_speed(sim) -> float:
    v = sim.velocities.astype(np.float64)
    return float(np.sqrt((v * v).sum(-1).mean()))


def settled(sim) -> bool:
    """Whether the cloth has all but stopped: its RMS speed below a share of its
    height per second, so the rule reads the same at any grid size."""
    cfg = sim.config
    height = max(cfg.rows - 1, 1) * cfg.spacing
    return rms_speed(sim) < SETTLED_SPEED_PER_HEIGHT * height


def inverted_cells(positions: np.ndarray) -> int:
    """Cells turned inside out: the corner's two edges (right, down) in the opposite
    order to the cloth at rest (there, right x down points out of the screen's back)."""
    p = positions.astype(np.float64, copy=False)
    if p.shape[0] < 2 or p.shape[1] < 2:
        return 0
    right = p[:-1, 1:] - p[:-1, :-1]
    down = p[1:, :-1] - p[:-1, :-1]
    cross = right[..., 0] * down[..., 1] - right[..., 1] * down[..., 0]
    return int((cross > 0).sum())
