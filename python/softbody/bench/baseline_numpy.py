"""The benchmark baseline: the cloth step as plain vectorised NumPy, the way a user would
write it (whole-array float32 operations, a temporary per operation, no Python loop over
points). It shows how far ahead of that the engines are; it agrees with them to rounding.
"""

from __future__ import annotations

import numpy as np

from .. import grid
from ..config import Config
from ..errors import SimulationDiverged, StateError

# DESIGN.md's counter-based random force (SplitMix64), in wrapping uint64 arithmetic.
GOLDEN, STEP_MUL, INDEX_MUL = 0x9E3779B97F4A7C15, 0xD1B54A32D192ED03, 0x8CB92BA72F3D8DD7
MIX1, MIX2, U64 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB), (1 << 64) - 1


def uniform(seed: int, step: int, shape: tuple[int, int]) -> np.ndarray:
    """u(seed, step, index, comp) for every point, as a float32 (rows, cols, 2) array."""
    offset = np.uint64((seed * GOLDEN + step * STEP_MUL + GOLDEN) & U64)
    z = np.arange(2 * shape[0] * shape[1], dtype=np.uint64) * np.uint64(INDEX_MUL) + offset
    z = (z ^ (z >> 30)) * MIX1
    z = (z ^ (z >> 27)) * MIX2
    z ^= z >> 31
    u = (z >> 40).astype(np.float32) * np.float32(2**-24) * np.float32(2) - np.float32(1)
    return u.reshape(*shape, 2)


class NumpyCloth:
    """A Config's grid stepped with NumPy; the parts of the Simulation API a benchmark uses."""

    backend, threads, steps_per_pass, stream = "numpy", 1, 1, None

    def __init__(self, config: Config | None = None, positions=None, velocities=None) -> None:
        self.config = cfg = Config() if config is None else config
        self.shape = cfg.shape
        f32 = np.float32
        # TODO(lead): derived constants from _core (one place for half_dt2, gravity force)
        self._dt, self._mass, self._k = f32(cfg.dt), f32(cfg.mass), f32(cfg.spring_coeff)
        self._rest, self._damping = f32(cfg.rest_length), f32(cfg.damping_coeff)
        self._half_dt2 = (f32(0.5) * self._dt) * self._dt
        self._gravity_force = -(f32(cfg.gravity) * self._mass)
        self._pinned = grid.pin_mask(*self.shape, cfg.pin)
        self.reset()
        if positions is not None:
            self._p = np.array(positions, dtype=np.float32)
            self._v = (
                np.zeros_like(self._p) if velocities is None else np.array(velocities, np.float32)
            )
            if self._p.shape != (*self.shape, 2) or self._v.shape != self._p.shape:
                raise StateError(f"positions and velocities must have shape {(*self.shape, 2)}")

    def reset(self) -> None:
        """Back to the rest grid, at rest, with no user forces."""
        self._p = grid.rest_positions(self.config)
        self._v = np.zeros_like(self._p)
        self._forces = np.zeros_like(self._p)
        self.gravity_enabled = self.config.gravity_enabled
        self.external_magnitude = self.config.external_magnitude
        self.step_count = 0

    positions = property(lambda self: self._p.copy())
    velocities = property(lambda self: self._v.copy())

    def apply_force(self, row: int, col: int, fx: float, fy: float) -> None:
        self._forces[row, col] += np.float32((fx, fy))

    def clear_forces(self) -> None:
        self._forces[:] = 0

    def _springs(self, d: np.ndarray) -> np.ndarray:
        """Force of each spring (d = far end - near end) on its near end."""
        dist = np.sqrt((d * d).sum(axis=-1, keepdims=True))
        s = np.divide(self._k * (dist - self._rest), dist, out=np.zeros_like(dist), where=dist > 0)
        return s * d

    def step(self, n: int = 1) -> None:
        """Advance n steps; raises SimulationDiverged (state kept) on a non-finite position."""
        for _ in range(int(n)):
            p, v = self._p, self._v
            f = -self._damping * v
            if self.gravity_enabled:
                f[..., 1] += self._gravity_force
            if self.external_magnitude:
                u = uniform(self.config.seed, self.step_count, self.shape)
                f += np.float32(self.external_magnitude) * u
            s = self._springs(p[:, 1:] - p[:, :-1])  # between neighbours in a row
            f[:, :-1] += s
            f[:, 1:] -= s
            s = self._springs(p[1:] - p[:-1])  # between neighbours in a column
            f[:-1] += s
            f[1:] -= s
            f += self._forces
            new = (p + v * self._dt) + (f / self._mass) * self._half_dt2
            new[self._pinned] = p[self._pinned]
            if not np.isfinite(new).all():
                raise SimulationDiverged(
                    self.step_count, f"step {self.step_count} diverged (numpy)"
                )
            self._p, self._v = new, (new - p) / self._dt
            self.step_count += 1
