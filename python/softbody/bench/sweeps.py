"""The sweeps: CPU threads x grid sizes, GPU grid sizes, the NumPy baseline, graphics.

Every engine is driven through the one ``softbody.Simulation`` API (the baseline
through its own class with the same methods); nothing here imports a backend.
"""

from __future__ import annotations

import gc
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from functools import partial

from .. import Config, Simulation, available_backends
from ..errors import BackendUnavailableError
from . import hardware, measure
from .baseline_numpy import NumpyCloth
from .results import BYTES_PER_POINT_STEP, new_document

Size = tuple[int, int]

DEFAULT_CPU_SIZES: tuple[Size, ...] = tuple((n, n) for n in (64, 128, 256, 512, 1024, 2048, 4096))
DEFAULT_GPU_SIZES: tuple[Size, ...] = tuple(
    (n, n) for n in (64, 128, 256, 512, 1024, 2048, 4096, 8192)
)
DEFAULT_BASELINE_SIZES: tuple[Size, ...] = DEFAULT_CPU_SIZES
DEFAULT_GRAPHICS_SIZES: tuple[Size, ...] = ((64, 64), (256, 256), (1024, 1024))
DEFAULT_SUBSTEPS: tuple[int, ...] = (1, 10)
DEFAULT_THREADS = ("1", "1x", "2x", "4x")  # 1, cores, 2 x cores, 4 x cores
GRAPHICS_MODES = ("physics", "readback", "draw")


# --- parsing the command line's lists ---------------------------------------------------
def parse_sizes(text: str) -> list[Size]:
    """``"64,128,256x512"`` or the power-of-two range ``"64..4096"`` -> [(rows, cols), ...]."""
    sizes: list[Size] = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        if ".." in item:
            lo, hi = (int(s) for s in item.split(".."))
            if lo < 1 or hi < lo:
                raise ValueError(f"size range {item!r} must be low..high with 1 <= low <= high")
            n = lo
            while n <= hi:
                sizes.append((n, n))
                n *= 2
        elif "x" in item:
            rows, cols = (int(s) for s in item.split("x"))
            sizes.append((rows, cols))
        else:
            sizes.append((int(item), int(item)))
    if not sizes:
        raise ValueError(f"no grid sizes in {text!r}")
    return sizes


def parse_threads(text: str | Sequence[str], cores: int) -> list[int]:
    """``"1,1x,2x,4x"`` (``Nx`` = N per core; ``cores`` = 1x) -> sorted distinct counts."""
    items = text.split(",") if isinstance(text, str) else list(text)
    counts = []
    for item in (s.strip() for s in items):
        if item == "cores":
            counts.append(cores)
        elif item.endswith("x"):
            counts.append(int(item[:-1]) * cores)
        else:
            counts.append(int(item))
    if not counts or min(counts) < 1:
        raise ValueError(f"thread counts {text!r} must be positive")
    return sorted(set(counts))


# --- one point ----------------------------------------------------------------------
def point_record(rows: int, cols: int, timing: measure.Timing, **fields) -> dict:
    """A record: what ran, its timing statistics and the derived rates.

    ``units`` are steps for the step sweeps and frames (of ``substeps`` steps each)
    for the graphics sweep; point-steps/s always counts steps.
    """
    st = timing.stats
    substeps = fields.get("substeps", 1)
    point_steps = rows * cols * timing.units * substeps
    rec = {
        **fields,
        "rows": rows,
        "cols": cols,
        "points": rows * cols,
        "steps": timing.units * substeps,
        "repeats": len(timing.times_s),
        "warmup_steps": timing.warmup_units * substeps,
        "times_s": timing.times_s,
        **st,
        "step_s": st["median_s"] / (timing.units * substeps),
        "point_steps_per_s": point_steps / st["median_s"],
        "point_steps_per_s_min": point_steps / st["max_s"],
        "point_steps_per_s_max": point_steps / st["min_s"],
        "effective_gbps": point_steps * BYTES_PER_POINT_STEP / st["median_s"] / 1e9,
        "resets": timing.resets,
    }
    if "substeps" in fields:
        rec["frames"] = timing.units
        rec["fps"] = timing.units / st["median_s"]
    return rec


def _cuda_sync() -> None:
    import cupy

    cupy.cuda.Device().synchronize()


