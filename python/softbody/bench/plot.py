"""Figures from result documents (matplotlib, Agg): ``softbody bench plot``.

Per machine label: ``cpu-<label>.png`` (time per step and point-steps/s per thread
count, with criterion's native timings), ``engines-<label>.png`` (every engine the
report compares) and ``graphics-<label>.png`` (frames/s with and without drawing).
Titles state the finding (bench/facts.py), a second line the machine; legends sit
outside the axes; every bound line says what it is in its legend entry.
"""

from __future__ import annotations

from pathlib import Path

from . import facts
from . import results as R

FIGURES_DIR = Path("docs/figures")
DPI = 120
MODES = {  # colour and marker per graphics mode: the figure's one encoding
    "physics": ("C0", "o", "physics only"),
    "readback": ("C2", "s", "physics + positions copied to the host"),
    "draw": ("C3", "^", "physics + one frame drawn"),
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _xy(recs: list[dict], field: str = "point_steps_per_s"):
    return [r["points"] for r in recs], [r[field] for r in recs]


def _line(ax, recs: list[dict], label: str, **style) -> None:
    """point-steps/s against points, the slowest-to-fastest repeat as error bars."""
    x, y = _xy(recs)
    lo = [
        r["point_steps_per_s"] - r.get("point_steps_per_s_min", r["point_steps_per_s"])
        for r in recs
    ]
    hi = [
        r.get("point_steps_per_s_max", r["point_steps_per_s"]) - r["point_steps_per_s"]
        for r in recs
    ]
    style = {"marker": "o", "ms": 4, "capsize": 2, **style}
    ax.errorbar(x, y, yerr=[[max(0, v) for v in lo], [max(0, v) for v in hi]], label=label, **style)


def _bound(ax, doc: dict | None, what: str, ls) -> None:
    """The one-pass memory bound: the run's copy bandwidth over 24 B per point-step."""
    gbps = R.copy_gbps(doc)
    if gbps:
        label = (
            f"{what} one-pass bound: {gbps:,.0f} GB/s copy ÷ {R.BYTES_PER_POINT_STEP} B/point-step"
        )
        ax.axhline(gbps * 1e9 / R.BYTES_PER_POINT_STEP, color="0.35", ls=ls, lw=1, label=label)


def _axes(ax, recs: list[dict], ylabel: str) -> None:
    from matplotlib.ticker import NullFormatter

    ticks = {r["points"]: facts.size(r) for r in recs}
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(list(ticks), list(ticks.values()))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("grid size (rows x cols points)")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)


