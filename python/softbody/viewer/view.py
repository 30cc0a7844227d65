"""A pyqtgraph GLViewWidget with a 2D orthographic camera looking straight down on z = 0.

The world rectangle shown is a centre and a half-height in world units; its width
follows the widget's aspect, so x and y always share one scale (the grid keeps its
shape). Screen and world coordinates convert exactly both ways, in logical pixels
with the origin at the widget's top-left, as Qt's mouse events report them.
"""

from __future__ import annotations

import pyqtgraph.opengl as gl
from OpenGL import GL
from PySide6 import QtGui

ZOOM_PER_WHEEL_STEP = 1.15  # one wheel notch (120 units of angleDelta)
# draw in painter's order on a flat scene: no depth test, plain blending for markers
FLAT_GL_OPTIONS = {
    GL.GL_DEPTH_TEST: False,
    GL.GL_BLEND: True,
    GL.GL_CULL_FACE: False,
    "glBlendFuncSeparate": (
        GL.GL_SRC_ALPHA,
        GL.GL_ONE_MINUS_SRC_ALPHA,
        GL.GL_ONE,
        GL.GL_ONE_MINUS_SRC_ALPHA,
    ),
}


class OrthoView(gl.GLViewWidget):
    """Top-down orthographic view of the xy-plane."""

    def __init__(self, parent=None) -> None:
        super().__init__(parent)
        self.center = (0.0, 0.0)
        self.half_height = 1.0
        self.inset_top_px = 0  # rows of pixels at the top that fit() leaves free

    # --- the camera (overrides of GLViewWidget) ----------------------------------
    def projectionMatrix(self, region, viewport):  # noqa: N802 - pyqtgraph's name
        x0, y0, w, h = viewport
        left, right, bottom, top = self.world_rect(w, h)
        sx = (right - left) / w
        sy = (top - bottom) / h
        m = QtGui.QMatrix4x4()
        m.ortho(
            left + (region[0] - x0) * sx,
            left + (region[0] + region[2] - x0) * sx,
            bottom + (region[1] - y0) * sy,
            bottom + (region[1] + region[3] - y0) * sy,
            -1.0,
            1.0,
        )
        return m

    def viewMatrix(self):  # noqa: N802 - pyqtgraph's name
        return QtGui.QMatrix4x4()  # world xy is view xy; the projection does the rest

    # --- world <-> screen --------------------------------------------------------
    def world_rect(self, w: float | None = None, h: float | None = None):
        """(left, right, bottom, top) in world units for a w x h viewport."""
        w = self.width() if w is None else w
        h = self.height() if h is None else h
        hh = self.half_height
        hw = hh * max(w, 1) / max(h, 1)
        cx, cy = self.center
        return cx - hw, cx + hw, cy - hh, cy + hh

    def world_per_pixel(self) -> float:
        return 2.0 * self.half_height / max(self.height(), 1)

    def screen_to_world(self, px: float, py: float) -> tuple[float, float]:
        s = self.world_per_pixel()
        cx, cy = self.center
        return cx + (px - self.width() / 2.0) * s, cy - (py - self.height() / 2.0) * s

    def world_to_screen(self, x: float, y: float) -> tuple[float, float]:
        s = self.world_per_pixel()
        cx, cy = self.center
        return self.width() / 2.0 + (x - cx) / s, self.height() / 2.0 - (y - cy) / s

    # --- framing -----------------------------------------------------------------
    def fit(self, xmin: float, xmax: float, ymin: float, ymax: float, margin: float = 0.08) -> None:
        """Show the rectangle whole, with a margin (fraction of its size), centred in the
        part of the widget below ``inset_top_px`` (kept free for the readout)."""
        w, h = max(self.width(), 1), max(self.height(), 1)
        inset = min(self.inset_top_px, h // 3)
        span_x = max(xmax - xmin, 1e-6)
        span_y = max(ymax - ymin, 1e-6)
        per_px = max(span_y / (h - inset), span_x / w) * (1.0 + 2.0 * margin)
        self.half_height = 0.5 * per_px * h
        self.center = (0.5 * (xmin + xmax), 0.5 * (ymin + ymax) + 0.5 * inset * per_px)
        self.update()

    def contains(self, xmin: float, xmax: float, ymin: float, ymax: float) -> bool:
        """Whether the rectangle is visible whole (below the top inset)."""
        left, right, bottom, top = self.world_rect()
        top -= min(self.inset_top_px, self.height() // 3) * self.world_per_pixel()
        return left <= xmin and xmax <= right and bottom <= ymin and ymax <= top

    def grow_to(self, xmin: float, xmax: float, ymin: float, ymax: float, margin: float = 0.08):
        """Zoom out just enough that the rectangle (plus margin) joins what is shown."""
        left, right, bottom, top = self.world_rect()
        top -= min(self.inset_top_px, self.height() // 3) * self.world_per_pixel()
        mx = margin * (xmax - xmin)
        my = margin * (ymax - ymin)
        self.fit(
            min(left, xmin - mx),
            max(right, xmax + mx),
            min(bottom, ymin - my),
            max(top, ymax + my),
            margin=0.0,
        )

    def zoom_at(self, px: float, py: float, factor: float) -> None:
        """Scale the view by factor (>1 zooms out) keeping the world point under (px, py)."""
        wx, wy = self.screen_to_world(px, py)
        cx, cy = self.center
        self.center = (wx + (cx - wx) * factor, wy + (cy - wy) * factor)
        self.half_height *= factor
        self.update()

    def pan_pixels(self, dx: float, dy: float) -> None:
        """Move the scene with the mouse by (dx, dy) logical pixels."""
        s = self.world_per_pixel()
        cx, cy = self.center
        self.center = (cx - dx * s, cy + dy * s)
        self.update()
