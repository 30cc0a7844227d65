"""A 2D orthographic camera looking straight down on the cloth's plane (no Qt, no GL).

What is shown is a centre and a half-height in world units; the width follows the
viewport's aspect, so x and y share one scale and the grid keeps its shape. Screen
coordinates are logical pixels from the viewport's top-left, as Qt's mouse events
report them.
"""

from __future__ import annotations

import numpy as np

ZOOM_PER_WHEEL_STEP = 1.15  # one wheel notch (120 units of angleDelta)
FIT_MARGIN = 0.06  # fit() leaves this fraction of the cloth's size free on each side
# Auto-fit grows the view only once the cloth comes this close (fraction of the view)
# to an edge, and then by FIT_MARGIN: the bottom of a slowly sagging cloth keeps a gap
# instead of resting on the edge.
GROW_TRIGGER = 0.02

Bounds = tuple[float, float, float, float]  # xmin, xmax, ymin, ymax


class Camera:
    """World <-> screen for a ``width`` x ``height`` viewport (logical pixels)."""

    def __init__(self, width: int = 1, height: int = 1) -> None:
        self.width, self.height = max(int(width), 1), max(int(height), 1)
        self.center = (0.0, 0.0)
        self.half_height = 1.0
        self.inset_top_px = 0  # rows at the top kept free for the readout
        self._matrix = np.zeros((4, 4), np.float32)

    def resize(self, width: int, height: int) -> None:
        self.width, self.height = max(int(width), 1), max(int(height), 1)

    # --- the projection ------------------------------------------------------------
    def world_rect(self) -> Bounds:
        """(left, right, bottom, top) in world units."""
        hh = self.half_height
        hw = hh * self.width / self.height
        cx, cy = self.center
        return cx - hw, cx + hw, cy - hh, cy + hh

    def matrix(self) -> np.ndarray:
        """The orthographic world -> clip matrix, column-major float32 (for GL)."""
        left, right, bottom, top = self.world_rect()
        m = self._matrix
        m[:] = 0.0
        m[0, 0] = 2.0 / (right - left)
        m[1, 1] = 2.0 / (top - bottom)
        m[2, 2] = -1.0
        m[3, 0] = -(right + left) / (right - left)
        m[3, 1] = -(top + bottom) / (top - bottom)
        m[3, 3] = 1.0
        return m

    def world_per_pixel(self) -> float:
        return 2.0 * self.half_height / self.height

    def screen_to_world(self, px: float, py: float) -> tuple[float, float]:
        s = self.world_per_pixel()
        cx, cy = self.center
        return cx + (px - self.width / 2.0) * s, cy - (py - self.height / 2.0) * s

    def world_to_screen(self, x: float, y: float) -> tuple[float, float]:
        s = self.world_per_pixel()
        cx, cy = self.center
        return self.width / 2.0 + (x - cx) / s, self.height / 2.0 - (y - cy) / s

    # --- framing -------------------------------------------------------------------
    def _free_rect(self) -> Bounds:
        """The world rectangle below the readout inset."""
        left, right, bottom, top = self.world_rect()
        return left, right, bottom, top - self._inset() * self.world_per_pixel()

    def _inset(self) -> int:
        return min(self.inset_top_px, self.height // 3)

    def fit(self, b: Bounds, margin: float = FIT_MARGIN) -> None:
        """Show the rectangle whole with a margin (fraction of its size), centred in
        the part of the viewport below the inset."""
        xmin, xmax, ymin, ymax = b
        w, h = self.width, self.height
        inset = self._inset()
        span_x = max(xmax - xmin, 1e-6)
        span_y = max(ymax - ymin, 1e-6)
        per_px = max(span_y / (h - inset), span_x / w) * (1.0 + 2.0 * margin)
        self.half_height = 0.5 * per_px * h
        self.center = (0.5 * (xmin + xmax), 0.5 * (ymin + ymax) + 0.5 * inset * per_px)

    def contains(self, b: Bounds, margin: float = 0.0) -> bool:
        """Whether the rectangle lies whole inside the free view, ``margin`` (fraction of
        the view) away from its edges."""
        left, right, bottom, top = self._free_rect()
        mx, my = margin * (right - left), margin * (top - bottom)
        xmin, xmax, ymin, ymax = b
        return left + mx <= xmin and xmax <= right - mx and bottom + my <= ymin and ymax <= top - my

    def overlaps(self, b: Bounds) -> bool:
        """Whether any of the rectangle is in view."""
        left, right, bottom, top = self.world_rect()
        xmin, xmax, ymin, ymax = b
        return xmin <= right and xmax >= left and ymin <= top and ymax >= bottom

    def follow(self, b: Bounds) -> bool:
        """Zoom out just enough to keep the rectangle in view (never zooms in); True if
        the view changed."""
        if self.contains(b, GROW_TRIGGER):
            return False
        left, right, bottom, top = self._free_rect()
        mx = FIT_MARGIN * (b[1] - b[0])
        my = FIT_MARGIN * (b[3] - b[2])
        self.fit(
            (
                min(left, b[0] - mx),
                max(right, b[1] + mx),
                min(bottom, b[2] - my),
                max(top, b[3] + my),
            ),
            margin=0.0,
        )
        return True

    def track(self, b: Bounds) -> bool:
        """Keep a moving rectangle in view by sliding the view with it (a cloth falling
        free stays the size it was); zoom out only where it no longer fits. True if the
        view changed."""
        if self.contains(b, GROW_TRIGGER):
            return False
        left, right, bottom, top = self._free_rect()
        mx, my = GROW_TRIGGER * (right - left), GROW_TRIGGER * (top - bottom)
        if b[1] - b[0] > right - left - 2 * mx or b[3] - b[2] > top - bottom - 2 * my:
            return self.follow(b)
        dx = min(0.0, b[0] - (left + mx)) + max(0.0, b[1] - (right - mx))
        dy = min(0.0, b[2] - (bottom + my)) + max(0.0, b[3] - (top - my))
        cx, cy = self.center
        self.center = (cx + dx, cy + dy)
        return True

    def zoom_at(self, px: float, py: float, factor: float) -> None:
        """Scale the view by factor (>1 zooms out) keeping the world point under (px, py)."""
        wx, wy = self.screen_to_world(px, py)
        cx, cy = self.center
        self.center = (wx + (cx - wx) * factor, wy + (cy - wy) * factor)
        self.half_height *= factor

    def pan_pixels(self, dx: float, dy: float) -> None:
        """Move the scene with the mouse by (dx, dy) logical pixels."""
        s = self.world_per_pixel()
        cx, cy = self.center
        self.center = (cx - dx * s, cy + dy * s)
