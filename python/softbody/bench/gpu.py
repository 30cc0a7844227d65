"""The GPU sweep: every CUDA variant at every grid size, and the small-grid call pattern.

Variants are the backends ``cuda`` (bit-exact) and ``cuda-fast``, each with every
``steps_per_pass`` the engine accepts and with the default (None, which the engine
resolves; records carry both). Each repeat is timed by CUDA events on ``sim.stream``
around ``sim.step(n)`` (the rate's clock) and by the host clock.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import partial

from .. import Config, Simulation, available_backends, steps_per_pass_options
from ..errors import BackendUnavailableError
from . import hardware
from .measure import EventClock, summarise, timed_call
from .sweeps import Run, Size, asked, engine_point, free_memory, skip, time_points

GPU_SIZES: tuple[Size, ...] = tuple((n, n) for n in (64, 128, 256, 512, 1024, 2048, 4096, 8192))
GPU_BACKENDS = ("cuda", "cuda-fast")
#: The call pattern of a user on a small grid (issue 10): a fresh simulation, one
#: warm-up call, then CALLS calls of step(CALL_STEPS), each timed on its own.
CALL_SIZES, CALL_STEPS, CALLS = (64, 256), 2000, 5


def unavailable_reason(backends: Iterable[str]) -> str | None:
    """Why one of ``backends`` cannot run here (the Simulation API's words), or None."""
    have = available_backends()
    for backend in backends:
        if backend not in have:
            try:
                Simulation(Config(rows=2, cols=2), backend=backend)
            except BackendUnavailableError as exc:
                return str(exc)
            return f"backend {backend!r} is not available here"
    return None


def variants(backend: str) -> list[int | None]:
    return [None, *steps_per_pass_options(backend)]


def call_pattern(config: Config, backend: str, n: int) -> dict:
    """µs per step of each call of step(CALL_STEPS) on a fresh n x n simulation."""
    sim = Simulation(config.replace(rows=n, cols=n), backend=backend)
    events = EventClock(sim.stream) if sim.stream is not None else None
    times = [timed_call(partial(sim.step, CALL_STEPS), events) for _ in range(1 + CALLS)]
    host_us = [1e6 * h / CALL_STEPS for h, _ in times]
    rec = {"backend": sim.backend, "steps_per_pass": sim.steps_per_pass, "rows": n, "cols": n}
    rec |= {"steps_per_call": CALL_STEPS, "warmup_us_per_step": host_us[0]}
    rec |= {"us_per_step": host_us[1:], "max_us_per_step": max(host_us[1:])}
    if events is not None:
        rec["event_us_per_step"] = [1e6 * e / CALL_STEPS for _, e in times[1:]]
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
    reason = unavailable_reason(backends)
    if reason is not None:
        raise BackendUnavailableError(reason)
    run, sizes = Run(**settings), list(sizes)
    table = {b: variants(b) for b in backends}
    doc = run.document("gpu", sizes=sizes, backends=backends, steps_per_pass=table)
    copy = hardware.device_copy_bandwidth(copy_bytes) if bandwidth else None
    doc["bandwidth"]["device_copy"] = copy
    points = [
        (
            f"{b} {r}x{c} steps_per_pass={asked(k)}",
            engine_point(
                partial(Simulation, run.grid(r, c), b, steps_per_pass=k),
                events=True,
                steps_per_pass_asked=k,
                copy_gbps=copy and copy["gbps"],
            ),
        )
        for r, c in sizes
        for b in backends
        for k in table[b]
    ]
    time_points(run, doc, "bench gpu", points)
    doc["calls"] = []
    for b in backends if calls else ():
        for n in CALL_SIZES:
            try:
                doc["calls"].append(call_pattern(run.config, b, n))
            except (MemoryError, RuntimeError, ValueError) as exc:
                skip(doc, f"{b} {n}x{n} call pattern", exc)
            finally:
                free_memory()
    return doc
