"""How many physics steps a frame runs: real time by default, or a fixed number.

Physics always steps by the configuration's fixed dt; only the number of steps per
frame follows the clock. In real time, each frame runs the steps that the wall time
since the last frame (times ``time_scale``) is worth, carrying the fraction over, so
simulated time keeps pace with the wall clock at any frame rate. A frame runs at most
``max_steps`` steps and about PHYSICS_BUDGET_S of physics: when the engine cannot keep
up, the cloth slows down (the readout says so) instead of each slow frame owing more
steps to the next.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

MAX_REALTIME_STEPS = 200  # steps per frame in real time, at most
PHYSICS_BUDGET_S = 0.05  # ...and no more physics per frame than this, measured
MAX_FRAME_GAP_S = 0.25  # a longer pause between frames (a stall) is not made up
FIRST_FRAME_S = 1.0 / 60.0  # what the first frame is worth, before there is a gap
TIME_SCALES = (1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0, 2.0, 4.0, 8.0, 16.0)
SUBSTEP_LADDER = (1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 80, 100)
SUBSTEP_LADDER += (150, 200, 300, 500, 1000)


class Pacer:
    """Steps per frame: real time (``substeps is None``) or ``substeps`` fixed."""

    def __init__(
        self,
        dt: float,
        *,
        substeps: int | None = None,
        time_scale: float = 1.0,
        max_steps: int = MAX_REALTIME_STEPS,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.dt = float(dt)
        self.substeps = substeps
        self.time_scale = time_scale
        self.max_steps = max_steps
        self.limited = False  # the last frame ran fewer steps than real time asked
        self._clock = clock
        self._last: float | None = None
        self._owed = 0.0  # steps owed to real time, fractional
        self._step_cost_s = 0.0  # measured seconds per step (smoothed)

    @property
    def real_time(self) -> bool:
        return self.substeps is None

    def steps_for_frame(self) -> int:
        """The steps this frame should run (call once per frame)."""
        now = self._clock()
        gap = FIRST_FRAME_S if self._last is None else min(now - self._last, MAX_FRAME_GAP_S)
        self._last = now
        if self.substeps is not None:
            self.limited = False
            return self.substeps
        self._owed += max(gap, 0.0) * self.time_scale / self.dt
        n = math.floor(self._owed)
        cap = self.max_steps
        if self._step_cost_s > 0:
            cap = min(cap, max(1, int(PHYSICS_BUDGET_S / self._step_cost_s)))
        self.limited = n > cap
        if self.limited:
            n = cap
            self._owed = min(self._owed - n, 1.0)  # the backlog is dropped, not owed
        else:
            self._owed -= n
        return n

    def ran(self, steps: int, seconds: float) -> None:
        """Tell the pacer what a frame's physics cost (for its time budget)."""
        if steps > 0:
            cost = seconds / steps
            a = 0.2 if self._step_cost_s else 1.0
            self._step_cost_s += a * (cost - self._step_cost_s)

    def pause(self) -> None:
        """Forget the clock: the frame after a pause owes no time for it."""
        self._last = None
        self._owed = 0.0

    # --- the keys ------------------------------------------------------------------
    def more_substeps(self, current: int) -> None:
        """+: fixed substeps, the next step up the ladder from ``current``."""
        base = self.substeps if self.substeps is not None else current
        self.substeps = next((s for s in SUBSTEP_LADDER if s > base), SUBSTEP_LADDER[-1])

    def fewer_substeps(self, current: int) -> None:
        """-: fixed substeps, the next step down the ladder from ``current``."""
        base = self.substeps if self.substeps is not None else current
        self.substeps = next((s for s in reversed(SUBSTEP_LADDER) if s < base), 1)

    def faster(self) -> None:
        """]: real time, at twice the time scale (from 1x when substeps were fixed)."""
        scale = self.time_scale if self.substeps is None else 0.5
        self.follow_real_time(next((s for s in TIME_SCALES if s > scale), TIME_SCALES[-1]))

    def slower(self) -> None:
        """[: real time, at half the time scale (from 1x when substeps were fixed)."""
        scale = self.time_scale if self.substeps is None else 2.0
        self.follow_real_time(next((s for s in reversed(TIME_SCALES) if s < scale), TIME_SCALES[0]))

    def follow_real_time(self, time_scale: float = 1.0) -> None:
        """T (and the start): simulated time follows the wall clock x time_scale."""
        self.substeps = None
        self.time_scale = time_scale
        self.pause()


def video_steps(frame: int, fps: float, dt: float, time_scale: float = 1.0) -> int:
    """Steps of video frame ``frame`` so a video at fps plays at time_scale x real time:
    floor((i + 1) R) - floor(i R) with R = time_scale / (fps dt) steps per frame."""
    r = time_scale / (fps * dt)
    return math.floor((frame + 1) * r + 1e-9) - math.floor(frame * r + 1e-9)


def scale_text(x: float) -> str:
    """A time scale as the readout writes it: '2×', '1/4×'."""
    return f"{x:g}×" if x >= 1 else f"1/{round(1 / x)}×"
