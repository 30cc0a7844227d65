"""The interactive window: owns the GL items, a frame timer, keys, mouse and readout."""

from __future__ import annotations

import time
from pathlib import Path

from PySide6 import QtCore, QtGui

from .. import grid
from .controller import Controller
from .geometry import BACKGROUND, bounds
from .readout import RateMeter, help_lines, readout_lines
from .recorder import VideoWriter, qimage_to_rgb
from .scene import ClothScene
from .view import ZOOM_PER_WHEEL_STEP, OrthoView

Qt = QtCore.Qt
PICK_RADIUS_PX = 18.0  # a press this close (in pixels) to a point grabs or pins it
INTERACTIVE_RECORD_FPS = 30.0
FONT_POINT_SIZE = 10
READOUT_INSET_PX = 96  # fit() keeps the cloth below the readout box
READOUT_REFRESH_S = 0.1  # the readout's rates and clock are redrawn 10 times a second


class ViewerWindow(OrthoView):
    """Draws a Controller's simulation and forwards the user's input to it.

    Frames are paced by the display: the timer runs a frame of physics, updates the
    items and asks for a repaint, then waits until that frame has been painted.
    """

    frame_drawn = QtCore.Signal()

    def __init__(
        self,
        controller: Controller,
        *,
        output_dir: str | Path = ".",
        gl_renderer: str = "",
        record_fps: float = INTERACTIVE_RECORD_FPS,
    ) -> None:
        super().__init__()
        self.controller = controller
        self.output_dir = Path(output_dir)
        self.gl_renderer = gl_renderer
        self.record_fps = record_fps
        self.setWindowTitle("softbody")
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setBackgroundColor(tuple(int(255 * c) for c in BACKGROUND))
        sim = controller.sim
        self.scene = ClothScene(self, *sim.shape, sim.config.rest_length)
        self.auto_fit = True
        self.inset_top_px = READOUT_INSET_PX
        self.frames_drawn = 0
        self.fps_meter = RateMeter()
        self.steps_meter = RateMeter()
        self.timings = {"physics": 0.0, "scene": 0.0, "paint": 0.0}
        self.recorder: VideoWriter | None = None
        self.video_fps: float | None = None  # set when rendering a video offscreen
        self.last_saved: Path | None = None
        self._awaiting_paint = False
        self._drag: str | None = None  # "grab", "pan" or None
        self._last_mouse = (0.0, 0.0)
        self._font = QtGui.QFont("monospace", FONT_POINT_SIZE)
        self._font.setStyleHint(QtGui.QFont.StyleHint.TypeWriter)
        self._timer = QtCore.QTimer(self)
        self._timer.setInterval(0)
        self._timer.timeout.connect(self._on_timer)
        self._positions = sim.positions
        self._framed = False
        self.readout_interval_s = READOUT_REFRESH_S  # 0: refresh every frame (recording)
        self._readout_lines: list[str] = []
        self._readout_time = -1e9
        self._readout_dirty = True
        self._text_cache: dict[tuple, QtGui.QImage] = {}
        self.scene.sync(self._positions, sim.pinned, None, controller.colour_by_strain)

    # --- the frame loop ----------------------------------------------------------
    def start(self) -> None:
        self._timer.start()

    def stop(self) -> None:
        self._timer.stop()

    @property
    def running(self) -> bool:
        return self._timer.isActive()

    def _on_timer(self) -> None:
        if self._awaiting_paint and self.isVisible():
            return
        self.advance_frame()
        if self.recorder is not None:
            self._record_frame()
        self._awaiting_paint = True
        self.update()

    def advance_frame(self) -> int:
        """One frame: the controller's physics steps, then the items' new data."""
        t0 = time.perf_counter()
        steps = self.controller.advance()
        t1 = time.perf_counter()
        self.steps_meter.add(steps)
        self.sync_scene(readout=self.readout_interval_s <= 0)
        self.timings["physics"] += t1 - t0
        self.timings["scene"] += time.perf_counter() - t1
        return steps

    def sync_scene(self, *, readout: bool = True) -> None:
        """Push the simulation's state into the items (and, by default, the readout)."""
        self._readout_dirty = self._readout_dirty or readout
        ctl = self.controller
        sim = ctl.sim
        self._positions = sim.positions
        self.scene.sync(self._positions, sim.pinned, ctl.grab, ctl.colour_by_strain)
        # not while the user drags a point: the view would slide under the cursor
        if self.auto_fit and self._drag != "grab" and self._framed:
            b = bounds(self._positions)
            if ctl.grab is not None:  # a scripted grab: keep its target in view too
                x, y = ctl.grab.target
                b = (min(b[0], x), max(b[1], x), min(b[2], y), max(b[3], y))
            if not self.contains(*b):
                self.grow_to(*b)
        self.update()

    def render_frame(self) -> QtGui.QImage:
        """Paint the current frame offscreen and return it (recording without a window)."""
        self._awaiting_paint = True
        return self.grabFramebuffer()

    def fit_to_cloth(self) -> None:
        self.fit(*bounds(self._positions))
        self.auto_fit = self._framed = True

    def fit_to_rest(self) -> None:
        self.fit(*bounds(grid.rest_positions(self.controller.sim.config)))
        self.auto_fit = self._framed = True

    # --- painting ----------------------------------------------------------------
    def resizeGL(self, w: int, h: int) -> None:  # noqa: N802 - Qt's name
        super().resizeGL(w, h)
        if not self._framed:
            self.fit_to_rest()

    def showEvent(self, ev) -> None:  # noqa: N802 - Qt's name
        if not self._framed and self.width() > 1:
            self.fit_to_rest()
        super().showEvent(ev)

    def paintGL(self) -> None:  # noqa: N802 - Qt's name
        if QtGui.QOpenGLContext.currentContext() is None:
            return  # a widget being torn down: pyqtgraph's items would fail without one
        t0 = time.perf_counter()
        super().paintGL()
        painter = QtGui.QPainter(self)
        try:
            self._paint_overlay(painter)
        finally:
            painter.end()
        if self._awaiting_paint:  # a new frame reached the screen (not a grab)
            self._awaiting_paint = False
            self.frames_drawn += 1
            self.fps_meter.add(1)
            self.timings["paint"] += time.perf_counter() - t0
            self.frame_drawn.emit()

    def readout_text(self) -> list[str]:
        rec = ""
        if self.recorder is not None:
            rec = f"{self.recorder.path.name} ({self.recorder.frames} frames)"
        lines = readout_lines(
            self.controller,
            self.fps_meter.rate,
            self.steps_meter.rate,
            gl_renderer=self.gl_renderer,
            recording=rec,
            video_fps=self.video_fps,
        )
        message = self.controller.message
        if message:
            lines.append(message)
        return lines

    def _paint_overlay(self, painter: QtGui.QPainter) -> None:
        now = time.perf_counter()
        if self._readout_dirty or now - self._readout_time >= self.readout_interval_s:
            self._readout_lines = self.readout_text()
            self._readout_time = now
            self._readout_dirty = False
        painter.drawImage(8, 8, self._text_image(self._readout_lines, self.width() - 16))
        if self.controller.show_help:
            img = self._text_image(help_lines(self.controller), self.width() - 16)
            w, h = img.width() / img.devicePixelRatio(), img.height() / img.devicePixelRatio()
            painter.drawImage(
                int(max(8, (self.width() - w) // 2)), int(max(8, (self.height() - h) // 2)), img
            )

    def _text_image(self, lines: list[str], max_width: int) -> QtGui.QImage:
        """A dark translucent box with the lines (wrapped to max_width), drawn once per text.

        Text goes through Qt's raster engine into an image, which the GL paint engine
        keeps as a texture while the text stays the same: far cheaper per frame on a
        software rasteriser than drawing glyphs through the GL engine.
        """
        key = (tuple(lines), max_width, self.devicePixelRatioF())
        cached = self._text_cache.get(key)
        if cached is not None:
            return cached
        fm = QtGui.QFontMetrics(self._font)
        limit = max(max_width - 16, 80)
        rows: list[tuple[str, bool]] = []
        for line in lines:
            warn = line.startswith("DIVERGED")
            rows.extend((part, warn) for part in _wrap(line, fm, limit))
        w = max(fm.horizontalAdvance(text) for text, _ in rows) + 16
        h = fm.lineSpacing() * len(rows) + 10
        dpr = self.devicePixelRatioF()
        img = QtGui.QImage(
            int(w * dpr), int(h * dpr), QtGui.QImage.Format.Format_ARGB32_Premultiplied
        )
        img.setDevicePixelRatio(dpr)
        img.fill(QtGui.QColor(0, 0, 0, 170))
        p = QtGui.QPainter(img)
        try:
            p.setRenderHint(QtGui.QPainter.RenderHint.TextAntialiasing, True)
            p.setFont(self._font)
            for i, (text, warn) in enumerate(rows):
                p.setPen(QtGui.QColor(255, 110, 90) if warn else QtGui.QColor(235, 235, 235))
                p.drawText(8, 5 + fm.ascent() + i * fm.lineSpacing(), text)
        finally:
            p.end()
        if len(self._text_cache) > 8:
            self._text_cache.clear()
        self._text_cache[key] = img
        return img

    # --- keys --------------------------------------------------------------------
    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802 - Qt's name
        ctl = self.controller
        actions = {
            Qt.Key.Key_G: ctl.toggle_gravity,
            Qt.Key.Key_Space: ctl.toggle_pause,
            Qt.Key.Key_R: self.reset_simulation,
            Qt.Key.Key_P: ctl.cycle_pin_mode,
            Qt.Key.Key_W: ctl.toggle_wind,
            Qt.Key.Key_Plus: ctl.faster,
            Qt.Key.Key_Equal: ctl.faster,
            Qt.Key.Key_Minus: ctl.slower,
            Qt.Key.Key_Underscore: ctl.slower,
            Qt.Key.Key_B: self.switch_backend,
            Qt.Key.Key_C: ctl.toggle_colour,
            Qt.Key.Key_S: self.screenshot,
            Qt.Key.Key_V: self.toggle_recording,
            Qt.Key.Key_F: self.fit_to_cloth,
            Qt.Key.Key_H: ctl.toggle_help,
            Qt.Key.Key_Question: ctl.toggle_help,
            Qt.Key.Key_Escape: self.close,
            Qt.Key.Key_Q: self.close,
        }
        action = actions.get(Qt.Key(ev.key()))
        if action is None:
            super().keyPressEvent(ev)
            return
        ev.accept()
        if ev.isAutoRepeat() and action not in (ctl.faster, ctl.slower):
            return
        action()
        self.sync_scene()

    def reset_simulation(self) -> None:
        self._drag = None
        self.controller.reset()
        self.sync_scene()
        self.fit_to_rest()

    def switch_backend(self) -> None:
        self.controller.switch_backend()

    def screenshot(self, path: str | Path | None = None) -> Path:
        """Save what the window shows (readout included) as a PNG; returns the path."""
        if path is None:
            path = self.output_dir / f"softbody-{time.strftime('%Y%m%d-%H%M%S')}.png"
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if not self.grabFramebuffer().save(str(path)):
            self.controller.notify(f"could not write {path}")
        else:
            self.controller.notify(f"saved {path}")
            self.last_saved = path
        return path

    def toggle_recording(self, path: str | Path | None = None) -> None:
        if self.recorder is not None:
            rec, self.recorder = self.recorder, None
            rec.close()
            self.last_saved = rec.path
            self.controller.notify(f"saved {rec.path} ({rec.frames} frames at {rec.fps:g} fps)")
            return
        if path is None:
            path = self.output_dir / f"softbody-{time.strftime('%Y%m%d-%H%M%S')}.mp4"
        self.recorder = VideoWriter(path, self.record_fps)
        self.controller.notify(f"recording to {path}")

    def _record_frame(self) -> None:
        size = self.recorder.size
        if size is None:  # the first frame fixes the size: even, for H.264
            img = self.grabFramebuffer()
            size = (img.width() - img.width() % 2, img.height() - img.height() % 2)
            frame = qimage_to_rgb(img.copy(0, 0, *size))
        else:
            frame = qimage_to_rgb(self.grabFramebuffer(), size)
        self.recorder.add(frame)

    def closeEvent(self, ev) -> None:  # noqa: N802 - Qt's name
        self.stop()
        if self.recorder is not None:
            self.toggle_recording()
        super().closeEvent(ev)

    # --- mouse -------------------------------------------------------------------
    def _world(self, ev) -> tuple[float, float]:
        p = ev.position()
        return self.screen_to_world(p.x(), p.y())

    def mousePressEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802 - Qt's name
        p = ev.position()
        self._last_mouse = (p.x(), p.y())
        x, y = self._world(ev)
        radius = PICK_RADIUS_PX * self.world_per_pixel()
        button = ev.button()
        if button == Qt.MouseButton.LeftButton:
            if self.controller.grab_at(x, y, radius):
                self._drag = "grab"
            else:
                self._drag = "pan"
        elif button == Qt.MouseButton.RightButton:
            self.controller.toggle_pin_at(x, y, radius)
        elif button == Qt.MouseButton.MiddleButton:
            self._drag = "pan"
        ev.accept()
        self.sync_scene()

    def mouseMoveEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802 - Qt's name
        p = ev.position()
        if self._drag == "grab":
            self.controller.drag_to(*self._world(ev))
        elif self._drag == "pan":
            self.pan_pixels(p.x() - self._last_mouse[0], p.y() - self._last_mouse[1])
            self.auto_fit = False
        self._last_mouse = (p.x(), p.y())
        ev.accept()

    def mouseReleaseEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802 - Qt's name
        if ev.button() in (Qt.MouseButton.LeftButton, Qt.MouseButton.MiddleButton):
            if self._drag == "grab":
                self.controller.release()
            self._drag = None
        ev.accept()
        self.sync_scene()

    def wheelEvent(self, ev: QtGui.QWheelEvent) -> None:  # noqa: N802 - Qt's name
        notches = ev.angleDelta().y() / 120.0
        if notches:
            p = ev.position()
            self.zoom_at(p.x(), p.y(), ZOOM_PER_WHEEL_STEP ** (-notches))
            self.auto_fit = False
        ev.accept()


def _wrap(line: str, fm: QtGui.QFontMetrics, limit: int) -> list[str]:
    if fm.horizontalAdvance(line) <= limit:
        return [line]
    out: list[str] = []
    current = ""
    for word in line.split(" "):
        trial = f"{current} {word}" if current else word
        if current and fm.horizontalAdvance(trial) > limit:
            out.append(current)
            current = "  " + word
        else:
            current = trial
    out.append(current)
    return out
