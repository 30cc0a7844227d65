"""An independent float64 NumPy model of the specification, for the tests only.

Written from the specification's formulas (not from the engines' code): springs are
summed as whole-array slices, the random force uses the same counter-based draw.
"""

from __future__ import annotations

import numpy as np

M64 = (1 << 64) - 1


def draws(seed: int, step: int, points: int) -> np.ndarray:
    """The (points, 2) uniform draws in [-1, 1) of the contract's SplitMix64 stream (docs/step-contract.md)."""
    with np.errstate(over="ignore"):
        idx = np.arange(2 * points, dtype=np.uint64)
        z = (
            np.uint64((seed * 0x9E3779B97F4A7C15) & M64)
            + np.uint64((step * 0xD1B54A32D192ED03) & M64)
            + idx * np.uint64(0x8CB92BA72F3D8DD7)
            + np.uint64(0x9E3779B97F4A7C15)
        )
        z ^= z >> np.uint64(30)
        z *= np.uint64(0xBF58476D1CE4E5B9)
        z ^= z >> np.uint64(27)
        z *= np.uint64(0x94D049BB133111EB)
        z ^= z >> np.uint64(31)
    u = (z >> np.uint64(40)).astype(np.float64) / 2.0**24 * 2.0 - 1.0
    return u.reshape(points, 2)


class Reference:
    """Float64 state (positions, velocities) stepped with the specification's algorithm."""

    def __init__(self, cfg, positions=None, velocities=None, pinned=None):
        self.cfg = cfg
        rows, cols = cfg.rows, cfg.cols
        if positions is None:
            c, r = np.meshgrid(np.arange(cols), np.arange(rows))
            positions = np.stack([c * cfg.spacing, -r * cfg.spacing], axis=-1)
        self.p = np.array(positions, dtype=np.float64)
        self.v = np.zeros_like(self.p) if velocities is None else np.array(velocities, np.float64)
        self.pinned = np.zeros((rows, cols), bool) if pinned is None else np.array(pinned)
        self.forces = np.zeros_like(self.p)
        self.gravity_enabled = cfg.gravity_enabled
        self.external_magnitude = cfg.external_magnitude
        self.step_count = 0

    def _spring(self, p, q, coeff=None, rest=None):
        """The force of springs from p to q on p (the specification's formula)."""
        coeff = self.cfg.spring_coeff if coeff is None else coeff
        rest = self.cfg.rest_length if rest is None else rest
        d = q - p
        dist = np.sqrt((d**2).sum(axis=-1, keepdims=True))
        safe = np.where(dist > 0, dist, 1.0)
        mag = coeff * (dist - rest)
        return np.where(dist > 0, mag * d / safe, 0.0)

    def _extra_springs(self, p, f):
        """Shear (diagonals, rest L*sqrt(2)) and bend (second neighbours, rest 2L)."""
        cfg = self.cfg
        k, rest = cfg.shear_coeff, cfg.rest_length * np.sqrt(2.0)
        if k:
            f[1:, 1:] += self._spring(p[1:, 1:], p[:-1, :-1], k, rest)  # up-left
            f[1:, :-1] += self._spring(p[1:, :-1], p[:-1, 1:], k, rest)  # up-right
            f[:-1, 1:] += self._spring(p[:-1, 1:], p[1:, :-1], k, rest)  # down-left
            f[:-1, :-1] += self._spring(p[:-1, :-1], p[1:, 1:], k, rest)  # down-right
        k, rest = cfg.bend_coeff, 2.0 * cfg.rest_length
        if k:
            f[:, 2:] += self._spring(p[:, 2:], p[:, :-2], k, rest)
            f[:, :-2] += self._spring(p[:, :-2], p[:, 2:], k, rest)
            f[2:, :] += self._spring(p[2:, :], p[:-2, :], k, rest)
            f[:-2, :] += self._spring(p[:-2, :], p[2:, :], k, rest)

    def step(self, n: int = 1) -> None:
        cfg = self.cfg
        for _ in range(n):
            p, v = self.p, self.v
            f = -cfg.damping_coeff * v
            if self.gravity_enabled:
                f[..., 1] -= cfg.gravity * cfg.mass
            if self.external_magnitude:
                u = draws(cfg.seed, self.step_count, cfg.rows * cfg.cols)
                f += self.external_magnitude * u.reshape(p.shape)
            f[:, 1:] += self._spring(p[:, 1:], p[:, :-1])  # left neighbour
            f[:, :-1] += self._spring(p[:, :-1], p[:, 1:])  # right neighbour
            f[1:, :] += self._spring(p[1:, :], p[:-1, :])  # up neighbour
            f[:-1, :] += self._spring(p[:-1, :], p[1:, :])  # down neighbour
            self._extra_springs(p, f)
            f += self.forces
            a = f / cfg.mass
            new = p + v * cfg.dt + 0.5 * a * cfg.dt**2
            new[self.pinned] = p[self.pinned]
            self.v = (new - p) / cfg.dt
            self.p = new
            self.step_count += 1
