"""One rank's window: an engine of the existing backends stepping the rank's band and
halo as a grid of its own, with the grid's pins and forces on the window's rows.

Rows on a window edge that is a cut (not the grid's own edge) are pinned, ``reach`` of
them: a pinned point's step is p' = p, always finite, so the only rows that can go
wrong in one step from an exact state (those rows) can never report a divergence that
the whole grid would not have (docs/distributed.md)."""

from __future__ import annotations

import numpy as np

from .. import _core
from ..backends import create_engine
from ..config import Config
from ..simulation import _force_lists
from .bands import Band, reach, window_seed


class Window:
    def __init__(
        self,
        cfg: Config,
        band: Band,
        backend: str,
        threads: int | None,
        positions: np.ndarray,
        velocities: np.ndarray,
        pinned: np.ndarray,
    ) -> None:
        self.band = band
        self.first = band.window_first
        self.cfg = cfg.replace(
            rows=band.window_rows, seed=window_seed(cfg.seed, band.window_first, cfg.cols)
        )
        self.edge_pins = np.zeros((band.window_rows, cfg.cols), dtype=bool)
        depth = reach(cfg)
        if band.window_first > 0:
            self.edge_pins[:depth] = True
        if band.window_stop < cfg.rows:
            self.edge_pins[-depth:] = True
        self.pinned = pinned  # the grid's pins on the window's rows
        self.forces = np.zeros((band.window_rows, cfg.cols, 2), dtype=np.float32)
        self.engine = create_engine(
            backend, self.cfg, threads, None, positions, velocities, pinned | self.edge_pins
        )
        # Torn-spring bits a window can hold: none for springs that leave it at a cut.
        self.possible = (
            _core.possible_broken_bits(
                band.window_rows, cfg.cols, cfg.shear_coeff != 0.0, cfg.bend_coeff != 0.0
            )
            if cfg.tear_strain is not None
            else None
        )

    # --- rows in grid numbering ----------------------------------------------------
    def local(self, row: int) -> int:
        return row - self.first

    def holds(self, row: int) -> bool:
        return self.band.window_first <= row < self.band.window_stop

    def rows_pair(self, first: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        return self.engine.rows_pair(self.local(first), self.local(stop))

    def set_rows_pair(self, first: int, previous: np.ndarray, positions: np.ndarray) -> None:
        self.engine.set_rows_pair(self.local(first), previous, positions)

    def broken_springs(self) -> np.ndarray:
        """The window's torn-spring bits (only where springs can tear)."""
        bits = self.engine.broken_springs()
        assert bits is not None, "called only where springs can tear"
        return bits

    def set_broken_springs(self, bits: np.ndarray) -> None:
        """Writes the window's bits, less those of springs that leave it at a cut."""
        assert self.possible is not None
        self.engine.set_broken_springs(np.ascontiguousarray(bits & self.possible))

    # --- pins and forces -------------------------------------------------------------
    def set_pinned(self, pinned: np.ndarray) -> None:
        self.engine.set_pinned(pinned | self.edge_pins)
        self.pinned = pinned

    def set_forces(self, forces: np.ndarray) -> None:
        self.engine.set_forces(*_force_lists(forces))
        self.forces = forces

    # --- whole state ---------------------------------------------------------------------
    def snapshot(self) -> object:
        """The window's state, kept where its engine keeps it (on the card for CUDA)."""
        return self.engine.snapshot()

    def restore(self, snap: object) -> None:
        self.engine.restore(snap)

    def step(self, n: int, first_step: int, gravity: bool, external: float) -> int:
        return self.engine.step(n, first_step, gravity, external)