def _sync_for(backend: str) -> Callable[[], None] | None:
    return _cuda_sync if backend.startswith("cuda") else None


def time_simulation(sim, timing_opts: dict) -> measure.Timing:
    """Time ``sim.step(n)`` (a Simulation or the baseline)."""
    return measure.measure(
        sim.step, sync=_sync_for(getattr(sim, "backend", "cpu")), reset=sim.reset, **timing_opts
    )


# --- progress -------------------------------------------------------------------------
def _progress(items: list, desc: str, enabled: bool):
    if not enabled:
        return _Quiet(items)
    try:
        from tqdm import tqdm
    except ImportError:
        return _Plain(items, desc)
    return tqdm(items, desc=desc, unit="point", file=sys.stderr, dynamic_ncols=True)


class _Quiet:
    def __init__(self, items):
        self._items = items

    def __iter__(self):
        return iter(self._items)

    def set_postfix_str(self, text: str) -> None:
        pass

    def write(self, text: str) -> None:
        print(text, file=sys.stderr)


class _Plain(_Quiet):
    """Progress lines without tqdm (it lives in the ``bench`` extra)."""

    def __init__(self, items, desc: str):
        super().__init__(items)
        self._desc = desc
        self._i = 0

    def __iter__(self):
        for i, item in enumerate(self._items, 1):
            self._i = i
            yield item

    def set_postfix_str(self, text: str) -> None:
        print(f"{self._desc} {self._i}/{len(self._items)}: {text}", file=sys.stderr)


def _skip(doc: dict, bar, what: str, exc: BaseException) -> None:
    reason = f"{type(exc).__name__}: {exc}"
    doc["skipped"].append({"what": what, "reason": reason})
    bar.write(f"skipped {what}: {reason}")


# --- the sweeps -------------------------------------------------------------------------
def _timing_opts(steps, repeats, min_repeat_s, warmup_s) -> dict:
    return {
        "units": steps,
        "repeats": repeats,
        "min_repeat_s": min_repeat_s,
        "warmup_s": warmup_s,
    }


def _parameters(config: Config, timing_opts: dict, **extra) -> dict:
    return {
        "config": config.to_dict(),
        "steps": timing_opts["units"],
        "repeats": timing_opts["repeats"],
        "min_repeat_s": timing_opts["min_repeat_s"],
        "warmup_s": timing_opts["warmup_s"],
        "bytes_per_point_step": BYTES_PER_POINT_STEP,
        **extra,
    }


def _time_points(doc: dict, desc: str, progress: bool, opts: dict, points: list) -> None:
    """Time each point ``(what, (rows, cols), make_sim, describe)`` into ``doc``.

    ``describe(sim)`` gives the record's identifying fields; a point that fails (out of
    memory, diverging past its resets, a backend error) is skipped with its reason.
    """
    bar = _progress(points, desc, progress)
    for what, (rows, cols), make_sim, describe in bar:
        sim = None
        try:
            sim = make_sim()
            timing = time_simulation(sim, opts)
            rec = point_record(rows, cols, timing, **describe(sim), threads=sim.threads)
        except (MemoryError, RuntimeError, ValueError) as exc:  # CuPy's OOM is a MemoryError
            _skip(doc, bar, what, exc)
            continue
        finally:
            sim = None
            _free()
        doc["records"].append(rec)
        bar.set_postfix_str(f"{what}: {rec['point_steps_per_s'] / 1e6:,.1f} Mpt-steps/s")


def _cpu_fields(sim) -> dict:
    return {"backend": "cpu"}


def _cuda_fields(sim) -> dict:
    # what the default engine runs (read only; benches/gpu_bench.py sweeps the variants)
    return {
        "backend": sim.backend,
        "engine_mode": getattr(sim.engine, "mode", None),
        "steps_per_pass": getattr(sim.engine, "steps_per_pass", None),
    }


def _baseline_fields(sim) -> dict:
    return {"backend": "numpy"}


def _free() -> None:
    gc.collect()
    if "cupy" in sys.modules:
        sys.modules["cupy"].get_default_memory_pool().free_all_blocks()


