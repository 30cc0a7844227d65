"""What the scene draws, as plain arrays (no Qt): spring vertices, strain colours, picking.

Every spring is one line segment: the vertex buffer holds both ends of every spring
(``grid.spring_pairs`` order), so one ``GL_LINES`` draw call renders the whole cloth
and each spring carries its own strain (hence colour) on both its vertices. The
buffers are allocated once and filled in place every frame.
"""

from __future__ import annotations

import numpy as np

from .. import grid

BACKGROUND = (0.07, 0.08, 0.10, 1.0)
PLAIN_COLOUR = (0.55, 0.80, 1.00, 1.0)
NEUTRAL_COLOUR = (0.80, 0.82, 0.85)  # strain 0
STRETCH_COLOUR = (1.00, 0.22, 0.10)  # strain >= +STRAIN_FULL_SCALE
COMPRESS_COLOUR = (0.20, 0.50, 1.00)  # strain <= -STRAIN_FULL_SCALE
STRAIN_FULL_SCALE = 0.5  # |length/rest - 1| at which a spring gets the full colour


class SpringGeometry:
    """Vertex and strain buffers for all springs of a rows x cols grid."""

    def __init__(self, rows: int, cols: int, rest_length: float) -> None:
        self.rows, self.cols = rows, cols
        self.rest_length = float(rest_length)
        self.pairs = grid.spring_pairs(rows, cols).astype(np.intp)  # (k, 2)
        self.n_springs = k = len(self.pairs)
        self.vertices = np.zeros((2 * k, 2), dtype=np.float32)  # both ends of every spring
        self.strain = np.zeros(k, dtype=np.float32)  # length / rest - 1, per spring
        self.vertex_strain = np.zeros(2 * k, dtype=np.float32)  # the same, per end
        self._flat_index = self.pairs.reshape(-1)
        self._length = np.zeros(k, dtype=np.float32)
        self._d = np.zeros((k, 2), dtype=np.float32)

    def update(self, positions: np.ndarray) -> np.ndarray:
        """Fill the vertex buffer from (rows, cols, 2) positions; returns it."""
        np.take(positions.reshape(-1, 2), self._flat_index, axis=0, out=self.vertices)
        return self.vertices

    def update_strain(self) -> np.ndarray:
        """Per-vertex strain of the last update() (both ends of a spring share it)."""
        ends = self.vertices.reshape(self.n_springs, 2, 2)
        d = np.subtract(ends[:, 1, :], ends[:, 0, :], out=self._d)
        np.einsum("ij,ij->i", d, d, out=self._length)
        np.sqrt(self._length, out=self._length)
        if self.rest_length > 0:
            np.multiply(self._length, np.float32(1.0 / self.rest_length), out=self.strain)
            self.strain -= np.float32(1.0)
        else:  # zero rest length: every spring is "stretched" by its whole length
            self.strain[:] = self._length
        self.vertex_strain.reshape(self.n_springs, 2)[:] = self.strain[:, None]
        return self.vertex_strain


def strain_colours(strain: np.ndarray) -> np.ndarray:
    """RGBA float colours for strains (what the spring shader computes, for checks)."""
    t = np.clip(np.asarray(strain, dtype=np.float64) / STRAIN_FULL_SCALE, -1.0, 1.0)[..., None]
    neutral = np.asarray(NEUTRAL_COLOUR)
    rgb = (
        neutral
        + np.maximum(t, 0) * (np.asarray(STRETCH_COLOUR) - neutral)
        + np.maximum(-t, 0) * (np.asarray(COMPRESS_COLOUR) - neutral)
    )
    return np.concatenate([rgb, np.ones_like(t)], axis=-1)


def nearest_point(
    positions: np.ndarray, x: float, y: float, radius: float
) -> tuple[int, int] | None:
    """The (row, col) of the point closest to (x, y), if it lies within radius."""
    flat = positions.reshape(-1, 2).astype(np.float64)
    d2 = (flat[:, 0] - x) ** 2 + (flat[:, 1] - y) ** 2
    i = int(np.argmin(d2))
    if d2[i] > radius * radius:
        return None
    cols = positions.shape[1]
    return divmod(i, cols)


def bounds(positions: np.ndarray) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of the points."""
    flat = positions.reshape(-1, 2)
    x, y = flat[:, 0], flat[:, 1]  # 1-D reductions: far faster than min(axis=0) here
    return float(x.min()), float(x.max()), float(y.min()), float(y.max())
