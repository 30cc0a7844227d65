"""Figures from result documents (matplotlib, Agg): ``softbody bench plot``.

Per machine label:
- ``cpu-<label>.png``: time per step and point-steps/s against grid size, one line
  per thread count, with the copy-bandwidth bound (and criterion's native timings);
- ``engines-<label>.png``: GPU vs CPU vs the NumPy baseline, with both bounds;
- ``graphics-<label>.png``: frames/s and point-steps/s with and without drawing.
"""

from __future__ import annotations

from pathlib import Path

from . import results as R

FIGURES_DIR = Path("docs/figures")
DPI = 120
MODE_STYLE = {"physics": "-", "readback": "--", "draw": ":"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _by(recs: list[dict], key: str) -> dict:
    groups: dict = {}
    for rec in recs:
        groups.setdefault(rec.get(key), []).append(rec)
    return {k: sorted(v, key=lambda r: r["points"]) for k, v in sorted(groups.items(), key=str)}


def _xy(recs: list[dict], field: str = "point_steps_per_s"):
    return [r["points"] for r in recs], [r[field] for r in recs]


def _spread(rec: dict) -> tuple[float, float]:
    """Distances from the median rate down to the slowest and up to the fastest repeat."""
    rate = rec["point_steps_per_s"]
    slow = rec.get("point_steps_per_s_min") or rate
    fast = rec.get("point_steps_per_s_max") or rate
    return max(0.0, rate - slow), max(0.0, fast - rate)


def _rate_line(ax, recs: list[dict], label: str, **style) -> None:
    """point-steps/s against points, with the min-max spread as error bars."""
    x, y = _xy(recs)
    yerr = list(zip(*map(_spread, recs), strict=True))
    ax.errorbar(x, y, yerr=yerr, label=label, marker="o", ms=4, capsize=2, **style)


def _bound(ax, gbps: float | None, label: str, colour: str) -> None:
    if gbps:
        ax.axhline(gbps * 1e9 / R.BYTES_PER_POINT_STEP, color=colour, ls="--", lw=1, label=label)


def _size_ticks(recs: list[dict]) -> dict[int, str]:
    """Tick labels at the measured grid sizes: ``64²`` for squares, else ``RxC``."""
    return {
        r["points"]: f"{r['rows']}²" if r["rows"] == r["cols"] else f"{r['rows']}x{r['cols']}"
        for r in recs
    }


def _finish(fig, axes, title: str, path: Path, recs: list[dict]) -> Path:
    from matplotlib.ticker import NullFormatter

    ticks = _size_ticks(recs)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(list(ticks), list(ticks.values()))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("grid size (rows x cols points)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def _machine(doc: dict) -> str:
    hw = doc.get("hardware") or {}
    cpu = hw.get("cpu") or {}
    gpu = hw.get("gpu") or {}
    text = f"{cpu.get('model', '?')}, {cpu.get('available_cpus', '?')} CPUs"
    return text + (f"; {gpu['name']}" if gpu.get("name") else "")


def plot_cpu(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    doc = R.document(docs, "cpu", label)
    if doc is None or not doc["records"]:
        return None
    plt = _pyplot()
    fig, (ax_t, ax_r) = plt.subplots(1, 2, figsize=(11, 4.2))
    cores = doc["parameters"].get("cores")
    for threads, recs in _by(doc["records"], "threads").items():
        name = f"{threads} thread{'s' if threads != 1 else ''}"
        name += f" ({threads / cores:g}x cores)" if cores else ""
        x, t = _xy(recs, "step_s")
        ax_t.plot(x, t, marker="o", ms=4, label=name)
        _rate_line(ax_r, recs, name)
    native = R.records(docs, "criterion", label)
    for threads, recs in _by(native, "threads").items():
        recs = [r for r in recs if "point_steps_per_s" in r]
        if recs:
            ax_r.plot(*_xy(recs), "x", ms=6, label=f"criterion, {threads} threads")
    _bound(ax_r, R.host_copy_gbps(doc), "copy-bandwidth bound (24 B/point-step)", "black")
    ax_t.set_ylabel("time per step (s)")
    ax_r.set_ylabel("point-steps per second")
    return _finish(
        fig,
        (ax_t, ax_r),
        f"CPU engine, {_machine(doc)}",
        out_dir / f"cpu-{label}.png",
        doc["records"],
    )


def plot_engines(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    cpu = R.document(docs, "cpu", label)
    gpu = R.document(docs, "gpu", label)
    base = R.document(docs, "baseline", label)
    variants = R.document(docs, "gpu_bench", label)
    if not any(d and d["records"] for d in (cpu, gpu, variants)):
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if cpu and cpu["records"]:
        _rate_line(ax, R.best_per_size(cpu["records"]), "CPU (Rust), best thread count", color="C0")
        one = [r for r in cpu["records"] if r["threads"] == 1]
        if one:
            _rate_line(
                ax, sorted(one, key=lambda r: r["points"]), "CPU (Rust), 1 thread", color="C9"
            )
        _bound(ax, R.host_copy_gbps(cpu), "CPU copy-bandwidth bound (24 B/point-step)", "C0")
    if gpu and gpu["records"]:
        recs = R.best_per_size(gpu["records"])
        mode = recs[0].get("engine_mode")
        _rate_line(ax, recs, "GPU (CUDA" + (f", {mode} mode)" if mode else ")"), color="C3")
    if variants and variants["records"]:
        best = R.best_per_size(variants["records"])
        _rate_line(ax, best, "GPU, fastest variant (benches/gpu_bench.py)", color="C1", ls="--")
    if gpu or variants:
        gbps = R.device_copy_gbps(gpu) or R.device_copy_gbps(variants)
        _bound(ax, gbps, "GPU copy-bandwidth bound (24 B/point-step)", "C3")
    if base and base["records"]:
        _rate_line(
            ax, sorted(base["records"], key=lambda r: r["points"]), "NumPy baseline", color="C7"
        )
    ax.set_ylabel("point-steps per second")
    doc = cpu or gpu or variants
    every = [r for d in (cpu, gpu, base, variants) if d for r in d["records"]]
    return _finish(
        fig, (ax,), f"GPU vs CPU vs NumPy, {_machine(doc)}", out_dir / f"engines-{label}.png", every
    )


def plot_graphics(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    doc = R.document(docs, "graphics", label)
    if doc is None or not doc["records"]:
        return None
    plt = _pyplot()
    backends = _by(doc["records"], "backend")
    fig, axes = plt.subplots(len(backends), 2, figsize=(11, 4 * len(backends)), squeeze=False)
    for (backend, recs), (ax_f, ax_r) in zip(backends.items(), axes, strict=True):
        colours = {k: f"C{i}" for i, k in enumerate(sorted({r["substeps"] for r in recs}))}
        for mode, substeps in sorted({(r["mode"], r["substeps"]) for r in recs}):
            sel = sorted(
                (r for r in recs if r["mode"] == mode and r["substeps"] == substeps),
                key=lambda r: r["points"],
            )
            style = {
                "ls": MODE_STYLE.get(mode, "-"),
                "color": colours[substeps],
                "marker": "o",
                "ms": 4,
            }
            name = f"{mode}, {substeps} steps/frame"
            ax_f.plot(*_xy(sel, "fps"), label=name, **style)
            ax_r.plot(*_xy(sel), label=name, **style)
        ax_f.set_ylabel(f"{backend}: frames per second")
        ax_r.set_ylabel(f"{backend}: point-steps per second")
    return _finish(
        fig,
        axes.ravel(),
        f"With and without drawing, {_machine(doc)}",
        out_dir / f"graphics-{label}.png",
        doc["records"],
    )


def plot_all(docs: list[dict], out_dir: str | Path = FIGURES_DIR) -> list[Path]:
    """Every figure the documents support; returns the files written."""
    out = Path(out_dir)
    written = []
    for label in R.labels(docs):
        for make in (plot_cpu, plot_engines, plot_graphics):
            path = make(docs, label, out)
            if path is not None:
                written.append(path)
    return written
