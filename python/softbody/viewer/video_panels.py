"""The lab bench's plots in a video (`softbody record --panels`): the PlotsPanel drawn
offscreen beside each frame of the cloth, sampled once a video frame.

The panel is a widget that is never put on screen (WA_DontShowOnScreen) but is laid
out and painted like a shown one; grab() paints it into an image per frame.
"""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui

from .colours import BACKGROUND
from .history import History
from .options import PANEL_WIDTH
from .panels import PlotsPanel, spring_strains


class VideoPanels:
    """Draws a source's History as plots, PANEL_WIDTH x ``height`` pixels."""

    def __init__(self, source, height: int) -> None:
        self.source = source  # a Controller or ReplayController: its .sim is sampled
        self.history = History()
        self.panel = PlotsPanel(self.history, buttons=False)
        self.panel.graphs.setBackground(tuple(round(255 * c) for c in BACKGROUND[:3]))
        self.panel.setAttribute(QtCore.Qt.WidgetAttribute.WA_DontShowOnScreen)
        self.panel.resize(PANEL_WIDTH, height)
        self.panel.show()  # laid out and painted, never on the screen
        self.width, self.height = PANEL_WIDTH, height

    def render(self) -> np.ndarray:
        """This frame's plots as uint8 (height, PANEL_WIDTH, 3)."""
        self.history.sample(self.source.sim)
        self.panel.refresh(spring_strains(self.source))
        image = self.panel.grab().toImage().convertToFormat(QtGui.QImage.Format.Format_RGB888)
        if (image.width(), image.height()) != (PANEL_WIDTH, self.height):  # a HiDPI screen
            image = image.scaled(PANEL_WIDTH, self.height)
        w, h = image.width(), image.height()
        rows = np.frombuffer(image.constBits(), np.uint8).reshape(h, image.bytesPerLine())
        return rows[:, : 3 * w].reshape(h, w, 3)

    def beside(self, cloth: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The cloth's frame with the plots to its right (``out``: reused)."""
        h, w = cloth.shape[:2]
        if out is None or out.shape != (h, w + PANEL_WIDTH, 3):
            out = np.empty((h, w + PANEL_WIDTH, 3), np.uint8)
        out[:, :w] = cloth
        out[:, w:] = self.render()
        return out

    def close(self) -> None:
        # delete the widget now: one left to Python's exit outlives the QApplication,
        # and pyqtgraph's items then crash the process as it ends
        self.panel.close()
        self.panel.deleteLater()
        QtCore.QCoreApplication.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)
        self.panel = None
