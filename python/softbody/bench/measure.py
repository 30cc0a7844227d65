"""Timing: the one statistics summary, CUDA-event clocks, and one calibrated point."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError, SimulationDiverged

MIN_REPEAT_S = 0.2  # each timed repeat runs at least this long
WARMUP_S = 0.2  # untimed running before the first timed repeat
#: Untimed calls at the chosen length, at least: the first may still capture CUDA graphs.
WARMUP_CALLS = 2
REPEATS = 5
MAX_UNITS = 10_000_000  # cap on steps (or frames) per repeat
MAX_RESETS = 3  # divergences tolerated per point before giving up


def summarise(samples, unit: str = "s") -> dict[str, float]:
    """Median, quartiles, min, max and the relative spread ((max - min) / median)."""
    x = np.asarray(samples, dtype=np.float64)
    q1, med, q3 = (float(v) for v in np.percentile(x, [25, 50, 75]))
    lo, hi = float(x.min()), float(x.max())
    stats = {"median": med, "q1": q1, "q3": q3, "min": lo, "max": hi}
    spread = (hi - lo) / med if med else 0.0
    return {f"{k}_{unit}": v for k, v in stats.items()} | {"spread": spread}


def timed_call(run: Callable[[], object], stream=None) -> tuple[float, float | None]:
    """(host seconds, seconds by CUDA events on ``stream`` or None) of one ``run()``."""
    if stream is None:
        t0 = time.perf_counter()
        run()
        return time.perf_counter() - t0, None
    import cupy  # type: ignore[import-not-found, import-untyped]

    start, stop = cupy.cuda.Event(), cupy.cuda.Event()
    t0 = time.perf_counter()
    start.record(stream)
    run()
    stop.record(stream)
    stop.synchronize()  # the host waits for the stream to get here
    return time.perf_counter() - t0, cupy.cuda.get_elapsed_time(start, stop) / 1e3


class Timing(NamedTuple):
    """Per-repeat host (and, on CUDA, event) times of ``units`` steps (or frames) each."""

    units: int
    warmup_units: int
    host_s: list[float]
    event_s: list[float] | None  # the clock a rate is computed from, where there is one
    resets: int = 0


def measure(
    run: Callable[[int], object],
    *,
    units: int | None = None,
    repeats: int = REPEATS,
    min_repeat_s: float = MIN_REPEAT_S,
    warmup_s: float = WARMUP_S,
    reset: Callable[[], None] | None = None,
    stream=None,
) -> Timing:
    """Time ``run(n)``, which advances n steps (or frames) and returns with them done: n
    is ``units``, or else chosen so that one repeat takes at least ``min_repeat_s``. A run
    that diverges is run again after ``reset()``; with a CUDA ``stream``, each repeat is
    also timed by events on it."""
    if repeats < 1:
        raise ConfigError("repeats", repeats, "at least 1")
    resets = 0

    def timed(n: int) -> tuple[float, float | None]:
        nonlocal resets
        while True:
            try:
                return timed_call(lambda: run(n), stream)
            except SimulationDiverged:
                if reset is None or resets >= MAX_RESETS:
                    raise
                resets += 1
                reset()

    def length(n: int, t: float) -> int:  # units for a repeat of min_repeat_s, with margin
        return min(MAX_UNITS, max(1, math.ceil(1.1 * min_repeat_s * n / max(t, 1e-9))))

    spent = timed(1)[0]  # one-off costs: kernel compilation, thread-pool start, first touch
    n, t = 1, timed(1)[0]
    warm, spent, calibrate = 2, spent + t, units is None
    while calibrate and t < min_repeat_s / 4 and n < MAX_UNITS:
        n = min(MAX_UNITS, n * min(16, max(2, math.ceil(min_repeat_s / 4 / max(t, 1e-7)))))
        t = timed(n)[0]
        warm, spent = warm + n, spent + t
    size, calls = length(n, t) if units is None else units, 0
    while calls < WARMUP_CALLS or spent < warmup_s:  # warm up at the chosen length
        t = timed(size)[0]
        warm, spent, calls = warm + size, spent + t, calls + 1
        if calibrate and t < 0.8 * min_repeat_s and size < MAX_UNITS:  # warm runs faster
            size, calls = length(size, t), 0
    pairs = [timed(size) for _ in range(repeats)]
    event_s = [e for _, e in pairs if e is not None] if stream is not None else None
    return Timing(size, warm, [h for h, _ in pairs], event_s, resets)
