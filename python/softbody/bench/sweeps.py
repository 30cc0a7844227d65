"""The sweeps' shared loop and the CPU, NumPy-baseline, terms, graphics and ensemble sweeps,
each driving its engine through the public API (the baseline through Simulation's members)."""

from __future__ import annotations

import gc
import os
import sys
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from itertools import product
from types import SimpleNamespace
from typing import Any, cast

from .. import Config, Ensemble, Simulation, available_backends
from ..errors import ConfigError
from ..machine import available_cpus
from . import hardware, measure
from .baseline_numpy import NumpyCloth
from .results import BYTES_PER_POINT_STEP, new_document, rates

Size = tuple[int, int]

CPU_SIZES: tuple[Size, ...] = tuple((n, n) for n in (64, 128, 256, 512, 1024, 2048, 4096))
GRAPHICS_SIZES: tuple[Size, ...] = ((64, 64), (256, 256), (1024, 1024))
SUBSTEPS = (1, 10)
#: What a failing point raises (CuPy's out-of-memory is a MemoryError): it is skipped.
RECOVERABLE = (MemoryError, RuntimeError, ValueError)
GRAPHICS_MODES = ("physics", "readback", "draw")
TERMS_SIZES: tuple[Size, ...] = ((256, 256), (1024, 1024))
ENSEMBLE_SIZES: tuple[Size, ...] = ((256, 32), (64, 128))  # (B, N): B cloths of N x N
TERMS = ("none", "shear", "bend", "tearing", "wind", "floor", "circles", "all")