def _save(fig, title: str, subtitle: str, path: Path, ncols: int = 2) -> Path:
    entries: dict = {}  # one legend for the figure, beside the axes, each label once
    for ax in fig.axes:
        for handle, text in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(text, handle)
    fig.legend(entries.values(), entries, loc="outside lower center", fontsize=8, ncols=ncols)
    fig.suptitle(f"{title}\n{subtitle}", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def plot_cpu(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    doc = R.document(docs, "cpu", label)
    if doc is None or not doc["records"]:
        return None
    fig, (ax_t, ax_r) = _pyplot().subplots(1, 2, figsize=(12, 4.4), layout="constrained")
    cores = doc["parameters"].get("cores")
    counts = sorted({r["threads"] for r in doc["records"]})
    colour = {t: f"C{i}" for i, t in enumerate(counts)}
    for (t, k), recs in facts.groups(
        doc["records"], lambda r: (r["threads"], r.get("steps_per_pass_asked"))
    ).items():
        name = facts.engine(recs[0])
        if cores and t % cores == 0:
            name += " (one per core)" if t == cores else f" ({t // cores}x cores)"
        style = {"color": colour[t], "ls": "-" if k is None else "--"}
        ax_t.plot(*_xy(recs, "step_s"), marker="o", ms=4, **style)
        _line(ax_r, recs, name, **style)
    for (t,), recs in facts.groups(
        R.records(docs, "criterion", label), lambda r: (r["threads"],)
    ).items():
        recs = [r for r in recs if "point_steps_per_s" in r]
        ax_r.plot(*_xy(recs), "x", ms=7, color=colour.get(t, "k"), label=facts.engine(recs[0]))
    _bound(ax_r, doc, "CPU", "--")
    _axes(ax_t, doc["records"], "time per step (s)")
    _axes(ax_r, doc["records"], "point-steps per second")
    title = facts.cpu_scaling(docs, label) or "The CPU engine at each thread count"
    return _save(fig, title, facts.machine(doc), out_dir / f"cpu-{label}.png")


def plot_engines(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    cpu, gpu, base = (R.document(docs, k, label) for k in ("cpu", "gpu", "baseline"))
    every = [r for d in (cpu, gpu, base) if d for r in d["records"]]
    if not every:
        return None
    fig, ax = _pyplot().subplots(figsize=(10, 4.8), layout="constrained")
    if cpu and cpu["records"]:
        _line(
            ax,
            R.best_per_size(cpu["records"]),
            "CPU (Rust), best thread count per size",
            color="C0",
        )
        one = facts.cpu_threads(docs, label).get(1)
        if one:
            _line(
                ax,
                sorted(one.values(), key=lambda r: r["points"]),
                "CPU (Rust), 1 thread",
                color="C9",
            )
    for backend, colour in zip(facts.GPU_BACKENDS, ("C3", "C1"), strict=True):
        name = facts.BACKEND_NAMES[backend]
        default = facts.gpu_default(docs, label, backend)
        if default:
            ks = sorted({r["steps_per_pass"] for r in default})
            per = facts.steps(ks[0], "launch") if len(ks) == 1 else "the engine's choice"
            _line(ax, default, f"{name} (default: {per})", color=colour)
        fastest = R.best_per_size(facts.gpu_variants(docs, label, backend))
        if fastest:  # the best steps_per_pass at each size, not a mode of its own
            _line(
                ax,
                fastest,
                f"{name}, fastest steps/launch at each size",
                color=colour,
                ls="--",
                mfc="none",
            )
    if base and base["records"]:
        _line(ax, base["records"], "NumPy baseline (vectorised, 1 thread)", color="C7")
    _bound(ax, cpu, "CPU", "--")
    _bound(ax, gpu, "GPU", ":")
    _axes(ax, every, "point-steps per second")
    title = (
        facts.gpu_lead(docs, label) or facts.numpy_lead(docs, label) or "The engines side by side"
    )
    return _save(fig, title, facts.machine(cpu or gpu or base), out_dir / f"engines-{label}.png")


def plot_graphics(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    doc = R.document(docs, "graphics", label)
    if doc is None or not doc["records"]:
        return None
    panels = facts.groups(doc["records"], lambda r: (r["substeps"], r["backend"]))
    substeps = sorted({k for k, _ in panels})
    backends = [b for b in facts.BACKEND_NAMES if any(k[1] == b for k in panels)]
    fig, axes = _pyplot().subplots(
        len(substeps),
        len(backends),
        figsize=(max(9, 3.8 * len(backends) + 1), 3.2 * len(substeps) + 1.4),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    for (k, backend), recs in panels.items():
        ax = axes[substeps.index(k)][backends.index(backend)]
        for mode, (colour, marker, text) in MODES.items():
            sel = [r for r in recs if r["mode"] == mode]
            if sel:
                ax.plot(*_xy(sel, "fps"), color=colour, marker=marker, ms=5, label=text)
        _axes(ax, recs, "frames per second" if ax is axes[substeps.index(k)][0] else "")
        ax.set_title(
            f"{facts.engine(recs[0], variant=False)}, {k} step{'s' * (k != 1)}/frame", fontsize=9
        )
    subtitle = "\n".join(filter(None, [facts.machine(doc), facts.drawn_by(doc)]))
    title = facts.graphics_lead(docs, label) or "Frame rates with and without drawing"
    return _save(fig, title, subtitle, out_dir / f"graphics-{label}.png", ncols=3)


def plot_all(docs: list[dict], out_dir: str | Path = FIGURES_DIR) -> list[Path]:
    """Every figure the documents support; returns the files written."""
    out = Path(out_dir)
    made = (
        make(docs, label, out)
        for label in R.labels(docs)
        for make in (plot_cpu, plot_engines, plot_graphics)
    )
    return [p for p in made if p is not None]
