"""The interactive window: draws straight into its own surface, runs the frame loop,
and turns keys and mouse into Controller calls.

A QOpenGLWindow with no partial updates paints into the window's back buffer and
swaps; a QOpenGLWidget (pyqtgraph's GLViewWidget) paints into an offscreen
framebuffer that Qt then composes into the window, which on a software rasteriser
cost more than the drawing itself. Each frame: the controller's physics, the new
positions into the renderer, a repaint; the next frame starts when that one has
been swapped to the screen.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtGui, QtOpenGL

from .camera import ZOOM_PER_WHEEL_STEP
from .controller import Controller
from .framerate import FrameMeter
from .live_recorder import LiveRecorder
from .recorder import RecordingError
from .stage import Stage

Qt = QtCore.Qt
PICK_RADIUS_PX = 18.0  # a press this close (in pixels) to a point grabs or pins it
INTERACTIVE_RECORD_FPS = 30.0
MAX_FPS = 120.0  # a display without vsync (Xvfb) would otherwise spin the CPU


class ViewerWindow(QtOpenGL.QOpenGLWindow):
    """Draws a Controller's simulation and forwards the user's input to it."""

    frame_drawn = QtCore.Signal()

    def __init__(
        self,
        controller: Controller,
        *,
        output_dir: str | Path = ".",
        gl_renderer: str = "",
        record_fps: float = INTERACTIVE_RECORD_FPS,
        strain_scale: float | None = None,
        max_fps: float | None = MAX_FPS,
        all_springs: bool = False,
        script=None,
    ) -> None:
        super().__init__(QtOpenGL.QOpenGLWindow.UpdateBehavior.NoPartialUpdate)
        self.controller = controller
        self.stage = Stage(controller, strain_scale=strain_scale)
        self.stage.all_springs = all_springs
        self.script = script  # a scene's live script (scenes.Scenario), or None
        self.output_dir = Path(output_dir)
        self.gl_renderer = gl_renderer
        self.record_fps = record_fps
        self.max_fps = max_fps
        self.setTitle("softbody")
        self.meter = FrameMeter()
        self.recorder: LiveRecorder | None = None
        self.last_saved: Path | None = None
        self._running = False
        self._loop_frame = False  # the frame in flight is the loop's (not a repaint)
        self._frame_started = 0.0
        self._physics_s = self._scene_s = self._paint_s = 0.0
        self._capture: np.ndarray | None = None  # the last frame read back (recording)
        self._want_capture = False  # recording: read frames back when one is due
        self._force_capture = False  # grab_frame: read this frame back
        self._captured = False  # the frame just painted was read back
        self._record_start = 0.0
        self._drag: str | None = None  # "grab", "pan" or None
        self._last_mouse = (0.0, 0.0)
        self._framed = False
        self.on_toggle_panels = None  # E: set by the lab bench that holds this window
        self.frameSwapped.connect(self._on_swapped)

    # --- what tests and callers use ------------------------------------------------
    @property
    def camera(self):
        return self.stage.camera

    @property
    def frames_drawn(self) -> int:
        return self.meter.frames

    @property
    def auto_fit(self) -> bool:
        return self.stage.auto_fit

    def screen_to_world(self, px: float, py: float) -> tuple[float, float]:
        return self.camera.screen_to_world(px, py)

    def world_to_screen(self, x: float, y: float) -> tuple[float, float]:
        return self.camera.world_to_screen(x, y)

    def world_rect(self):
        return self.camera.world_rect()

    def world_per_pixel(self) -> float:
        return self.camera.world_per_pixel()

    def readout_text(self) -> list[str]:
        r = self._readout()
        return [*r.lines, *([r.alert] if r.alert else [])]

    # --- the frame loop ----------------------------------------------------------
    def start(self) -> None:
        self._running = True
        self._next_frame()

    def stop(self) -> None:
        self._running = False

    @property
    def running(self) -> bool:
        return self._running

    def _next_frame(self) -> None:
        if not self._running:
            return
        self._frame_started = time.perf_counter()
        self._loop_frame = True
        self.advance_frame()

    def advance_frame(self) -> int:
        """One frame's physics, then the new state into the stage."""
        t0 = time.perf_counter()
        if self.script is not None:
            self.script.before_frame(self.meter.frames)
        steps = self.controller.advance()
        t1 = time.perf_counter()
        self.sync_scene(refresh=False)
        self._physics_s += t1 - t0
        self._scene_s += time.perf_counter() - t1
        return steps

    def sync_scene(self, *, refresh: bool = True) -> None:
        """Push the simulation's state to the stage (``refresh``: the readout too)."""
        self.stage.hold_view = self._drag == "grab"
        self.stage.sync(refresh=refresh)
        self.update()

    def _on_swapped(self) -> None:
        self.meter.frame(physics=self._physics_s, scene=self._scene_s, paint=self._paint_s)
        self._physics_s = self._scene_s = self._paint_s = 0.0
        if self.recorder is not None and self._capture is not None and self._captured:
            self._record_frame()
        self.frame_drawn.emit()
        if not (self._running and self._loop_frame):
            return  # a repaint for a key or the mouse: the loop's own frame is still coming
        self._loop_frame = False
        wait_ms = 0
        if self.max_fps:
            spent = time.perf_counter() - self._frame_started
            wait_ms = max(0, int(1e3 * (1.0 / self.max_fps - spent)))
        QtCore.QTimer.singleShot(wait_ms, self._next_frame)

    # --- painting ----------------------------------------------------------------
    def initializeGL(self) -> None:  # noqa: N802 - Qt's name
        self.stage.initialize_gl()

    def resizeGL(self, w: int, h: int) -> None:  # noqa: N802 - Qt's name
        self.camera.resize(self.width(), self.height())
        if not self._framed:
            self.fit_to_rest()

    def paintGL(self) -> None:  # noqa: N802 - Qt's name
        t0 = time.perf_counter()
        if not self._framed:
            self.fit_to_rest()
        dpr = self.devicePixelRatio()
        self.stage.paint(self.width(), self.height(), dpr, **self._readout_args())
        self._captured = self._force_capture or (self._want_capture and self._video_frame_due())
        if self._captured:
            w, h = int(self.width() * dpr), int(self.height() * dpr)
            w, h = w - w % 2, h - h % 2  # H.264 needs even sizes
            if self._capture is None or self._capture.shape[:2] != (h, w):
                self._capture = np.empty((h, w, 3), np.uint8)
            self.stage.renderer.read_rgb(w, h, self._capture, y0=int(self.height() * dpr) - h)
        self._paint_s += time.perf_counter() - t0

    def _video_frame_due(self) -> bool:
        """Whether the recording's clock has ticked since its last frame: reading the
        frame back costs more than drawing it on a software rasteriser, so the frames in
        between are not read (at 120 FPS, three in four)."""
        rec = self.recorder
        return (
            rec is not None and (time.perf_counter() - self._record_start) * rec.fps >= rec.frames
        )

    def _record_frame(self) -> None:
        """Hand the frame to the recorder's thread, to appear as often as the video's
        clock has ticked since the recording began (none at 120 FPS for most frames, two
        at 20 FPS for some), so the video plays in the wall clock's time, as the window
        showed it. The encoding happens there, not here (live_recorder.py)."""
        rec = self.recorder
        due = int((time.perf_counter() - self._record_start) * rec.fps) + 1 - rec.frames
        try:
            rec.add(self._capture, max(0, due))
        except RecordingError as exc:  # resized (the video keeps its size), or it failed
            self.toggle_recording()
            self.controller.notify(f"recording stopped: {exc}")

    def _readout_args(self) -> dict:
        extra = ""
        if self.recorder is not None:
            extra = f"REC {self.recorder.path.name} ({self.recorder.frames} frames)"
        return {"fps": self.meter.rate, "sim_rate": self.controller.sim_rate.rate, "extra": extra}

    def _readout(self):
        return self.stage.readout(**self._readout_args())

    def fit_to_rest(self) -> None:
        self.stage.fit_to_rest(self.width(), self.height())
        self._framed = True
        self.update()

    def fit_to_cloth(self) -> None:
        self.stage.fit_to_cloth()
        self._framed = True
        self.update()

    def grab_frame(self) -> np.ndarray:
        """What the window shows now, readout included, as uint8 (h, w, 3): painted
        again into the back buffer and read back there, without a swap."""
        if not self.isValid():
            raise RuntimeError("the window has no GL context yet: show it first")
        self._force_capture = True
        self.makeCurrent()
        try:
            self.paintGL()
        finally:
            self.doneCurrent()
            self._force_capture = False
        return self._capture.copy()

    # --- keys --------------------------------------------------------------------
    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802 - Qt's name
        ctl = self.controller
        actions = {
            Qt.Key.Key_G: ctl.toggle_gravity,
            Qt.Key.Key_Space: ctl.toggle_pause,
            Qt.Key.Key_R: self.reset_simulation,
            Qt.Key.Key_P: ctl.cycle_pin_mode,
            Qt.Key.Key_W: ctl.toggle_wind,
            Qt.Key.Key_K: ctl.cycle_springs,
            Qt.Key.Key_L: self.toggle_extra_springs,
            Qt.Key.Key_X: ctl.cycle_tearing,
            Qt.Key.Key_D: ctl.cycle_wind,
            Qt.Key.Key_O: ctl.toggle_obstacles,
            Qt.Key.Key_Plus: ctl.more_substeps,
            Qt.Key.Key_Equal: ctl.more_substeps,
            Qt.Key.Key_Minus: ctl.fewer_substeps,
            Qt.Key.Key_Underscore: ctl.fewer_substeps,
            Qt.Key.Key_BracketRight: ctl.faster,
            Qt.Key.Key_BracketLeft: ctl.slower,
            Qt.Key.Key_T: ctl.real_time,
            Qt.Key.Key_B: ctl.switch_backend,
            Qt.Key.Key_C: ctl.toggle_colour,
            Qt.Key.Key_A: self.toggle_all_springs,
            Qt.Key.Key_S: self.screenshot,
            Qt.Key.Key_V: self.toggle_recording,
            Qt.Key.Key_F: self.fit_to_cloth,
            Qt.Key.Key_E: self.toggle_panels,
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
        repeatable = (ctl.more_substeps, ctl.fewer_substeps, ctl.faster, ctl.slower)
        if ev.isAutoRepeat() and action not in repeatable:
            return
        action()
        self.sync_scene()

    def toggle_panels(self) -> None:
        if self.on_toggle_panels is None:
            self.controller.notify("no lab bench panels here: `softbody view` has them")
        else:
            self.on_toggle_panels()

    def toggle_all_springs(self) -> None:
        self.stage.all_springs = not self.stage.all_springs
        which = "every spring" if self.stage.all_springs else "springs as dense as the screen shows"
        self.controller.notify(f"drawing {which}")

    def toggle_extra_springs(self) -> None:
        drawn = self.stage.cycle_extra_springs()
        cfg = self.controller.sim.config
        on = {k for k, c in (("shear", cfg.shear_coeff), ("bend", cfg.bend_coeff)) if c}
        names = " and ".join(k for k in ("shear", "bend") if k in drawn) or "no shear or bend"
        note = "" if on else " (none is on: K turns them on)"
        self.controller.notify(f"drawing {names} springs{note}")

    def reset_simulation(self) -> None:
        self._drag = None
        self.controller.reset()
        self.sync_scene()
        self.fit_to_rest()

    def screenshot(self, path: str | Path | None = None) -> Path:
        """Save what the window shows (readout included) as a PNG; returns the path."""
        import imageio.v3 as iio

        if path is None:
            path = self.output_dir / f"softbody-{time.strftime('%Y%m%d-%H%M%S')}.png"
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            iio.imwrite(path, self.grab_frame())
        except OSError as exc:
            self.controller.notify(f"could not write {path}: {exc}")
        else:
            self.controller.notify(f"saved {path}")
            self.last_saved = path
        return path

    def toggle_recording(self, path: str | Path | None = None) -> None:
        if self.recorder is not None:
            rec, self.recorder = self.recorder, None
            self._want_capture = False
            try:
                rec.close()  # waits for the frames still queued
            except RecordingError as exc:
                self.controller.notify(f"recording stopped: {exc}")
                return
            self.last_saved = rec.path
            self.controller.notify(f"saved {rec.path} ({rec.frames} frames at {rec.fps:g} fps)")
            return
        if path is None:
            path = self.output_dir / f"softbody-{time.strftime('%Y%m%d-%H%M%S')}.mp4"
        self.recorder = LiveRecorder(path, self.record_fps)
        self._record_start = time.perf_counter()
        self._want_capture = True
        self._capture = None
        self.controller.notify(f"recording to {path}")

    def closeEvent(self, ev) -> None:  # noqa: N802 - Qt's name
        self.stop()
        if self.recorder is not None:
            self.toggle_recording()
        if self.isValid() and self.stage.renderer is not None:
            self.makeCurrent()
            self.stage.renderer.release()
            self.stage.renderer = None
            self.doneCurrent()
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
            self._drag = "grab" if self.controller.grab_at(x, y, radius) else "pan"
        elif button == Qt.MouseButton.RightButton:
            self.controller.toggle_pin_at(x, y, radius)
        elif button == Qt.MouseButton.MiddleButton:
            self._drag = "pan"
        ev.accept()
        self.sync_scene()

    def mouseDoubleClickEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802 - Qt's name
        self.mousePressEvent(ev)  # a QWindow ignores a quick second press otherwise

    def mouseMoveEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802 - Qt's name
        p = ev.position()
        if self._drag == "grab":
            self.controller.drag_to(*self._world(ev))
        elif self._drag == "pan":
            self.camera.pan_pixels(p.x() - self._last_mouse[0], p.y() - self._last_mouse[1])
            self.stage.auto_fit = False
            self.update()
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
            self.camera.zoom_at(p.x(), p.y(), ZOOM_PER_WHEEL_STEP ** (-notches))
            self.stage.auto_fit = False
            self.update()
        ev.accept()
