"""The GL items of the cloth, made once and updated with setData every frame."""

from __future__ import annotations

import numpy as np
import pyqtgraph.opengl as gl

from .controller import Grab
from .geometry import SpringGeometry
from .springs_item import SpringLinesItem
from .view import FLAT_GL_OPTIONS

PIN_COLOUR = (1.0, 0.80, 0.15, 1.0)
GRAB_COLOUR = (0.30, 1.0, 0.45, 1.0)
PIN_SIZE_PX = 7.0
GRAB_SIZE_PX = 9.0


class ClothScene:
    """All springs in one line item (one GL_LINES draw), plus pin and grab markers."""

    def __init__(self, view: gl.GLViewWidget, rows: int, cols: int, rest_length: float) -> None:
        self.geometry = SpringGeometry(rows, cols, rest_length)
        self.springs = SpringLinesItem()
        self.pins = gl.GLScatterPlotItem(
            pos=np.zeros((1, 3), np.float32),
            color=PIN_COLOUR,
            size=PIN_SIZE_PX,
            pxMode=True,
            glOptions=FLAT_GL_OPTIONS,
        )
        self.grab_line = gl.GLLinePlotItem(
            pos=np.zeros((2, 3), np.float32),
            color=GRAB_COLOUR,
            width=1.0,
            mode="lines",
            glOptions=FLAT_GL_OPTIONS,
        )
        self.grab_target = gl.GLScatterPlotItem(
            pos=np.zeros((1, 3), np.float32),
            color=GRAB_COLOUR,
            size=GRAB_SIZE_PX,
            pxMode=True,
            glOptions=FLAT_GL_OPTIONS,
        )
        for depth, item in enumerate((self.springs, self.grab_line, self.pins, self.grab_target)):
            item.setDepthValue(depth)
            view.addItem(item)
        self._grab_vertices = np.zeros((2, 3), np.float32)
        self._target_vertex = np.zeros((1, 3), np.float32)

    def sync(
        self, positions: np.ndarray, pinned: np.ndarray, grab: Grab | None, colour_by_strain: bool
    ) -> None:
        """Push one frame's state into the items (no allocation of GL items)."""
        vertices = self.geometry.update(positions)
        strain = self.geometry.update_strain() if colour_by_strain else None
        self.springs.setData(pos=vertices, strain=strain, colour_by_strain=colour_by_strain)

        pinned_xy = positions[pinned]
        self.pins.setVisible(len(pinned_xy) > 0)
        if len(pinned_xy):
            pts = np.zeros((len(pinned_xy), 3), np.float32)
            pts[:, :2] = pinned_xy
            self.pins.setData(pos=pts)

        held = grab is not None
        self.grab_line.setVisible(held)
        self.grab_target.setVisible(held)
        if held:
            self._grab_vertices[0, :2] = positions[grab.row, grab.col]
            self._grab_vertices[1, :2] = grab.target
            self._target_vertex[0, :2] = grab.target
            self.grab_line.setData(pos=self._grab_vertices)
            self.grab_target.setData(pos=self._target_vertex)
