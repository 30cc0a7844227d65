"""The benchmark baseline: the cloth step as plain vectorised NumPy, the way a user would
write it (whole-array float32 operations, a temporary per operation, no Python loop over
points). It shows how far ahead of that the engines are; it agrees with them to rounding."""

from __future__ import annotations

import numpy as np

from .. import _core, grid
from ..config import Config
from ..contract import RNG_GOLDEN as GOLDEN
from ..contract import RNG_INDEX_MUL as INDEX_MUL
from ..contract import RNG_MIX1, RNG_MIX2
from ..contract import RNG_STEP_MUL as STEP_MUL
from ..errors import SimulationDiverged, StateError

# The contract's counter-based random force (SplitMix64), in wrapping uint64 arithmetic.
MIX1, MIX2, U64 = np.uint64(RNG_MIX1), np.uint64(RNG_MIX2), (1 << 64) - 1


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
    """A Config's grid stepped with NumPy, through the members of the Simulation API that a
    benchmark uses. The state is the positions and the last step's displacement ``d = p -
    p_prev`` (``v * dt``); the float32 constants are the engines' (``_core.step_constants``)."""

    backend, threads, steps_per_pass, stream = "numpy", 1, 1, None
    _v0: np.ndarray | None  # the velocities as set: read back exactly until the first step

    def __init__(self, config: Config | None = None, positions=None, velocities=None) -> None:
        self.config = cfg = Config() if config is None else config
        self.shape = cfg.shape
        self._pinned = grid.pin_mask(*self.shape, cfg.pin)
        self.reset()
        if positions is not None:
            self._p = np.array(positions, dtype=np.float32)
            vel = np.zeros_like(self._p) if velocities is None else velocities
            self._d = np.asarray(vel, np.float32) * self._constants()["dt"]
            if self._p.shape != (*self.shape, 2) or self._d.shape != self._p.shape:
                raise StateError(f"positions and velocities must have shape {(*self.shape, 2)}")
            self._v0 = np.array(vel, np.float32)

    def reset(self) -> None:
        """Back to the rest grid, at rest, with no user forces."""
        self._p = grid.rest_positions(self.config)
        self._d, self._v0 = np.zeros_like(self._p), np.zeros_like(self._p)
        self._forces = np.zeros_like(self._p)
        self.gravity_enabled = self.config.gravity_enabled
        self.external_magnitude = self.config.external_magnitude
        self.step_count = 0

    def _constants(self) -> dict[str, np.float32]:
        named = _core.step_constants(self.config, self.gravity_enabled, self.external_magnitude)
        return {k: np.float32(v) for k, v in named}

    positions = property(lambda self: self._p.copy())

    @property
    def velocities(self) -> np.ndarray:
        return self._v0.copy() if self._v0 is not None else self._d / self._constants()["dt"]

    def apply_force(self, row: int, col: int, fx: float, fy: float) -> None:
        self._forces[row, col] += np.array((fx, fy), np.float32)

    def clear_forces(self) -> None:
        self._forces[:] = 0

    def step(self, n: int = 1) -> None:
        """Advance n steps; raises SimulationDiverged (state kept) on a non-finite position."""
        k = self._constants()

        def springs(d: np.ndarray) -> np.ndarray:  # each spring's pull on its near end
            dist = np.sqrt((d * d).sum(axis=-1, keepdims=True))
            out = np.zeros_like(dist)  # a spring of zero length pulls nowhere
            stretch = np.divide(dist - k["rest_length"], dist, out=out, where=dist > 0)
            return k["spring_gain"] * stretch * d

        for _ in range(int(n)):
            p = self._p
            move = self._d + k["neg_damp_gain"] * self._d  # the last step's, damped
            move[..., 1] += k["gravity_step"]
            if self.external_magnitude:
                move += k["external_gain"] * uniform(self.config.seed, self.step_count, self.shape)
            s = springs(p[:, 1:] - p[:, :-1])  # between neighbours in a row
            move[:, :-1] += s
            move[:, 1:] -= s
            s = springs(p[1:] - p[:-1])  # between neighbours in a column
            move[:-1] += s
            move[1:] -= s
            new = p + (move + k["gain"] * self._forces)
            new[self._pinned] = p[self._pinned]
            if not np.isfinite(new).all():
                raise SimulationDiverged(self.step_count, f"step {self.step_count} diverged")
            self._p, self._d, self._v0 = new, new - p, None
            self.step_count += 1