def cpu_sweep(
    sizes: Iterable[Size] = DEFAULT_CPU_SIZES,
    threads: Iterable[int] | None = None,
    *,
    config: Config | None = None,
    steps: int | None = None,
    repeats: int = measure.REPEATS,
    min_repeat_s: float = measure.MIN_REPEAT_S,
    warmup_s: float = measure.WARMUP_S,
    bandwidth: bool = True,
    copy_bytes: int = hardware.COPY_BYTES,
    cores: int | None = None,
    label: str | None = None,
    progress: bool = True,
    machine: dict | None = None,
) -> dict:
    """The CPU engine at every grid size and thread count (default 1, cores, 2x, 4x)."""
    cores = cores or hardware.available_cores()
    thread_list = parse_threads(DEFAULT_THREADS, cores) if threads is None else list(threads)
    sizes = list(sizes)
    base = config or Config()
    opts = _timing_opts(steps, repeats, min_repeat_s, warmup_s)
    doc = new_document(
        "cpu",
        _parameters(base, opts, sizes=sizes, threads=thread_list, cores=cores),
        machine or hardware.describe_machine(),
        label,
    )
    if bandwidth:
        doc["bandwidth"]["host_copy"] = hardware.host_bandwidth(cores, copy_bytes)
    points = [
        (
            f"cpu {rows}x{cols} threads={t}",
            (rows, cols),
            partial(Simulation, base.replace(rows=rows, cols=cols), backend="cpu", threads=t),
            _cpu_fields,
        )
        for rows, cols in sizes
        for t in thread_list
    ]
    _time_points(doc, "bench cpu", progress, opts, points)
    return doc


#: The GPU sweep times the bit-exact engine and its fast mode side by side.
GPU_BACKENDS = ("cuda", "cuda-fast")


def cuda_unavailable_reason() -> str | None:
    """Why backend 'cuda' cannot run here (from the Simulation API), or None."""
    if "cuda" in available_backends():
        return None
    try:
        Simulation(Config(rows=2, cols=2), backend="cuda")
    except BackendUnavailableError as exc:
        return str(exc)
    return None


def gpu_sweep(
    sizes: Iterable[Size] = DEFAULT_GPU_SIZES,
    *,
    config: Config | None = None,
    steps: int | None = None,
    repeats: int = measure.REPEATS,
    min_repeat_s: float = measure.MIN_REPEAT_S,
    warmup_s: float = measure.WARMUP_S,
    bandwidth: bool = True,
    copy_bytes: int = hardware.GPU_COPY_BYTES,
    label: str | None = None,
    progress: bool = True,
    machine: dict | None = None,
) -> dict:
    """The CUDA engine at every grid size; raises BackendUnavailableError without one."""
    reason = cuda_unavailable_reason()
    if reason is not None:
        raise BackendUnavailableError(reason)
    sizes = list(sizes)
    base = config or Config()
    opts = _timing_opts(steps, repeats, min_repeat_s, warmup_s)
    doc = new_document(
        "gpu", _parameters(base, opts, sizes=sizes), machine or hardware.describe_machine(), label
    )
    if bandwidth:
        doc["bandwidth"]["device_copy"] = hardware.gpu_copy_bandwidth(copy_bytes)
    points = [
        (
            f"{backend} {rows}x{cols}",
            (rows, cols),
            partial(Simulation, base.replace(rows=rows, cols=cols), backend=backend),
            _cuda_fields,
        )
        for rows, cols in sizes
        for backend in GPU_BACKENDS
    ]
    _time_points(doc, "bench gpu", progress, opts, points)
    return doc


class _BaselineSim(NumpyCloth):
    """The baseline with ``reset`` (back to the rest grid), for the timing loop."""

    def reset(self) -> None:
        self.__init__(self.config)


def baseline_sweep(
    sizes: Iterable[Size] = DEFAULT_BASELINE_SIZES,
    *,
    config: Config | None = None,
    steps: int | None = None,
    repeats: int = measure.REPEATS,
    min_repeat_s: float = measure.MIN_REPEAT_S,
    warmup_s: float = measure.WARMUP_S,
    label: str | None = None,
    progress: bool = True,
    machine: dict | None = None,
) -> dict:
    """The vectorised float32 NumPy step at every grid size (one thread, as NumPy runs)."""
    sizes = list(sizes)
    base = config or Config()
    opts = _timing_opts(steps, repeats, min_repeat_s, warmup_s)
    doc = new_document(
        "baseline",
        _parameters(base, opts, sizes=sizes),
        machine or hardware.describe_machine(),
        label,
    )
    points = [
        (
            f"numpy {rows}x{cols}",
            (rows, cols),
            partial(_BaselineSim, base.replace(rows=rows, cols=cols)),
            _baseline_fields,
        )
        for rows, cols in sizes
    ]
    _time_points(doc, "bench baseline", progress, opts, points)
    return doc


