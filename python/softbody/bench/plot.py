"""Figures (matplotlib, Agg): per machine label ``cpu-``, ``engines-`` and ``graphics-<label>.png``.
Titles state the finding (facts.py), a second line the machine; one legend below the axes."""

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
RATE = "point_steps_per_s"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _xy(recs: list[dict], field: str = RATE):
    return [r["points"] for r in recs], [r[field] for r in recs]


def _line(ax, recs: list[dict], label: str, **style) -> None:
    """point-steps/s against points, the slowest-to-fastest repeat as error bars."""
    lo = [max(0, r[RATE] - r.get(f"{RATE}_min", r[RATE])) for r in recs]
    hi = [max(0, r.get(f"{RATE}_max", r[RATE]) - r[RATE]) for r in recs]
    style = {"marker": "o", "ms": 4, "capsize": 2, **style}
    ax.errorbar(*_xy(recs), yerr=[lo, hi], label=label, **style)


def _bound(ax, doc: dict | None, what: str, ls) -> None:
    """The one-pass memory bound: the run's copy bandwidth over 24 B per point-step."""
    if gbps := R.copy_gbps(doc):
        label = f"{what} one-pass bound: {gbps:,.0f} GB/s copy ÷ 24 B per point-step"
        ax.axhline(gbps * 1e9 / R.BYTES_PER_POINT_STEP, color="0.35", ls=ls, lw=1, label=label)


def _axes(ax, recs: list[dict], ylabel: str) -> None:
    from matplotlib.ticker import NullFormatter

    ticks = {r["points"]: facts.size(r) for r in recs}
    ax.set(xscale="log", yscale="log", xlabel="grid size (rows x cols points)", ylabel=ylabel)
    ax.set_xticks(list(ticks), list(ticks.values()))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="both", alpha=0.3)


def _save(fig, stem: str, docs: list[dict], label: str, subtitle: str, out_dir: Path, ncols=2):
    """Figure ``stem`` of ``label``, titled by its finding, as ``<stem>-<label>.png``."""
    from matplotlib.container import Container

    entries: dict = {}  # one legend for the figure, below the axes, each label once, data first
    for ax in fig.axes:
        for handle, text in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(text, handle)
    entries = dict(sorted(entries.items(), key=lambda e: not isinstance(e[1], Container)))
    fig.legend(entries.values(), entries, loc="outside lower center", fontsize=8, ncols=ncols)
    fig.suptitle(f"{facts.title(stem, docs, label)}\n{subtitle}", fontsize=10)
    path = out_dir / f"{stem}-{label}.png"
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
    colour = {t: f"C{i}" for i, t in enumerate(sorted({r["threads"] for r in doc["records"]}))}
    lines = facts.groups(doc["records"], lambda r: (r["threads"], r.get("steps_per_pass_asked")))
    for (t, k), recs in lines.items():
        name = facts.engine(recs[0])
        if cores and t % cores == 0:
            name += " (one per core)" if t == cores else f" ({t // cores}x cores)"
        style = {"color": colour[t], "ls": "-" if k is None else "--"}
        ax_t.plot(*_xy(recs, "step_s"), marker="o", ms=4, **style)
        _line(ax_r, recs, name, **style)
    native = [r for r in R.records(docs, "criterion", label) if RATE in r]
    for (t,), recs in facts.groups(native, lambda r: (r["threads"],)).items():
        ax_r.plot(*_xy(recs), "x", ms=7, color=colour.get(t, "k"), label=native_label(recs[0]))
    _bound(ax_r, doc, "CPU", "--")
    _axes(ax_t, doc["records"], "time per step (s)")
    _axes(ax_r, doc["records"], "point-steps per second")
    return _save(fig, "cpu", docs, label, facts.machine(doc), out_dir)


def native_label(rec: dict) -> str:
    """A cross's legend: criterion's timing and its thread count (one thread sits low)."""
    return facts.engine(rec) + ("" if rec.get("threads") else ", thread count not in its id")


def plot_engines(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    cpu, gpu, base = (R.document(docs, k, label) for k in ("cpu", "gpu", "baseline"))
    every = [r for d in (cpu, gpu, base) if d for r in d["records"]]
    if not every:
        return None
    fig, ax = _pyplot().subplots(figsize=(10, 4.8), layout="constrained")
    if best := R.best_per_size(R.records(docs, "cpu", label)):
        _line(ax, best, "CPU (Rust), best thread count per size", color="C0")
    if one := facts.cpu_threads(docs, label).get(1):
        _line(ax, list(one.values()), "CPU (Rust), 1 thread", color="C9")
    for backend, colour in zip(facts.GPU_BACKENDS, ("C3", "C1"), strict=True):
        name = facts.BACKEND_NAMES[backend]
        if default := facts.gpu_default(docs, label, backend):
            ks = sorted({r["steps_per_pass"] for r in default})
            per = facts.steps(ks[0], "launch") if len(ks) == 1 else "the engine's choice"
            _line(ax, default, f"{name} (default: {per})", color=colour)
        if fastest := R.best_per_size(facts.gpu_default(docs, label, backend, default=False)):
            # the best steps_per_pass at each size: a setting per size, not a mode of its own
            name += ", fastest steps/launch at each size"
            _line(ax, fastest, name, color=colour, ls="--", mfc="none")
    if base and base["records"]:
        _line(ax, base["records"], "NumPy baseline (vectorised, 1 thread)", color="C7")
    _bound(ax, cpu, "CPU", "--")
    _bound(ax, gpu, "GPU", ":")
    _axes(ax, every, "point-steps per second")
    machine = facts.machine(next(filter(None, (cpu, gpu, base))))
    return _save(fig, "engines", docs, label, machine, out_dir)


def plot_graphics(docs: list[dict], label: str, out_dir: Path) -> Path | None:
    doc = R.document(docs, "graphics", label)
    if doc is None or not doc["records"]:
        return None
    panels = facts.groups(doc["records"], lambda r: (r["substeps"], r["backend"]))
    rows = sorted({k for k, _ in panels})
    cols = [b for b in facts.BACKEND_NAMES if any(k[1] == b for k in panels)]
    size = (max(9, 3.8 * len(cols) + 1), 3.2 * len(rows) + 1.4)
    fig, axes = _pyplot().subplots(
        len(rows), len(cols), figsize=size, squeeze=False, sharey=True, layout="constrained"
    )
    for (k, backend), recs in panels.items():
        ax = axes[rows.index(k)][cols.index(backend)]
        for mode, (colour, marker, text) in MODES.items():
            if sel := [r for r in recs if r["mode"] == mode]:
                ax.plot(*_xy(sel, "fps"), color=colour, marker=marker, ms=5, label=text)
        _axes(ax, recs, "frames per second" if cols.index(backend) == 0 else "")
        name = facts.engine(recs[0], variant=False)
        ax.set_title(f"{name}, {facts.steps(k, 'frame')}", fontsize=9)
    subtitle = "\n".join(filter(None, [facts.machine(doc), facts.drawn_by(doc)]))
    return _save(fig, "graphics", docs, label, subtitle, out_dir, ncols=3)


def plot_all(docs: list[dict], out_dir: str | Path = FIGURES_DIR) -> list[Path]:
    """Every figure the documents support; returns the files written."""
    makers = (plot_cpu, plot_engines, plot_graphics)
    made = [make(docs, label, Path(out_dir)) for label in R.labels(docs) for make in makers]
    return [p for p in made if p is not None]
