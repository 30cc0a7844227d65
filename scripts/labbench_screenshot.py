"""The lab bench's screenshot for the docs (docs/img/labbench.png) and the README's
viewer screenshot (docs/img/viewer.png): a 40x40 cloth hangs from its corners until it
settles, then the mouse pulls its bottom-left corner out. Run under a display or
``xvfb-run -a -s "-screen 0 1600x1024x24" python scripts/labbench_screenshot.py``.

The cloth's GL window is read back from its own framebuffer and the panels are grabbed
as widgets (a window container's native GL child does not show in a widget grab), then
the two are put side by side.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from softbody import Config, Simulation
from softbody.viewer import environment
from softbody.viewer.controller import Controller
from softbody.viewer.labbench import LabBench
from softbody.viewer.window import ViewerWindow

OUT = Path(__file__).resolve().parent.parent / "docs" / "img"
CLOTH_SIZE = (960, 720)


def main() -> int:
    from PySide6 import QtGui, QtWidgets

    app = environment.application()
    info = environment.check_opengl()
    ctl = Controller(Simulation(Config(rows=40, cols=40), backend="cpu"), substeps=10)
    ctl.measure_speed()
    win = ViewerWindow(ctl, gl_renderer=info.renderer, max_fps=None)
    bench = LabBench(win, panels=True)
    bench.resize_cloth(*CLOTH_SIZE)
    bench.show()
    for _ in range(50):
        app.processEvents()
    for frame in range(220):  # 22 s: falls, settles; the corner pulled from 14 s
        if frame == 140:
            p = ctl.sim.positions[39, 0]
            ctl.grab_point(39, 0, target=(float(p[0]) - 15.0, float(p[1]) + 8.0))
        win.advance_frame()
        if frame % 5 == 0:
            bench.refresh()
        app.processEvents()
    bench.refresh()
    win.sync_scene()
    app.processEvents()
    cloth = win.grab_frame()
    OUT.mkdir(parents=True, exist_ok=True)
    import imageio.v3 as iio

    iio.imwrite(OUT / "viewer.png", cloth)
    panels = bench.dock.grab().toImage().convertToFormat(QtGui.QImage.Format.Format_RGB888)
    h = max(cloth.shape[0], panels.height())
    side = np.zeros((h, cloth.shape[1] + panels.width(), 3), np.uint8)
    side[: cloth.shape[0], : cloth.shape[1]] = cloth
    ptr = panels.constBits()
    stride = panels.bytesPerLine()
    rows = np.frombuffer(ptr, np.uint8, panels.height() * stride).reshape(panels.height(), stride)
    side[: panels.height(), cloth.shape[1] :] = rows[:, : panels.width() * 3].reshape(
        panels.height(), panels.width(), 3
    )
    iio.imwrite(OUT / "labbench.png", side)
    print(f"wrote {OUT / 'viewer.png'} and {OUT / 'labbench.png'}")
    bench.close()
    QtWidgets.QApplication.processEvents()
    return 0


if __name__ == "__main__":
    sys.exit(main())
