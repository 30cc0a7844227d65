"""examples/cloth_in_a_notebook.ipynb runs top to bottom in a fresh kernel (nbclient)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "examples" / "cloth_in_a_notebook.ipynb"


def test_example_notebook_runs_top_to_bottom(tmp_path, monkeypatch):
    pytest.importorskip("anywidget", reason="anywidget not installed (softbody[notebook])")
    nbclient = pytest.importorskip("nbclient", reason="nbclient not installed (softbody[dev])")
    nbformat = pytest.importorskip("nbformat")
    path = os.pathsep.join(p for p in (str(REPO / "python"), os.environ.get("PYTHONPATH")) if p)
    monkeypatch.setenv("PYTHONPATH", path)  # the kernel imports this checkout's softbody
    nb = nbformat.read(EXAMPLE, as_version=4)
    nbclient.NotebookClient(
        nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()  # raises CellExecutionError, naming the cell, if any cell fails
    assert (tmp_path / "demo.html").stat().st_size > 10_000
    printed = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
    assert "paused: True" in printed and "wrote demo.html" in printed
    widget = [
        o
        for o in nb.cells[1].outputs
        if "application/vnd.jupyter.widget-view+json" in o.get("data", {})
    ]
    assert widget, "the widget cell shows no widget"
