"""How long `softbody view` shows nothing at the start: wall seconds from view()'s call
to the window being shown, and from show() to the first frame swapped (the time a
shown window would stay black), REPEATS fresh processes per case.

Usage: xvfb-run -a -s "-screen 0 1600x1024x24" python scripts/first_frame.py [SIDE ...]
(default 32 128). Prints one line per run and a Markdown table.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

REPEATS = int(os.environ.get("REPEATS", 3))

CHILD = r"""
import json, sys, time
t_start = time.perf_counter()
from PySide6 import QtCore, QtWidgets
from softbody import Config
from softbody.viewer import app
side, panels = int(sys.argv[1]), sys.argv[2] == "1"
marks = {}
show = QtWidgets.QWidget.show
def timed_show(self):
    marks.setdefault("shown", time.perf_counter())
    show(self)
QtWidgets.QWidget.show = timed_show
from softbody.viewer import window
start = window.ViewerWindow.start
def timed_start(self):
    marks.setdefault("shown", time.perf_counter())  # the window alone (--no-panels)
    self.frame_drawn.connect(lambda: marks.setdefault("first", time.perf_counter()))
    self.frame_drawn.connect(lambda: QtCore.QTimer.singleShot(0, QtWidgets.QApplication.closeAllWindows))
    start(self)
window.ViewerWindow.start = timed_start
t_view = time.perf_counter()
app.view(Config(rows=side, cols=side), panels=panels)
print(json.dumps({"imports": t_view - t_start, "to_show": marks["shown"] - t_view,
                  "black": marks["first"] - marks["shown"]}))
"""


def run(side: int, panels: bool) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(side), "1" if panels else "0"],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(sides: list[int]) -> None:
    rows = []
    for side in sides:
        for panels in (True, False):
            runs = [run(side, panels) for _ in range(REPEATS)]
            for r in runs:
                print(side, "panels" if panels else "no panels", json.dumps(r), flush=True)
            cells = []
            for key in ("imports", "to_show", "black"):
                values = [r[key] for r in runs]
                cells.append(", ".join(f"{v:.2f}" for v in values))
                cells.append(f"{statistics.median(values):.2f}")
            rows.append(
                f"| {side}² | {'shown' if panels else 'none'} | " + " | ".join(cells) + " |"
            )
    print(
        "| grid | panels | imports, runs (s) | median | view() to shown | median "
        "| shown to first frame | median |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows))


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [32, 128])
