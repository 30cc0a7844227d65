"""What every engine offers the Simulation facade (and nothing else calls)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class Engine(Protocol):
    """One running grid on one device.

    Arrays passed in are already validated by the facade: float32 (rows, cols, 2)
    C-contiguous positions/velocities, bool (rows, cols) pins, int64 (k,) point
    indices with float32 (k, 2) forces. Arrays returned are fresh host copies.
    """

    @property
    def name(self) -> str:
        """The backend that is really running: "cpu", "cuda" or "cuda-fast"."""
        ...

    @property
    def threads(self) -> int | None:
        """Worker threads, or None where it has no meaning."""
        ...

    @property
    def steps_per_pass(self) -> int:
        """Steps each pass over memory (or kernel launch) advances."""
        ...

    @property
    def stream(self) -> object:
        """The CuPy stream work is queued on, None on the CPU."""
        ...

    @property
    def device_name(self) -> str:
        """The CPU's model name, or the GPU's name."""
        ...

    @property
    def device_positions(self) -> object:
        """Positions where the engine keeps them (a CuPy view on CUDA, no copy)."""
        ...

    @property
    def device_velocities(self) -> object: ...

    def positions(self) -> np.ndarray: ...

    def velocities(self) -> np.ndarray: ...

    def broken_springs(self) -> np.ndarray | None:
        """Broken-spring bits (uint8 (rows, cols)), or None when nothing can tear."""
        ...

    def set_broken_springs(self, bits: np.ndarray) -> None:
        """Sets the broken-spring bits (uint8 (rows, cols), validated by the facade)."""
        ...

    def previous_positions(self) -> np.ndarray | None:
        """Positions one step ago, or None before the first step after set_state."""
        ...

    def set_state(self, positions: np.ndarray, velocities: np.ndarray) -> None: ...

    def set_positions_pair(self, previous: np.ndarray, positions: np.ndarray) -> None:
        """The state as positions now and one step ago (continues bit for bit)."""
        ...

    def rows_pair(self, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows [r0, r1) as host (previous positions, positions); refused right after
        set_state (no pair yet). A distributed run's halo."""
        ...

    def set_rows_pair(self, r0: int, previous: np.ndarray, positions: np.ndarray) -> None:
        """Overwrites rows [r0, r0 + n) of the pair."""
        ...

    def snapshot(self) -> Any:
        """The whole state (pair or velocities, torn springs), kept where the engine
        keeps it; ``restore`` puts it back bit for bit."""
        ...

    def restore(self, snap: Any) -> None: ...

    def set_pinned(self, pinned: np.ndarray) -> None: ...

    def set_forces(self, indices: np.ndarray, forces: np.ndarray) -> None: ...

    def step(
        self, n: int, first_step: int, gravity_enabled: bool, external_magnitude: float
    ) -> int:
        """Run up to n steps; return how many completed before any divergence."""
        ...
