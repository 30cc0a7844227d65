"""The lab bench: the cloth's GL window embedded in a main window, with the pyqtgraph
panels (plots, histogram, parameters) in a dock beside it that E shows and hides.

The cloth keeps drawing straight into its own QOpenGLWindow (a window container holds
it); the panels sample the simulation a few times a second of wall time, not every
frame, so the cloth's frame rate stays where it was.
"""

from __future__ import annotations

import time
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from .history import History
from .options import PANEL_WIDTH
from .panels import ParameterPanel, PlotsPanel, spring_strains
from .window import ViewerWindow

PANEL_REFRESH_S = 0.25  # the plots sample and redraw this often (wall clock): pyqtgraph
# redrawing four plots and their axes costs about 15 ms on a software rasteriser
DOCK_WIDTH = PANEL_WIDTH  # pixels the panels add beside the cloth


class LabBench(QtWidgets.QMainWindow):
    """A ViewerWindow beside its panels (``panels``: shown at the start)."""

    def __init__(
        self, window: ViewerWindow, *, panels: bool = True, output_dir: str | Path = "."
    ) -> None:
        super().__init__()
        self.setWindowTitle("softbody lab bench")
        self.cloth_window = window
        self.controller = window.controller
        self.container = QtWidgets.QWidget.createWindowContainer(window, self)
        self.container.setFocusPolicy(QtCore.Qt.FocusPolicy.StrongFocus)
        self.setCentralWidget(self.container)
        self.history = History()
        self.plots = PlotsPanel(self.history, output_dir)
        self.parameters = ParameterPanel(self.controller)
        split = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
        split.addWidget(self.plots)
        split.addWidget(self.parameters)
        split.setSizes([600, 400])
        self.dock = QtWidgets.QDockWidget("lab bench (E hides it)", self)
        self.dock.setWidget(split)
        self.dock.setFeatures(QtWidgets.QDockWidget.DockWidgetFeature.NoDockWidgetFeatures)
        self.addDockWidget(QtCore.Qt.DockWidgetArea.RightDockWidgetArea, self.dock)
        self.dock.setVisible(panels)
        self._refreshed_at = -1e9
        window.on_toggle_panels = self.toggle_panels
        window.frame_drawn.connect(self._on_frame)

    @property
    def panels_shown(self) -> bool:
        return not self.dock.isHidden()

    def resize_cloth(self, width: int, height: int) -> None:
        """Size the window so the cloth gets width x height, the panels beside it."""
        self.resize(width + (DOCK_WIDTH if self.panels_shown else 0), height)
        self.resizeDocks([self.dock], [DOCK_WIDTH], QtCore.Qt.Orientation.Horizontal)

    def toggle_panels(self) -> None:
        shown = not self.panels_shown
        self.dock.setVisible(shown)
        self.controller.notify("lab bench panels shown" if shown else "panels hidden (E: back)")

    def refresh(self) -> None:
        """Take a sample of the simulation and draw the panels now (the frame loop does
        this every PANEL_REFRESH_S; tests call it)."""
        self.history.sample(self.controller.sim)
        self.plots.refresh(None if self.history.paused else spring_strains(self.controller))
        self.parameters.sync()
        self._refreshed_at = time.perf_counter()

    def _on_frame(self) -> None:
        if self.panels_shown and time.perf_counter() - self._refreshed_at >= PANEL_REFRESH_S:
            self.refresh()

    def closeEvent(self, ev) -> None:  # noqa: N802 - Qt's name
        self.cloth_window.close()
        super().closeEvent(ev)
