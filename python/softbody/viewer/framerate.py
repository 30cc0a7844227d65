"""The package's one frame-rate meter, and the sliding window behind the readout's rates.

The window ticks one FrameMeter per drawn frame (with what the frame's physics,
scene update and painting cost). The readout shows its rate; ``softbody view
--benchmark-frames`` and ``softbody bench graphics``' draw mode read a span of it.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

PHASES = ("physics", "scene", "paint")


class SlidingWindow:
    """Events (amount, cost) of the last ``window_s`` seconds of wall time.

    ``rate`` is amount per wall second (frames/s, simulated s per s); ``ratio`` is
    amount per unit of cost (steps per second spent stepping).
    """

    def __init__(self, window_s: float = 1.0, clock: Callable[[], float] = time.perf_counter):
        self.window_s = window_s
        self._clock = clock
        self._events: deque[tuple[float, float, float]] = deque()
        self._amount = self._cost = 0.0

    def add(self, amount: float = 1.0, cost: float = 0.0) -> None:
        now = self._clock()
        self._events.append((now, amount, cost))
        self._amount += amount
        self._cost += cost
        while len(self._events) > 2 and now - self._events[0][0] > self.window_s:
            _, a, c = self._events.popleft()
            self._amount -= a
            self._cost -= c

    def clear(self) -> None:
        self._events.clear()
        self._amount = self._cost = 0.0

    @property
    def rate(self) -> float:
        if len(self._events) < 2:
            return 0.0
        span = self._events[-1][0] - self._events[0][0]
        # the first event opens the window: what it counts happened before it
        return (self._amount - self._events[0][1]) / span if span > 0 else 0.0

    @property
    def ratio(self) -> float:
        return self._amount / self._cost if self._cost > 0 else 0.0


@dataclass(frozen=True)
class FrameSpan:
    """Frames counted between FrameMeter.start_span() and .span()."""

    frames: int
    seconds: float
    phase_ms: dict[str, float]  # mean milliseconds per frame

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    @property
    def other_ms(self) -> float:
        """What the phases leave of a frame: GL finishing, swapping, the event loop."""
        return 1e3 / self.fps - sum(self.phase_ms.values()) if self.frames else 0.0


class FrameMeter:
    """Counts drawn frames: a sliding frame rate, and spans for benchmarks."""

    def __init__(self, window_s: float = 1.0, clock: Callable[[], float] = time.perf_counter):
        self._clock = clock
        self._window = SlidingWindow(window_s, clock)
        self.frames = 0
        self._phases = dict.fromkeys(PHASES, 0.0)
        self._span_start: tuple[int, float, dict[str, float]] | None = None

    def frame(self, **phase_seconds: float) -> None:
        """One frame reached the screen; ``phase_seconds`` are its costs by phase."""
        self.frames += 1
        self._window.add(1.0)
        for name, seconds in phase_seconds.items():
            self._phases[name] = self._phases.get(name, 0.0) + seconds

    @property
    def rate(self) -> float:
        """Frames per second over the last second."""
        return self._window.rate

    def start_span(self) -> None:
        self._span_start = (self.frames, self._clock(), dict(self._phases))

    def span(self) -> FrameSpan:
        if self._span_start is None:
            raise RuntimeError("start_span() was not called")
        frames0, t0, phases0 = self._span_start
        n = self.frames - frames0
        ms = {k: 1e3 * (v - phases0.get(k, 0.0)) / max(n, 1) for k, v in self._phases.items()}
        return FrameSpan(frames=n, seconds=self._clock() - t0, phase_ms=ms)
