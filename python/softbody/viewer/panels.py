"""The lab bench's panels (pyqtgraph): live plots of the energies, the largest strain and
the sag over simulated time, a histogram of the springs' strains, and the parameter
panel. They read a History and a Controller; the cloth itself stays in its GL window.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pyqtgraph as pg
from pyqtgraph.parametertree import Parameter, ParameterTree
from PySide6 import QtWidgets

from . import measures, parameter_changes
from .controller import Controller
from .history import History

HISTOGRAM_BINS = 40
CURVES = (  # history column, plot, legend, colour
    ("kinetic", "energy", "kinetic", (255, 170, 60)),
    ("spring", "energy", "spring", (90, 200, 255)),
    ("gravitational", "energy", "gravitational", (170, 255, 120)),
    ("largest_strain", "strain", "largest strain", (255, 90, 70)),
    ("sag", "sag", "sag", (220, 220, 220)),
)


class PlotsPanel(QtWidgets.QWidget):
    """Energies, largest strain and sag against simulated time (scrolling over the
    History's span), the strain histogram, and pause / CSV / PNG buttons."""

    def __init__(
        self, history: History, output_dir: str | Path = ".", *, buttons: bool = True
    ) -> None:
        super().__init__()
        self.history = history
        self.output_dir = Path(output_dir)
        self.last_saved: Path | None = None
        self.graphs = pg.GraphicsLayoutWidget()
        self.plots = {
            "energy": self.graphs.addPlot(row=0, col=0, title="energy (J)"),
            "strain": self.graphs.addPlot(row=1, col=0, title="largest strain"),
            "sag": self.graphs.addPlot(row=2, col=0, title="sag below y = 0 (m)"),
            "histogram": self.graphs.addPlot(row=3, col=0, title="springs by strain"),
        }
        self.plots["energy"].addLegend(offset=(-5, 5))  # top right, clear of the axis
        self.graphs.ci.layout.setRowStretchFactor(0, 2)  # room for three curves and a legend
        for name in ("strain", "sag"):
            self.plots[name].setXLink(self.plots["energy"])
        self.plots["sag"].setLabel("bottom", "simulated time", "s")
        self.plots["histogram"].setLabel("bottom", "strain")
        self.curves = {
            column: self.plots[plot].plot(name=label, pen=pg.mkPen(colour, width=2))
            for column, plot, label, colour in CURVES
        }
        self.histogram = self.plots["histogram"].plot(
            stepMode="center", fillLevel=0, brush=(255, 120, 80, 120), pen=(255, 120, 80)
        )
        self.pause_button = QtWidgets.QPushButton("pause plots")
        self.pause_button.setCheckable(True)
        self.pause_button.toggled.connect(self._pause)
        csv_button = QtWidgets.QPushButton("save CSV")
        csv_button.clicked.connect(self.save_csv)
        png_button = QtWidgets.QPushButton("save PNG")
        png_button.clicked.connect(self.save_png)
        row = QtWidgets.QHBoxLayout()
        for b in (self.pause_button, csv_button, png_button):
            row.addWidget(b)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        if buttons:  # a video's plots (video_panels.py) have none
            layout.addLayout(row)
        layout.addWidget(self.graphs)

    def _pause(self, on: bool) -> None:
        self.history.paused = on
        self.pause_button.setText("resume plots" if on else "pause plots")

    def refresh(self, strains: np.ndarray | None = None) -> None:
        """Draw the History as it is, and the histogram of ``strains`` where given."""
        t = self.history.column("t")
        for column, curve in self.curves.items():
            curve.setData(t, self.history.column(column))
        if strains is not None and len(strains):
            counts, edges = np.histogram(strains, bins=HISTOGRAM_BINS)
            self.histogram.setData(edges, counts)

    def _path(self, suffix: str) -> Path:
        return self.output_dir / f"softbody-plots-{time.strftime('%Y%m%d-%H%M%S')}{suffix}"

    def save_csv(self, path: str | Path | None = None) -> Path:
        self.last_saved = self.history.write_csv(path or self._path(".csv"))
        return self.last_saved

    def save_png(self, path: str | Path | None = None) -> Path:
        path = Path(path or self._path(".png"))
        path.parent.mkdir(parents=True, exist_ok=True)
        if not self.graphs.grab().save(str(path)):
            raise OSError(f"could not write {path}")
        self.last_saved = path
        return path


class ParameterPanel(QtWidgets.QWidget):
    """A parametertree of parameter_changes.ENTRIES: a change applies at once to the
    running cloth; a refused one springs back, the reason shown below the tree."""

    def __init__(self, controller: Controller) -> None:
        super().__init__()
        self.controller = controller
        values = parameter_changes.current(controller)
        children = []
        for e in parameter_changes.ENTRIES:
            child = {"name": e.name, "title": e.title, "type": e.kind, "value": values[e.name]}
            if e.kind == "list":
                child["limits"] = list(e.limits)
            elif e.kind == "float":
                child["limits"] = e.limits
                child["dec"] = True  # steps scale with the value
                child["step"] = 0.1
            if e.tip:
                child["tip"] = e.tip
            children.append(child)
        self.params = Parameter.create(name="parameters", type="group", children=children)
        self.params.sigTreeStateChanged.connect(self._changed)
        self.tree = ParameterTree(showHeader=False)
        self.tree.setParameters(self.params, showTop=False)
        self.status = QtWidgets.QLabel("")
        self.status.setWordWrap(True)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.tree)
        layout.addWidget(self.status)
        self._syncing = False

    def set_value(self, name: str, value) -> None:
        """What a user's edit does (tests call this)."""
        self.params.child(name).setValue(value)

    def value(self, name: str):
        return self.params.child(name).value()

    def _changed(self, _root, changes) -> None:
        if self._syncing:
            return
        for param, change, data in changes:
            if change != "value":
                continue
            ok = parameter_changes.apply(self.controller, param.name(), data)
            self.status.setText(self.controller.message if not ok else "")
        self.sync()

    def sync(self) -> None:
        """Show the running simulation's values (keys change them too; a refused
        change springs back)."""
        self._syncing = True
        try:
            for name, value in parameter_changes.current(self.controller).items():
                child = self.params.child(name)
                if child.value() != value:
                    child.setValue(value)
        finally:
            self._syncing = False


def spring_strains(controller: Controller) -> np.ndarray:
    """Every intact spring's strain now, for the histogram."""
    sim = controller.sim
    return measures.strains(sim.positions, sim.config, sim.broken_springs)
