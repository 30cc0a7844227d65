"""The CPU backend: the Rust engine in softbody._core."""

from __future__ import annotations

import numpy as np

from ..config import Config
from ..contract import MAX_STEPS_PER_PASS
from ..machine import cpu_model

#: Temporal-blocking depths the engine accepts (steps advanced per pass over memory).
STEPS_PER_PASS: tuple[int, ...] = tuple(range(1, MAX_STEPS_PER_PASS + 1))


class CpuEngine:
    name = "cpu"
    stream = None  # no device queue: every call returns with its work done

    def __init__(
        self,
        cfg: Config,
        threads: int | None,
        steps_per_pass: int | None,
        positions: np.ndarray,
        velocities: np.ndarray,
        pinned: np.ndarray,
    ) -> None:
        from .. import _core

        self._core = _core.Engine(cfg, threads, steps_per_pass)
        if cfg.has_extras:
            self._core.set_extras(cfg)
        self._core.set_state(positions, velocities)
        self._core.set_pinned(pinned)

    @property
    def threads(self) -> int:
        return self._core.threads

    @property
    def steps_per_pass(self) -> int:
        return self._core.steps_per_pass

    @property
    def device_name(self) -> str:
        return cpu_model()

    @property
    def device_positions(self) -> np.ndarray:
        return self.positions()

    @property
    def device_velocities(self) -> np.ndarray:
        return self.velocities()

    def positions(self) -> np.ndarray:
        return self._core.positions()

    def velocities(self) -> np.ndarray:
        return self._core.velocities()

    def broken_springs(self) -> np.ndarray | None:
        return self._core.broken_springs()

    def set_broken_springs(self, bits: np.ndarray) -> None:
        self._core.set_broken_springs(bits)

    def previous_positions(self) -> np.ndarray | None:
        return self._core.previous_positions()

    def set_state(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        self._core.set_state(positions, velocities)

    def set_positions_pair(self, previous: np.ndarray, positions: np.ndarray) -> None:
        self._core.set_positions_pair(previous, positions)

    def rows_pair(self, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows [r0, r1) as (previous positions, positions): a distributed run's halo."""
        return self._core.rows_pair(r0, r1)

    def set_rows_pair(self, r0: int, previous: np.ndarray, positions: np.ndarray) -> None:
        self._core.set_rows_pair(r0, previous, positions)

    def snapshot(self) -> tuple:
        """Host copies of the state: (previous positions or None, velocities when there
        is no pair, positions, torn springs or None)."""
        c = self._core
        previous = c.previous_positions()
        velocities = c.velocities() if previous is None else None
        return previous, velocities, c.positions(), c.broken_springs()

    def restore(self, snap: tuple) -> None:
        previous, velocities, positions, broken = snap
        if previous is None:
            self._core.set_state(positions, velocities)
        else:
            self._core.set_positions_pair(previous, positions)
        if broken is not None:
            self._core.set_broken_springs(broken)

    def set_pinned(self, pinned: np.ndarray) -> None:
        self._core.set_pinned(pinned)

    def set_forces(self, indices: np.ndarray, forces: np.ndarray) -> None:
        self._core.set_forces(indices, forces)

    def step(
        self, n: int, first_step: int, gravity_enabled: bool, external_magnitude: float
    ) -> int:
        return self._core.step(n, first_step, gravity_enabled, external_magnitude)