def parse_sizes(text: str) -> list[Size]:
    """``"64,128,256x512"`` or the doubling range ``"64..4096"`` -> [(rows, cols), ...]."""
    sizes: list[Size] = []
    try:
        for item in filter(None, (s.strip() for s in text.split(","))):
            lo, dots, hi = item.partition("..")
            rows, _, cols = item.partition("x")
            if dots and 1 <= int(lo) <= int(hi):
                sizes += [(int(lo) << e,) * 2 for e in range((int(hi) // int(lo)).bit_length())]
            else:
                sizes.append((int(rows), int(cols or rows)))
    except ValueError:
        sizes = []
    if not sizes or min(min(s) for s in sizes) < 1:
        raise ConfigError("sizes", text, "N, RxC or low..high (doubling), comma-separated")
    return sizes


def parse_threads(text: str | Iterable, cores: int) -> list[int]:
    """``"1,1x,2x,4x"`` (``Nx`` = N per core, ``cores`` = 1x) -> sorted distinct counts."""
    items = text.split(",") if isinstance(text, str) else map(str, text)
    items = [i.strip().replace("cores", "1x") for i in items]
    try:
        counts = [cores * int(i[:-1]) if i.endswith("x") else int(i) for i in items]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1:
        raise ConfigError("threads", text, "positive integers, 'cores' or Nx (N x cores)")
    return sorted(set(counts))


def parse_terms(text: str | Iterable[str]) -> list[str]:
    """``"none,shear,all"`` -> the names, each one of :data:`TERMS`."""
    names = [t.strip() for t in (text.split(",") if isinstance(text, str) else text)]
    if not names or not set(names) <= set(TERMS):
        raise ConfigError("terms", ",".join(names), f"some of {', '.join(TERMS)}")
    return names


@dataclass
class Run:
    """What every sweep shares: the Config, the timing options and the machine stamp."""

    config: Config = field(default_factory=Config)
    units: int | None = None  # steps (frames) per timed repeat; None: calibrated
    repeats: int = measure.REPEATS
    min_repeat_s: float = measure.MIN_REPEAT_S
    warmup_s: float = measure.WARMUP_S
    label: str | None = None
    progress: bool = True
    machine: dict | None = None

    def timing(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("units", "repeats", "min_repeat_s", "warmup_s")}

    def document(self, kind: str, skipped: Iterable[dict] = (), **parameters) -> dict:
        params = {"config": self.config.to_dict(), **self.timing(), **parameters}
        params["bytes_per_point_step"] = BYTES_PER_POINT_STEP
        machine = self.machine or hardware.describe_machine()
        return new_document(kind, params, machine, self.label) | {"skipped": list(skipped)}

    def grid(self, rows: int, cols: int) -> Config:
        return self.config.replace(rows=rows, cols=cols)


def point_record(sim, timing: measure.Timing, **fields) -> dict:
    """A record: what ran, its timing statistics and the derived rates (``timing.units``
    are steps, or graphics frames of ``substeps`` steps: point-steps/s counts steps)."""
    rows, cols = sim.shape
    steps = timing.units * fields.get("substeps", 1)
    times = timing.event_s or timing.host_s  # CUDA events where there are any
    st, work = measure.summarise(times), rows * cols * steps  # point-steps a repeat
    warm = timing.warmup_units * steps // timing.units
    rec = {"backend": sim.backend, "threads": sim.threads, "steps_per_pass": sim.steps_per_pass}
    rec |= fields | {"rows": rows, "cols": cols, "points": rows * cols, "steps": steps}
    rec |= {"repeats": len(times), "warmup_steps": warm, "times_s": times}
    rec |= {"clock": "host" if timing.event_s is None else "cuda-events", **st}
    rec |= rates(work, steps, st["median_s"], st["min_s"], st["max_s"]) | {"resets": timing.resets}
    if timing.event_s is not None:
        rec["host_times_s"] = timing.host_s
        rec["host_median_s"] = measure.summarise(timing.host_s)["median_s"]
    if "substeps" in fields:
        rec |= {"frames": timing.units, "fps": timing.units / st["median_s"]}
    return rec


def engine_point(make: Callable[[], Any], events: bool = False, **fields):
    """A point that times ``sim.step(n)`` of ``make()`` (with CUDA events if ``events``)."""

    @contextmanager
    def point():
        sim = make()
        yield sim, sim.step, (sim.stream if events else None), fields

    return point


def attempt(doc: dict, what: str, make: Callable[[], dict], errors=RECOVERABLE) -> dict | None:
    """``make()``, or None with ``what`` skipped in ``doc`` for the reason it failed."""
    try:
        return make()
    except errors as exc:
        doc["skipped"].append({"what": what, "reason": f"{type(exc).__name__}: {exc}"})
        print(f"skipped {what}: {doc['skipped'][-1]['reason']}", file=sys.stderr)
        return None
    finally:  # the point's grid goes before the next point's is made
        gc.collect()
        if "cupy" in sys.modules:
            sys.modules["cupy"].get_default_memory_pool().free_all_blocks()


def time_points(run: Run, doc: dict, points: list, errors=RECOVERABLE) -> dict:
    """Time each ``(what, point)`` into ``doc`` (returned), skipping one that fails;
    ``point()`` is a context giving ``(sim, advance, stream, fields)``."""

    def record(point) -> dict:
        with point() as (sim, advance, stream, fields):
            timing = measure.measure(advance, reset=sim.reset, stream=stream, **run.timing())
            return point_record(sim, timing, **fields)

    for i, (what, point) in enumerate(points, 1):
        if rec := attempt(doc, what, partial(record, point), errors):
            doc["records"].append(rec)
            if run.progress:  # a line a point: readable in logs, unlike a redrawn bar
                rate = f"{rec['point_steps_per_s'] / 1e6:,.1f} M point-steps/s"
                print(f"bench {doc['kind']} {i}/{len(points)} {what}: {rate}", file=sys.stderr)
    return doc


def cpu_sweep(
    sizes: Iterable[Size] = CPU_SIZES,
    threads: str | Iterable[int] = "1,1x,2x,4x",
    *,
    steps_per_pass: Iterable[int | None] = (None,),
    bandwidth: bool = True,
    copy_bytes: int = hardware.HOST_COPY_BYTES,
    cores: int | None = None,
    **settings,
) -> dict:
    """The CPU engine at every grid size, thread count (default: 1, one per core, 2x and 4x
    cores) and temporal-blocking depth (default: the engine's)."""
    run, cores = Run(**settings), cores or available_cpus()
    sizes, depths, counts = list(sizes), list(steps_per_pass), parse_threads(threads, cores)
    doc = run.document("cpu", sizes=sizes, threads=counts, cores=cores, steps_per_pass=depths)
    copy = hardware.host_bandwidth(cores, copy_bytes) if bandwidth else None
    doc["bandwidth"]["host_copy"] = copy

    def point(r: int, c: int, t: int, k: int | None):
        make = partial(Simulation, run.grid(r, c), "cpu", threads=t, steps_per_pass=k)
        timed = engine_point(make, steps_per_pass_asked=k, copy_gbps=copy and copy["gbps"])
        return f"cpu {r}x{c} threads={t} K={k or 'default'}", timed

    return time_points(run, doc, [point(*s, t, k) for s, t, k in product(sizes, counts, depths)])


def baseline_sweep(sizes: Iterable[Size] = CPU_SIZES, **settings) -> dict:
    """The plain NumPy step at every grid size (one thread, as NumPy runs)."""
    run, sizes = Run(**settings), list(sizes)
    doc = run.document("baseline", sizes=sizes)
    point = {(r, c): engine_point(partial(NumpyCloth, run.grid(r, c))) for r, c in sizes}
    return time_points(run, doc, [(f"numpy {r}x{c}", p) for (r, c), p in point.items()])


def split_backends(backends: Iterable[str] | None) -> tuple[list[str], list[dict]]:
    """The backends asked for (default: cpu, cuda) that run here; a skipped entry per other."""
    wanted, have = list(backends or ("cpu", "cuda")), available_backends()
    absent = [{"what": f"backend {b}", "reason": "not available"} for b in wanted if b not in have]
    return [b for b in wanted if b in have], absent


def term_settings(cfg: Config) -> dict[str, dict]:
    """The Config fields that switch each term beyond the specification on, for a grid
    of cfg's size ("none": the specification's model, "all": every term at once).
    Obstacles lie where the hanging cloth is (their cost is per point, contact or not)."""
    h, w = cfg.rows * cfg.spacing, cfg.cols * cfg.spacing
    circles = tuple((w * (i + 1) / 5, -h / 2, max(h, w) / 12) for i in range(4))
    one: dict[str, dict[str, object]] = {
        "shear": {"shear_coeff": cfg.spring_coeff / 2},
        "bend": {"bend_coeff": cfg.spring_coeff / 5},
        "tearing": {"tear_strain": 1.0},
        "wind": {"wind_velocity": (3.0, 0.0), "wind_drag": cfg.damping_coeff / 5},
        "floor": {"floor": -0.9 * h},
        "circles": {"circles": circles},
    }
    return {"none": {}, **one, "all": {k: v for d in one.values() for k, v in d.items()}}


def terms_sweep(
    sizes: Iterable[Size] = TERMS_SIZES,
    *,
    backends: Iterable[str] | None = None,
    terms: Iterable[str] = TERMS,
    threads: int | None = None,
    **settings,
) -> dict:
    """The cost of each term beyond the specification: every term alone and all at once
    beside the specification's model, on every backend, at each grid size. A backend
    that cannot run a term is skipped, saying why."""
    run, sizes, terms = Run(**settings), list(sizes), parse_terms(terms)
    used, absent = split_backends(backends)
    params = {"sizes": sizes, "backends": used, "terms": terms, "threads": threads}
    doc = run.document("terms", absent, **params)

    def point(backend: str, r: int, c: int, term: str):
        cfg = run.grid(r, c)
        cfg = cfg.replace(**term_settings(cfg)[term])
        make = partial(Simulation, cfg, backend, threads=threads if backend == "cpu" else None)
        return f"{backend} {r}x{c} {term}", engine_point(make, events=backend != "cpu", terms=term)

    return time_points(run, doc, [point(b, *s, t) for b, s, t in product(used, sizes, terms)])


def graphics_sweep(
    sizes: Iterable[Size] = GRAPHICS_SIZES,
    *,
    backends: Iterable[str] | None = None,
    substeps: Iterable[int] = SUBSTEPS,
    modes: Iterable[str] = GRAPHICS_MODES,
    threads: int | None = None,
    viewport: tuple[int, int] = (800, 800),
    **settings,
) -> dict:
    """Frames of ``substeps`` steps each on every backend: ``physics`` (steps only),
    ``readback`` (then the positions copied to the host) and ``draw`` (then one frame
    rendered offscreen; skipped, saying why, where no renderer can run)."""
    from . import graphics

    run, sizes, substeps = Run(**settings), list(sizes), list(substeps)
    modes = [m for m in GRAPHICS_MODES if m in set(modes)]
    factory, why = graphics.find_offscreen_renderer() if "draw" in modes else (None, None)
    if factory is None and "draw" in modes:
        modes.remove("draw")
        print(f"bench graphics: not drawing: {why}", file=sys.stderr)
    used, absent = split_backends(backends)
    params = {"sizes": sizes, "backends": used, "substeps": substeps, "modes": modes}
    params |= {"threads": threads, "viewport": list(viewport)}
    absent += [{"what": "mode draw", "reason": why}] if why else []
    doc = run.document("graphics", absent, **params, qt_platform=os.environ.get("QT_QPA_PLATFORM"))

    @contextmanager
    def frame_point(backend: str, size: Size, k: int, mode: str):
        sim = Simulation(run.grid(*size), backend, threads=threads if backend == "cpu" else None)
        width, height = viewport
        renderer = factory(sim, width=width, height=height) if factory and mode == "draw" else None
        try:
            gl = getattr(renderer, "gl_renderer", None)
            fields = {"mode": mode, "substeps": k, "gl_renderer": gl}
            yield sim, graphics.frame_function(sim, k, mode, renderer), None, fields
        finally:
            getattr(renderer, "close", lambda: None)()

    combos = product(used, sizes, substeps, modes)
    name = "{} {}x{} substeps={} {}".format
    points = [(name(b, *s, k, m), partial(frame_point, b, s, k, m)) for b, s, k, m in combos]
    return time_points(run, doc, points, errors=Exception)  # GL/Qt: skip the point


def ensemble_sweep(sizes=ENSEMBLE_SIZES, threads: int = 2, backend="cpu", **settings) -> dict:
    """``softbody.Ensemble`` of B cloths of N² (``sizes``: (B, N)) against ``for s in sims:
    s.step(n)`` with one n on ``threads`` threads; on a GPU ``backend`` the ensemble alone."""
    run, sizes, cpu = Run(**settings), list(sizes), backend == "cpu"
    doc = run.document("ensemble", sizes=sizes, threads=threads, backend=backend)
    doc["ratios"] = []
    for b, n in sizes:
        cfgs = [run.grid(n, n).replace(seed=i) for i in range(b)]
        sims = [Simulation(c, threads=threads) for c in cfgs] if cpu else []
        ens, units, rate = Ensemble(cfgs, backend, threads), run.units, {}
        ran = SimpleNamespace(backend=backend, threads=ens.threads, steps_per_pass=None)
        ran.shape, loop = (b * n, n), lambda k, sims=sims: [s.step(k) for s in sims]
        for mode, step in (("ensemble", ens.step), ("loop", loop))[: 1 + cpu]:
            timing = measure.measure(step, **cast(dict, run.timing() | {"units": units}))
            units = timing.units  # the loop runs the ensemble's n
            rec = point_record(ran, timing, mode=mode, members=b)
            doc["records"].append(rec | {"rows": n, "cols": n})
            rate[mode] = rec["point_steps_per_s"]
        q = {"members": b, "rows": n, "cols": n, "steps": units}
        doc["ratios"] += [q | {"ratio": rate["ensemble"] / rate["loop"]}] if cpu else []
    return doc