def graphics_sweep(
    sizes: Iterable[Size] = DEFAULT_GRAPHICS_SIZES,
    *,
    backends: Iterable[str] | None = None,
    substeps: Iterable[int] = DEFAULT_SUBSTEPS,
    modes: Iterable[str] = GRAPHICS_MODES,
    threads: int | None = None,
    config: Config | None = None,
    frames: int | None = None,
    repeats: int = measure.REPEATS,
    min_repeat_s: float = measure.MIN_REPEAT_S,
    warmup_s: float = measure.WARMUP_S,
    width: int = 800,
    height: int = 800,
    label: str | None = None,
    progress: bool = True,
    machine: dict | None = None,
) -> dict:
    """Frames of ``substeps`` steps each, without and with drawing, on every backend.

    Modes: ``physics`` (steps only), ``readback`` (steps, then the positions copied to
    the host as any viewer must) and ``draw`` (steps, then one frame rendered by the
    viewer's offscreen path). ``draw`` is skipped, with the reason recorded, where Qt
    or OpenGL is missing.
    """
    from . import graphics

    sizes = list(sizes)
    substeps = list(substeps)
    modes = [m for m in GRAPHICS_MODES if m in set(modes)]
    base = config or Config()
    have = available_backends()
    backend_list = [b for b in (backends or ("cpu", "cuda")) if b in have]
    opts = _timing_opts(frames, repeats, min_repeat_s, warmup_s)
    doc = new_document(
        "graphics",
        _parameters(
            base,
            opts,
            sizes=sizes,
            backends=backend_list,
            substeps=substeps,
            modes=modes,
            threads=threads,
            viewport=[width, height],
        ),
        machine or hardware.describe_machine(),
        label,
    )
    for b in backends or ("cpu", "cuda"):
        if b not in have:
            doc["skipped"].append({"what": f"backend {b}", "reason": "not available here"})
    renderer_factory = None
    if "draw" in modes:
        renderer_factory, reason = graphics.find_offscreen_renderer()
        if renderer_factory is None:
            modes.remove("draw")
            doc["skipped"].append({"what": "mode draw", "reason": reason})
            print(f"bench graphics: not drawing: {reason}", file=sys.stderr)
    doc["parameters"]["modes"] = modes
    doc["parameters"]["qt_platform"] = os.environ.get("QT_QPA_PLATFORM")
    points = [(b, s, k, m) for b in backend_list for s in sizes for k in substeps for m in modes]
    bar = _progress(points, "bench graphics", progress)
    for backend, (rows, cols), k, mode in bar:
        what = f"{backend} {rows}x{cols} substeps={k} {mode}"
        sim = renderer = None
        try:
            cfg = base.replace(rows=rows, cols=cols)
            sim = Simulation(cfg, backend=backend, threads=threads if backend == "cpu" else None)
            if mode == "draw":
                renderer = renderer_factory(sim, width=width, height=height)
            frame = graphics.frame_function(sim, k, mode, renderer)
            timing = measure.measure(frame, sync=_sync_for(backend), reset=sim.reset, **opts)
            rec = point_record(
                rows, cols, timing, backend=backend, threads=sim.threads, mode=mode, substeps=k
            )
            if renderer is not None:
                rec["gl_renderer"] = getattr(renderer, "gl_renderer", None)
        except Exception as exc:  # noqa: BLE001 - a GL or Qt failure skips the point, not the run
            _skip(doc, bar, what, exc)
            continue
        finally:
            if renderer is not None:
                graphics.close_renderer(renderer)
            sim = renderer = None
            _free()
        doc["records"].append(rec)
        bar.set_postfix_str(f"{what}: {rec['fps']:,.1f} frames/s")
    return doc
