"""Timing one benchmark point: warm-up, calibrated repeats, median and spread."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import SimulationDiverged

MIN_REPEAT_S = 0.2  # each timed repeat runs at least this long
WARMUP_S = 0.2  # untimed running before the first timed repeat
REPEATS = 5
MAX_UNITS = 10_000_000  # cap on steps (or frames) per repeat
MAX_RESETS = 3  # divergences tolerated per point before giving up


@dataclass
class Timing:
    """Per-repeat wall times of ``units`` steps (or frames) each."""

    units: int
    warmup_units: int
    times_s: list[float]
    resets: int = 0
    stats: dict[str, float] = field(init=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=np.float64)
        q1, median, q3 = np.percentile(t, [25, 50, 75])
        self.stats = {
            "median_s": float(median),
            "min_s": float(t.min()),
            "max_s": float(t.max()),
            "q1_s": float(q1),
            "q3_s": float(q3),
        }


def measure(
    run: Callable[[int], None],
    *,
    units: int | None = None,
    repeats: int = REPEATS,
    min_repeat_s: float = MIN_REPEAT_S,
    warmup_s: float = WARMUP_S,
    sync: Callable[[], None] | None = None,
    reset: Callable[[], None] | None = None,
) -> Timing:
    """Time ``run(n)``, which advances n steps (or frames) and may return before the device.

    ``sync`` waits for the device; it is called before every clock read. With ``units``
    unset, n is chosen so that one repeat takes at least ``min_repeat_s``. ``reset``
    puts the state back when a run diverges (the repeat is then run again).
    """
    if repeats < 1:
        raise ValueError(f"repeats={repeats} must be at least 1")
    resets = 0

    def timed(n: int) -> float:
        nonlocal resets
        while True:
            start = time.perf_counter()
            try:
                run(n)
                if sync is not None:
                    sync()
            except SimulationDiverged:
                if reset is None or resets >= MAX_RESETS:
                    raise
                resets += 1
                reset()
                continue
            return time.perf_counter() - start

    calibrate = units is None
    warm = 1
    spent = timed(1)  # one-off costs: kernel compilation, thread-pool start, first touch
    if units is None:
        n, t = 1, timed(1)
        warm += 1
        spent += t
        while t < min_repeat_s / 4 and n < MAX_UNITS:
            grow = min(16, max(2, math.ceil(min_repeat_s / 4 / max(t, 1e-7))))
            n = min(MAX_UNITS, n * grow)
            t = timed(n)
            warm += n
            spent += t
        units = min(MAX_UNITS, max(1, math.ceil(1.1 * min_repeat_s * n / max(t, 1e-9))))
    while True:  # warm up at the chosen size; re-calibrate if the warm machine is faster
        t = timed(units)
        warm += units
        spent += t
        if calibrate and t < 0.8 * min_repeat_s and units < MAX_UNITS:
            units = min(MAX_UNITS, math.ceil(1.1 * min_repeat_s * units / max(t, 1e-9)))
            continue
        if spent >= warmup_s:
            break
    times = [timed(units) for _ in range(repeats)]
    return Timing(units=units, warmup_units=warm, times_s=times, resets=resets)
