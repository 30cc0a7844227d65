"""The grid as the renderer and the mouse see it: spring index lists, picking, bounds."""

from __future__ import annotations

import numpy as np


def spring_indices(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Static GL_LINES index lists (uint32) of the horizontal and vertical springs.

    Each spring (p, q) is listed as (q, p): with GL's default last-vertex convention
    the provoking vertex, whose flat colour the whole line takes, is p, and the vertex
    shader at p computes the strain of the spring from p to its right (horizontal
    list) or lower (vertical list) neighbour.
    """
    idx = np.arange(rows * cols, dtype=np.uint32).reshape(rows, cols)
    horizontal = np.stack([idx[:, 1:].ravel(), idx[:, :-1].ravel()], axis=1).ravel()
    vertical = np.stack([idx[1:, :].ravel(), idx[:-1, :].ravel()], axis=1).ravel()
    return horizontal, vertical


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
