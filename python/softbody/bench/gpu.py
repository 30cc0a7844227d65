"""The GPU sweep: every CUDA variant (``cuda``, ``cuda-fast`` x the default and each
``steps_per_pass``) at every size, timed by CUDA events on ``sim.stream`` and the host
clock; and the small-grid call pattern."""

from __future__ import annotations

from collections.abc import Iterable
from functools import partial

from .. import Config, Simulation, steps_per_pass_options
from . import hardware
from .measure import summarise, timed_call
from .sweeps import Run, Size, attempt, engine_point, time_points

GPU_SIZES: tuple[Size, ...] = tuple((n, n) for n in (64, 128, 256, 512, 1024, 2048, 4096, 8192))
GPU_BACKENDS = ("cuda", "cuda-fast")
#: A user's calls on a small fresh grid: one warm-up, then CALLS of step(CALL_STEPS), each timed.
CALL_SIZES, CALL_STEPS, CALLS = (64, 256), 2000, 5


def variants(backend: str) -> list[int | None]:
    return [None, *steps_per_pass_options(backend)]


def call_pattern(config: Config, backend: str, n: int) -> dict:
    """µs per step of each call of step(CALL_STEPS) on a fresh n x n simulation."""
    sim = Simulation(config.replace(rows=n, cols=n), backend=backend)
    times = [timed_call(partial(sim.step, CALL_STEPS), sim.stream) for _ in range(1 + CALLS)]
    host_us = [1e6 * h / CALL_STEPS for h, _ in times]
    rec = {"backend": sim.backend, "steps_per_pass": sim.steps_per_pass, "rows": n, "cols": n}
    rec |= {"steps_per_call": CALL_STEPS, "warmup_us_per_step": host_us[0]}
    rec["us_per_step"] = host_us[1:]
    if sim.stream is not None:
        rec["event_us_per_step"] = [1e6 * e / CALL_STEPS for _, e in times[1:] if e is not None]
    return rec | summarise(host_us[1:], unit="us")


def gpu_sweep(
    sizes: Iterable[Size] = GPU_SIZES,
    *,
    backends: Iterable[str] = GPU_BACKENDS,
    bandwidth: bool = True,
    copy_bytes: int = hardware.DEVICE_COPY_BYTES,
    calls: bool = True,
    **settings,
) -> dict:
    """Every variant of ``backends`` at every size, plus the call pattern on the small
    grids; raises BackendUnavailableError where one of them cannot run."""
    backends = list(backends)
    for b in backends:  # says why where one cannot run
        Simulation(Config(rows=2, cols=2), backend=b)
    run, sizes = Run(**settings), list(sizes)
    table = {b: variants(b) for b in backends}
    doc = run.document("gpu", sizes=sizes, backends=backends, steps_per_pass=table)
    copy = hardware.device_copy_bandwidth(copy_bytes) if bandwidth else None
    doc["bandwidth"]["device_copy"] = copy

    def point(r: int, c: int, b: str, k: int | None):
        make = partial(Simulation, run.grid(r, c), b, steps_per_pass=k)
        timed = engine_point(make, True, steps_per_pass_asked=k, copy_gbps=copy and copy["gbps"])
        return f"{b} {r}x{c} steps_per_pass={k or 'default'}", timed

    points = [point(*s, b, k) for s in sizes for b in backends for k in table[b]]
    time_points(run, doc, points, errors=Exception)  # a variant must not sink the run
    doc["calls"] = []
    for b, n in [(b, n) for b in backends for n in CALL_SIZES] if calls else []:
        pattern = partial(call_pattern, run.config, b, n)
        if rec := attempt(doc, f"{b} {n}x{n} call pattern", pattern, errors=Exception):
            doc["calls"].append(rec)
    return doc
