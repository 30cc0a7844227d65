"""The live notebook widget: a Simulation stepping in real time, drawn and steered in the page.

The physics runs in a thread of its own (the engine releases the GIL while it steps;
``Simulation``'s lock orders its calls with those of other cells), so the kernel stays
free. That thread decides when a frame is due and hands its sending to the kernel's
event loop (a message sent from another thread waited there for the loop's next
wake-up, seconds at times); frames go as float32 bytes (no JSON), at the frame rate
the page reports it paints at and never more than a few ahead of the frames it
reports received: a 256x256 cloth's 512 kB per frame go out only as fast as they are shown.
Stepping goes on only while a page reports: a closed or hidden output (a background
tab, a scrolled-away cell) stops reporting, and the cloth waits instead of running on
unseen.

The keys and the mouse do what they do in the Qt viewer (its Controller carries them
out); ``pause()``, ``resume()`` and changes made to ``sim`` from another cell show in
the next frame.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time

import anywidget
import numpy as np
import traitlets

from ..errors import ConfigError
from ..simulation import Simulation
from ..viewer import readout
from ..viewer.colours import StrainScale, sample_strains
from ..viewer.controller import Controller
from . import assets, palette

VIEW_TIMEOUT_S = 1.0  # stepping stops when no page has reported for this long
TICK_S = 1 / 200  # the stepping thread's pause between frames of physics
IDLE_S = 0.1  # ...and between looks for a page, while none reports
MAX_FPS = 60.0  # frames sent per second, at most (and the guess before a page reports)
AHEAD_S = 0.35  # frames sent may run this far ahead of those the page reports received
AHEAD_MIN = 2
STILL_REFRESH_S = 1.0  # a frame that shows nothing new is sent this often (the readout)
PICK_RADIUS_PX = 18  # a press this close to a point grabs it
HEIGHT_RANGE = (120, 4000)  # px
RENDERERS = ("auto", "webgl2", "webgl", "2d")  # what the page draws with (see cloth.js)

# Keys the page sends, and the Controller's method each one calls (as in the Qt viewer).
KEYS = {
    "g": "toggle_gravity",
    " ": "toggle_pause",
    "r": "reset",
    "p": "cycle_pin_mode",
    "w": "toggle_wind",
    "k": "cycle_springs",
    "x": "cycle_tearing",
    "d": "cycle_wind",
    "o": "toggle_obstacles",
    "]": "faster",
    "[": "slower",
    "t": "real_time",
    "+": "more_substeps",
    "=": "more_substeps",
    "-": "fewer_substeps",
    "b": "switch_backend",
    "c": "toggle_colour",
    "h": "toggle_help",
    "?": "toggle_help",
}

HELP = [
    "G gravity · Space pause · R reset · P pins (corners, top, none) · W random force",
    "K shear/bend springs · X tearing · D steady wind · O obstacles · B next engine",
    "] / [ faster / slower than real time · T real time · + / - fixed steps per frame",
    "C strain colours / plain · H this help · drag a point to pull it · right-click: pin",
]


class ClothWidget(anywidget.AnyWidget):
    """A live view of ``sim`` that keeps it stepping in real time while it is shown.

    ``height``: of the drawing, in CSS pixels; ``grab_stiffness`` (N/m), ``wind`` (N,
    the W key's random force), ``strain_scale`` (None: auto) and ``substeps`` (None:
    real time) as in the Qt viewer; ``renderer``: "auto" (WebGL2 on a GPU, else canvas
    2D), or "webgl2", "webgl", "2d" (each falls back to the next where it cannot draw).
    """

    _esm = traitlets.Unicode(assets.drawing() + "\n" + assets.read("widget.js")).tag(sync=True)
    palette = traitlets.Dict().tag(sync=True)
    height = traitlets.Int(480).tag(sync=True)
    renderer = traitlets.Unicode("auto").tag(sync=True)
    help = traitlets.List().tag(sync=True)

    def __init__(
        self,
        sim: Simulation,
        *,
        height: int = 480,
        grab_stiffness: float | None = None,
        wind: float | None = None,
        strain_scale: float | None = None,
        substeps: int | None = None,
        renderer: str = "auto",
    ) -> None:
        if not isinstance(sim, Simulation):
            raise ConfigError("sim", sim, "a softbody.Simulation")
        lo, hi = HEIGHT_RANGE
        if type(height) is not int or not lo <= height <= hi:
            raise ConfigError("height", height, f"an integer number of pixels in [{lo}, {hi}]")
        if renderer not in RENDERERS:
            raise ConfigError("renderer", renderer, f"one of {', '.join(RENDERERS)}")
        self.controller = Controller(
            sim, substeps=substeps, grab_stiffness=grab_stiffness, wind=wind
        )
        self._strain = StrainScale(strain_scale)
        super().__init__(palette=palette.palette(), height=height, help=HELP, renderer=renderer)
        self._control = threading.Lock()  # the Controller's own state: grab, pacer, sim
        self._views: dict[str, tuple[float, float, int]] = {}  # id: (seen, fps, received)
        self._sent = 0  # frames sent
        self._sent_at = -math.inf
        self._shown: tuple | None = None  # what the last frame sent showed
        self._shown_at = -math.inf
        self._stop = threading.Event()
        try:  # the kernel's loop, running this cell (none in a plain script: send here)
            self._loop: asyncio.AbstractEventLoop | None = asyncio.get_running_loop()
        except RuntimeError:
            self._loop = None
        self.on_msg(self._on_msg)
        self._thread = threading.Thread(target=self._run, name="softbody-widget", daemon=True)
        self._thread.start()

    # --- Python-side controls ---------------------------------------------------------
    @property
    def sim(self) -> Simulation:
        """The simulation shown (R after springs tore, or B, replaces it)."""
        return self.controller.sim

    @property
    def paused(self) -> bool:
        return self.controller.paused

    def pause(self) -> None:
        with self._control:
            self.controller.paused = True

    def resume(self) -> None:
        with self._control:
            if self.controller.paused:
                self.controller.toggle_pause()

    @property
    def running(self) -> bool:
        """Whether the stepping thread runs (False after ``close()``)."""
        return self._thread.is_alive()

    def close(self) -> None:
        """Stop stepping and close the widget (the Simulation stays as it is)."""
        thread = getattr(self, "_thread", None)  # None: __init__ failed before it
        if thread is not None:
            self._stop.set()
            if thread is not threading.current_thread():
                thread.join(timeout=5.0)
        super().close()

    # --- the physics thread ---------------------------------------------------------
    def _run(self) -> None:
        ctl = self.controller
        while not self._stop.is_set():
            fps, received = self._fastest_view()
            with self._control:
                if fps > 0:
                    ctl.advance()
                else:
                    ctl.pacer.pause()  # unseen time is not owed when a page comes back
            now = time.monotonic()
            due = now - self._sent_at >= 0.9 / min(fps or MAX_FPS, MAX_FPS)
            if fps > 0 and due and self._sent - received <= max(AHEAD_MIN, AHEAD_S * fps):
                self._sent_at = now
                if self._loop is None:
                    self._send_frame(fps)
                else:
                    self._loop.call_soon_threadsafe(self._send_frame, fps)
            self._stop.wait(TICK_S if fps > 0 else IDLE_S)

    def _fastest_view(self) -> tuple[float, int]:
        """(frames/s the fastest page paints at, frames it received: drawn, or passed
        over for a newer one); (0, 0) when none reported lately."""
        now = time.monotonic()
        live = [
            (fps, got) for seen, fps, got in self._views.values() if now - seen < VIEW_TIMEOUT_S
        ]
        if not live:
            return 0.0, 0
        fps, got = max(live)
        return max(fps, 1.0), got

    # --- the page's messages ----------------------------------------------------------
    def _on_msg(self, _widget, content, _buffers) -> None:
        if not isinstance(content, dict):
            return
        kind = content.get("type")
        if kind == "view":
            fps = _number(content.get("fps"), 0.0)
            got = int(_number(content.get("received"), 0.0))
            if not self._views.get(str(content.get("id"))):  # a new view: frames from now
                self._sent = got
            self._views[str(content.get("id"))] = (time.monotonic(), fps, got)
            return
        with self._control:
            ctl = self.controller
            if kind == "key":
                method = KEYS.get(str(content.get("key", "")).lower())
                if method is not None:
                    getattr(ctl, method)()
            elif kind == "grab":
                x, y = _number(content.get("x")), _number(content.get("y"))
                radius = _number(content.get("radius"), 1.0)
                if content.get("pin"):
                    ctl.toggle_pin_at(x, y, radius)
                else:
                    ctl.grab_at(x, y, radius)
            elif kind == "drag":
                ctl.drag_to(_number(content.get("x")), _number(content.get("y")))
            elif kind == "release":
                ctl.release()

    def _send_frame(self, page_fps: float) -> None:
        """Send a frame, unless it would show what the last one did (a paused cloth:
        a 256x256 one would otherwise go on costing 512 kB a frame); such a frame goes
        once a second, for the readout."""
        ctl = self.controller
        sim = ctl.sim
        positions = sim.positions
        broken = sim.broken_springs
        pinned = sim.pinned
        grab = ctl.grab
        shown = (
            id(sim),
            sim.step_count,
            hash(positions.tobytes()),  # set_state from another cell moves no step
            hash(pinned.tobytes()),
            None if broken is None else hash(broken.tobytes()),
            None if grab is None else (grab.row, grab.col, *grab.target),
            (ctl.paused, ctl.show_help, ctl.colour_by_strain, ctl.message, ctl.pin_label),
            (sim.gravity_enabled, sim.external_magnitude),
        )
        now = time.monotonic()
        if shown == self._shown and now - self._shown_at < STILL_REFRESH_S:
            return
        self._shown, self._shown_at = shown, now
        self._sent += 1
        plain = not ctl.colour_by_strain
        if not plain:
            self._strain.update(sample_strains(positions, sim.config.rest_length, broken))
        torn = 0 if broken is None else int(np.unpackbits(broken).sum())
        r = readout.live_readout(ctl, page_fps, ctl.sim_rate.rate, self._strain, torn=torn)
        lines = [line.replace(" · H: help", " · H: keys") for line in r.lines]
        meta = {
            "type": "frame",
            "rows": sim.shape[0],
            "cols": sim.shape[1],
            "rest": sim.config.rest_length,
            "t": sim.time,
            "wall": time.monotonic(),  # the kernel's clock: tests compare t with it
            "gravity": sim.gravity_enabled,
            "paused": ctl.paused,
            "scale": self._strain.value,
            "legend": None
            if r.legend is None
            else [r.legend.label(), r.legend.auto, r.legend.compress_label()],
            "plain": plain,
            "lines": lines,
            "alert": r.alert,
            "help": ctl.show_help,
            "grab": None if grab is None else [grab.row, grab.col, *grab.target],
            "obstacles": palette.obstacles(sim.config),
            "torn": broken is not None,
        }
        buffers = [memoryview(positions), memoryview(pinned.view(np.uint8))]
        if broken is not None:
            buffers.append(memoryview(broken))
        self.send(meta, buffers)


def _number(value, default: float = 0.0) -> float:
    """A finite float from the page's JSON, else ``default``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return default
    return x if math.isfinite(x) else default
