"""The on-screen readout and help text, and the rate meters behind them (no Qt)."""

from __future__ import annotations

import time
from collections import deque

from .controller import Controller
from .geometry import STRAIN_FULL_SCALE


class RateMeter:
    """Events per second over a sliding wall-clock window (display only)."""

    def __init__(self, window_s: float = 1.0, clock=time.perf_counter) -> None:
        self.window_s = window_s
        self._clock = clock
        self._events: deque[tuple[float, int]] = deque()
        self._total = 0

    def add(self, count: int = 1) -> None:
        now = self._clock()
        self._events.append((now, count))
        self._total += count
        while len(self._events) > 2 and now - self._events[0][0] > self.window_s:
            self._total -= self._events.popleft()[1]

    @property
    def rate(self) -> float:
        if len(self._events) < 2:
            return 0.0
        span = self._events[-1][0] - self._events[0][0]
        if span <= 0:
            return 0.0
        # the first event opens the window; its count happened before it
        return (self._total - self._events[0][1]) / span


def _si(x: float) -> str:
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if x >= scale:
            return f"{x / scale:.2f}{suffix}"
    return f"{x:.0f}"


def readout_lines(
    ctl: Controller,
    fps: float,
    steps_per_s: float,
    *,
    gl_renderer: str = "",
    recording: str = "",
    video_fps: float | None = None,
) -> list[str]:
    """The readout lines.

    steps/s and FPS are the window's (wall clock, drawing included); "physics alone"
    counts only the time in Simulation.step, which is what compares the backends.
    With video_fps (offscreen recording) the FPS is the renderer's.
    """
    sim = ctl.sim
    rows, cols = sim.shape
    threads = sim.threads if sim.threads is not None else "-"
    wind = sim.external_magnitude
    physics = ctl.physics_rate.rate
    if ctl.measured_on:  # a replay: the physics ran elsewhere, earlier
        speed = f"physics {_si(physics)} steps/s = {_si(physics * rows * cols)} point-steps/s"
        speed += f" (measured {ctl.measured_on})"
    else:
        speed = (
            f"steps/s {_si(steps_per_s)}   "
            + (f"render FPS {fps:.1f}" if video_fps else f"FPS {fps:.1f}")
            + f"   physics alone {_si(physics * rows * cols)} point-steps/s"
        )
    lines = [
        f"backend {sim.backend}   threads {threads}   grid {rows}x{cols}"
        + (f"   GL {gl_renderer}" if gl_renderer else ""),
        f"substeps/frame {ctl.substeps}   {speed}",
        f"t = {sim.time:.2f} s (step {sim.step_count}, dt {sim.config.dt:g} s)"
        f"   gravity {'on' if sim.gravity_enabled else 'off'}"
        f"   wind {f'{wind:g} N' if wind > 0 else 'off'}   pins {ctl.pin_label}",
    ]
    status = []
    if video_fps:
        pace = ctl.substeps * sim.config.dt * video_fps
        status.append(f"video {video_fps:g} fps, {pace:.2f}x real time")
    if ctl.paused:
        status.append("PAUSED")
    if recording:
        status.append(f"REC {recording}")
    if ctl.grab is not None:
        status.append(f"grabbing ({ctl.grab.row}, {ctl.grab.col})")
    if ctl.colour_by_strain:
        status.append(
            f"colour: strain  blue -{STRAIN_FULL_SCALE:.0%} .. grey 0 .. red +{STRAIN_FULL_SCALE:.0%}"
        )
    status.append("H: help")
    lines.append("   ".join(status))
    return lines


def help_lines(ctl: Controller) -> list[str]:
    return [
        "Keys",
        "  G       gravity on/off",
        "  Space   pause / resume",
        "  R       reset to the start",
        "  P       next pin mode (corners, top, none)",
        f"  W       random external force on/off ({ctl.wind:g} N)",
        "  + / -   more / fewer physics steps per frame",
        "  B       next backend: CPU -> CUDA (-> CUDA fast) -> CPU, state kept",
        "  C       colour springs by strain / plain",
        "  S       screenshot (PNG)",
        "  V       start / stop recording (MP4)",
        "  F       fit the view to the cloth",
        "  H       this help      Esc / Q   quit",
        "Mouse",
        "  left-drag on a point   pull it toward the cursor:",
        f"                         F = k_grab (cursor - point), k_grab = {ctl.grab_stiffness:g} N/m",
        "  left-drag elsewhere    pan       wheel   zoom",
        "  right-click a point    pin / unpin it",
    ]
