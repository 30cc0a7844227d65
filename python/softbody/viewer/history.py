"""What the lab bench's plots show (no Qt): samples of a running cloth's energies, largest
strain and sag over simulated time, kept for the last ``span`` simulated seconds, and
written out as CSV. A sample is taken from the public Simulation API (measures.py).
"""

from __future__ import annotations

import csv
from collections import deque
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from . import measures

#: The columns, in order: name, unit (the CSV's header says both).
COLUMNS = (
    ("t", "s"),
    ("kinetic", "J"),
    ("spring", "J"),
    ("gravitational", "J"),
    ("largest_strain", ""),
    ("sag", "m"),
)
DEFAULT_SPAN_S = 60.0  # simulated seconds the plots scroll over


class History:
    """Samples in simulated time; a sample at an earlier time than the last (the run was
    reset) starts the history over."""

    def __init__(self, span: float = DEFAULT_SPAN_S) -> None:
        if not (isinstance(span, (int, float)) and np.isfinite(span) and span > 0):
            raise ConfigError("span", span, "a finite number of simulated seconds > 0")
        self.span = float(span)
        self.paused = False  # paused: samples are not taken, the plots hold still
        self._rows: deque[tuple[float, ...]] = deque()

    def __len__(self) -> int:
        return len(self._rows)

    def sample(self, sim) -> bool:
        """Take one sample of ``sim`` now; False when paused or at a time already taken."""
        if self.paused:
            return False
        t = float(sim.time)
        if self._rows and t < self._rows[-1][0]:
            self._rows.clear()
        elif self._rows and t == self._rows[-1][0]:
            return False
        e = measures.energies(sim)
        self._rows.append(
            (
                t,
                e.kinetic,
                e.spring,
                e.gravitational,
                measures.largest_strain(sim),
                measures.sag(sim),
            )
        )
        while self._rows[-1][0] - self._rows[0][0] > self.span:
            self._rows.popleft()
        return True

    def column(self, name: str) -> np.ndarray:
        i = [c for c, _ in COLUMNS].index(name)
        return np.fromiter((r[i] for r in self._rows), np.float64, len(self._rows))

    def clear(self) -> None:
        self._rows.clear()

    def write_csv(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow([f"{n} ({u})" if u else n for n, u in COLUMNS])
            w.writerows([repr(v) for v in row] for row in self._rows)
        return path
