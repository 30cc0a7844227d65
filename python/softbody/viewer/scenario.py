"""Scripted runs for recordings and traces (no Qt): what a user would do, frame by frame."""

from __future__ import annotations

from .controller import Controller

SCENARIOS = ("demo", "hang")


class Scenario:
    """A scripted run for recordings, timed in frames (so in simulated time).

    demo: hang for 30% of the video; from 30% pull the bottom-left corner out to the
    left with the mouse spring; release at 55%; random force from 65% to 85%.
    hang: no interaction.
    """

    def __init__(self, kind: str, ctl: Controller, frames: int) -> None:
        if kind not in SCENARIOS:
            raise ValueError(f"scenario={kind!r} is not allowed: expected one of {SCENARIOS}")
        self.kind, self.ctl, self.frames = kind, ctl, frames
        cfg = ctl.sim.config
        self.width = (cfg.cols - 1) * cfg.spacing
        self.height = (cfg.rows - 1) * cfg.spacing
        self._start_xy: tuple[float, float] | None = None
        f = frames
        self._grab, self._pull_end, self._release = int(0.30 * f), int(0.45 * f), int(0.55 * f)
        self._wind_on, self._wind_off = int(0.65 * f), int(0.85 * f)

    def before_frame(self, i: int) -> None:
        if self.kind != "demo":
            return
        ctl = self.ctl
        row, col = ctl.sim.config.rows - 1, 0
        if i == 0:
            ctl.notify("cloth hanging from its pinned corners")
        if i == self._grab and self._release > self._grab:
            p = ctl.sim.positions[row, col]
            self._start_xy = (float(p[0]), float(p[1]))
            ctl.grab_point(row, col, target=self._start_xy)
            ctl.notify(f"mouse grab: pulling point ({row}, {col})")
        if self._start_xy is not None and self._grab <= i < self._release:
            s = min(1.0, (i - self._grab) / max(1, self._pull_end - self._grab))
            x0, y0 = self._start_xy
            ctl.drag_to(x0 - 0.6 * s * self.width, y0 + 0.25 * s * self.height)
        if i == self._release and ctl.grab is not None:
            ctl.release()
            self._start_xy = None
            ctl.notify("released")
        if i == self._wind_on and ctl.sim.external_magnitude == 0:
            ctl.toggle_wind()
        if i == self._wind_off and ctl.sim.external_magnitude > 0:
            ctl.toggle_wind()
