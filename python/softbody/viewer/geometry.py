"""The grid as the renderer and the mouse see it: spring index lists, picking, bounds."""

from __future__ import annotations

import numpy as np


def spring_indices(
    rows: int, cols: int, row_stride: int = 1, col_stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Static GL_LINES index lists (uint32) of the horizontal and vertical springs.

    Each spring (p, q) is listed as (q, p): with GL's default last-vertex convention
    the provoking vertex, whose flat colour the whole line takes, is p, and the vertex
    shader at p computes the strain of the spring from p to its right (horizontal
    list) or lower (vertical list) neighbour. With strides, only the horizontal springs
    of every row_stride-th row and the vertical ones of every col_stride-th column are
    listed (the last row and column always), each still whole along its line.
    """
    idx = np.arange(rows * cols, dtype=np.uint32).reshape(rows, cols)
    r = np.unique(np.r_[0:rows:row_stride, rows - 1])
    c = np.unique(np.r_[0:cols:col_stride, cols - 1])
    h = idx[r]
    v = idx[:, c]
    horizontal = np.stack([h[:, 1:].ravel(), h[:, :-1].ravel()], axis=1).ravel()
    vertical = np.stack([v[1:, :].ravel(), v[:-1, :].ravel()], axis=1).ravel()
    return horizontal, vertical


def line_stride(cell_px: float, min_gap_px: float, current: int) -> int:
    """Every how many rows (or columns) to draw a line so lines stay min_gap_px apart;
    it changes only when the gap leaves [min_gap_px, 2.5 min_gap_px] (no flicker)."""
    if cell_px <= 0:
        return current
    gap = current * cell_px
    if min_gap_px <= gap <= 2.5 * min_gap_px or (current == 1 and gap >= min_gap_px):
        return current
    return max(1, int(np.ceil(min_gap_px / cell_px)))


def nearest_point(
    positions: np.ndarray, x: float, y: float, radius: float
) -> tuple[int, int] | None:
    """The (row, col) of the point closest to (x, y), if it lies within radius."""
    flat = positions.reshape(-1, 2).astype(np.float64)
    d2 = (flat[:, 0] - x) ** 2 + (flat[:, 1] - y) ** 2
    i = int(np.argmin(d2))
    if d2[i] > radius * radius:
        return None
    return divmod(i, positions.shape[1])


def bounds(positions: np.ndarray) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of the points."""
    flat = positions.reshape(-1, 2)
    x, y = flat[:, 0], flat[:, 1]  # 1-D reductions: far faster than min(axis=0) here
    return float(x.min()), float(x.max()), float(y.min()), float(y.max())
