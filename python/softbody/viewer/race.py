"""Two or more engines' traces of one scene, started together, side by side (no Qt).

Each trace carries its engine's sustained speed (steps per second of one long
step() on that grid). The comparison video runs one clock for all of them, the
engines' own time slowed down so the fastest finishes its run as the video ends:
at each video frame every panel shows the frame its engine had reached by then. The
slower engine's cloth visibly lags; the readout says how much time is shown.
"""

from __future__ import annotations

import numpy as np

from .recorder import RecordingError
from .trace import ReplayController, Trace


class Race:
    """The replays of traces of one scene, advanced on one clock."""

    def __init__(self, traces: list[Trace]) -> None:
        first = traces[0]
        for t in traces[1:]:
            same = t.config == first.config and np.array_equal(
                t.arrays["steps"], first.arrays["steps"]
            )
            if not same or t.fps != first.fps:
                raise RecordingError(
                    f"{t.path} and {first.path} are not traces of one scene (grid, steps per "
                    "frame and frame rate must match): trace both with the same options"
                )
        speeds = [float(t.meta["speed_steps_per_s"]) for t in traces]
        if min(speeds) <= 0:
            raise RecordingError("a trace has no measured engine speed to race with")
        self.controllers = [ReplayController(t) for t in traces]
        self.frames = first.frames
        self.fps = first.fps
        self._speeds = speeds
        self._ends = np.cumsum(first.arrays["steps"])  # steps done after each frame
        video_s = self.frames / self.fps
        engine_s = self._ends[-1] / max(speeds)  # the fastest engine's time for the run
        self.slowdown = video_s / engine_s  # video seconds per second of the engines
        title = f"started together · 1 s of video = {_duration(1 / self.slowdown)} of the engines'"
        self.title = title

    def before_frame(self, i: int) -> None:
        """Advance every replay to where its engine was at the end of video frame i."""
        engine_s = (i + 1) / self.fps / self.slowdown
        for ctl, speed in zip(self.controllers, self._speeds, strict=True):
            reached = int(np.searchsorted(self._ends, speed * engine_s * (1 + 1e-9), "right"))
            while ctl.index + 1 < min(reached, self.frames):
                ctl.advance()


def _duration(seconds: float) -> str:
    if seconds >= 1:
        return f"{seconds:.3g} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.3g} ms"
    return f"{seconds * 1e6:.3g} µs"
