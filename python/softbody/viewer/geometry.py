"""The grid as the renderer and the mouse see it: spring index lists, picking, bounds,
and the outlines of obstacles."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CIRCLE_SEGMENTS = 96  # an outline's segments: a radius of 400 px still looks round


@dataclass(frozen=True)
class Family:
    """One kind of spring, as the point that owns it sees it: the other end is (dr, dc)
    away, ``bit`` is its bit in ``Simulation.broken_springs``, and its rest length is
    ``rest_factor`` x rest_length."""

    name: str
    dr: int
    dc: int
    bit: int
    kind: str  # "structural", "shear" or "bend"
    rest_factor: float

    def neighbour(self, cols: int) -> int:
        """How far the other end is in the flat (row-major) index: always > 0."""
        return self.dr * cols + self.dc


#: Every spring a point owns (docs/step-contract.md, "Extended step"), in drawing
#: order: bend springs under shear springs under the structural ones, so a relaxed
#: cloth shows its structure and a fold shows the bend springs' chords.
FAMILIES = (
    Family("two right", 0, 2, 16, "bend", 2.0),
    Family("two down", 2, 0, 32, "bend", 2.0),
    Family("down-right", 1, 1, 4, "shear", math.sqrt(2.0)),
    Family("down-left", 1, -1, 8, "shear", math.sqrt(2.0)),
    Family("right", 0, 1, 1, "structural", 1.0),
    Family("down", 1, 0, 2, "structural", 1.0),
)
FAMILY = {f.name: f for f in FAMILIES}


def family_indices(
    rows: int,
    cols: int,
    family: Family,
    row_stride: int = 1,
    col_stride: int = 1,
    broken: np.ndarray | None = None,
) -> np.ndarray:
    """The static GL_LINES index list (uint32) of one family's springs, (q, p) per
    spring with p its owner (see spring_indices).

    Springs along rows (right, two right) are listed for every row_stride-th row,
    those along columns (down, two down) for every col_stride-th column (the last row
    and column always); shear springs ignore the strides. With ``broken`` (uint8
    (rows, cols), Simulation.broken_springs), the springs whose bit is set are left out.
    """
    r0, r1 = 0, rows - max(family.dr, 0)
    c0, c1 = max(-family.dc, 0), cols - max(family.dc, 0)
    if r1 <= r0 or c1 <= c0:
        return np.zeros(0, np.uint32)
    owner_rows = np.arange(r0, r1)
    owner_cols = np.arange(c0, c1)
    if family.kind != "shear":
        if family.dr == 0:
            owner_rows = np.intersect1d(owner_rows, np.r_[0:rows:row_stride, rows - 1])
        else:
            owner_cols = np.intersect1d(owner_cols, np.r_[0:cols:col_stride, cols - 1])
    owners = (owner_rows[:, None] * cols + owner_cols[None, :]).astype(np.uint32)
    if broken is not None:
        intact = (broken[np.ix_(owner_rows, owner_cols)] & family.bit) == 0
        owners = owners[intact]
    owners = owners.ravel()
    return np.stack([owners + np.uint32(family.neighbour(cols)), owners], axis=1).ravel()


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
    return (
        family_indices(rows, cols, FAMILY["right"], row_stride, col_stride),
        family_indices(rows, cols, FAMILY["down"], row_stride, col_stride),
    )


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


def circle_outline(
    x: float, y: float, radius: float, segments: int = CIRCLE_SEGMENTS
) -> np.ndarray:
    """float32 (segments, 2) points around a circle, for a GL_LINE_LOOP."""
    a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    return np.stack([x + radius * np.cos(a), y + radius * np.sin(a)], axis=1).astype(np.float32)
