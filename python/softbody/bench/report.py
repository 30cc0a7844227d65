"""Markdown blocks for docs/performance.md: :func:`update_document` replaces what lies
between ``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->`` (block NAME of :data:`BLOCKS`)."""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import partial
from pathlib import Path

from . import facts as F
from . import results as R

DOC_PATH = Path("docs/performance.md")
Titled = Callable[[list[dict], str], tuple[str, str] | None]  # (docs, label) -> (title, table)
_MARKER = re.compile(r"(<!-- bench:(?P<name>[\w-]+) -->\n)(.*?)(<!-- /bench:(?P=name) -->)", re.S)
BOUND = (
    "The one-pass bound is the copy bandwidth measured in the same run divided by the "
    f"{R.BYTES_PER_POINT_STEP} bytes a step moves per point when it reads and writes each "
    "point once; an engine that advances K steps per pass over memory moves fewer bytes "
    "per step and can pass it."
)


def _m(rec: dict | None) -> str:
    """Million point-steps per second."""
    rate = rec["point_steps_per_s"] / 1e6 if rec else None
    return "–" if rate is None else f"{rate:,.0f}" if rate >= 100 else f"{rate:,.1f}"


def _num(x: float | None, unit: str = "", digits: int = 1) -> str:
    return f"{x:,.{digits}f}{unit}" if x else "–"


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def _grid_table(columns: dict[str, list[dict]]) -> str:
    """One row per grid size, one column per list of records (a missing size: –)."""
    by = {name: F.by_points(recs) for name, recs in columns.items()}
    sizes = {p: r for col in by.values() for p, r in col.items()}
    rows = [[F.size(sizes[p])] + [_m(col.get(p)) for col in by.values()] for p in sorted(sizes)]
    return _table(["grid", *columns], rows)


def _per_label(make: Titled, what: str, docs: list[dict]) -> str:
    """A block of one ``(title, table)`` per machine label, from ``make(docs, label)``."""
    parts = [(lb, part) for lb in R.labels(docs) if (part := make(docs, lb))]
    text = "\n\n".join(f"`{lb}`, {title}:\n\n{table}" for lb, (title, table) in parts)
    return text or f"_No {what} results yet._"


def _machines(docs: list[dict]) -> str:
    rows = []
    for label in R.labels(docs):
        mine = [d for d in docs if d["label"] == label]
        hw = max(mine, key=lambda d: bool(d["hardware"].get("gpu")))["hardware"]  # saw the GPU
        cpu, gpu, mem = hw.get("cpu") or {}, hw.get("gpu") or {}, hw["cpu"].get("memory_bytes")
        host = (R.document(docs, "cpu", label) or {}).get("bandwidth", {}).get("host_copy") or {}
        copies = f"{_num((host.get('single_thread') or {}).get('gbps'))} / {_num(host.get('gbps'))}"
        card = f"{gpu['name']} (driver {gpu.get('driver') or '?'})" if gpu.get("name") else "–"
        cells = [f"`{label}`", str(cpu.get("model")), str(cpu.get("available_cpus"))]
        cells += [_num(mem and mem / 2**30, " GiB", 0), card, copies]
        rows.append(cells + [_num(R.copy_gbps(R.document(docs, "gpu", label)))])
    head = ["label", "CPU", "CPUs", "memory", "GPU", "host copy GB/s (1 thread / best)"]
    return _table([*head, "GPU copy GB/s"], rows) if rows else "_No results yet._"


def _cpu(docs: list[dict], label: str) -> tuple[str, str] | None:
    doc = R.document(docs, "cpu", label)
    if doc is None or not doc["records"]:
        return None
    columns = F.groups(doc["records"], lambda r: F.engine(r).removeprefix("CPU (Rust), "))
    repeats = doc["parameters"].get("repeats")
    return f"million point-steps/s, median of {repeats} repeats", _grid_table(columns)


def _engines(docs: list[dict], label: str) -> tuple[str, str] | None:
    cpu = R.best_per_size(R.records(docs, "cpu", label))
    exact, fast = (F.gpu_default(docs, label, b) for b in F.GPU_BACKENDS)
    base = R.records(docs, "baseline", label)
    if not (cpu or exact or fast):
        return None
    by = [F.by_points(recs) for recs in (cpu, exact, fast, base)]
    rows = []
    for p in sorted(set().union(*by)):
        c, g, f, b = recs = [d.get(p) for d in by]
        cells = [F.size(next(filter(None, recs))), _m(c) + (f" ({c['threads']})" if c else "")]
        cells += [_m(g), _m(f), _m(b)] + [_num(F.ratio(*x), "x") for x in ((g, c), (f, c), (c, b))]
        rows.append(cells)
    head = ["grid", "CPU best (threads)", "CUDA bit-exact", "CUDA fast mode", "NumPy"]
    head += ["bit-exact / CPU", "fast mode / CPU", "CPU / NumPy"]
    title = "million point-steps/s (CUDA: each backend at its default steps per launch)"
    return title, _table(head, rows)


def _variants(docs: list[dict], label: str) -> tuple[str, str] | None:
    columns = {}
    for b in F.GPU_BACKENDS:
        default = {r["steps_per_pass"] for r in F.gpu_default(docs, label, b)}
        variants = F.gpu_default(docs, label, b, default=False)
        for k, recs in F.groups(variants, lambda r: r["steps_per_pass"]).items():
            columns[f"{b} K={k}" + (" (default)" if default == {k} else "")] = recs
    if not columns:
        return None
    return "million point-steps/s at K steps per launch", _grid_table(columns)


def _calls(docs: list[dict], label: str) -> tuple[str, str] | None:
    if not (calls := (R.document(docs, "gpu", label) or {}).get("calls")):
        return None
    head = ["backend", "grid", "K", "warm-up call"]
    head += [f"call {i + 1}" for i in range(len(calls[0]["us_per_step"]))] + ["slowest"]
    rows = []
    for c in calls:
        us = (c["warmup_us_per_step"], *c["us_per_step"], c["max_us"])
        rows.append([c["backend"], F.size(c), str(c["steps_per_pass"]), *(f"{x:,.2f}" for x in us)])
    what = f"µs per step of each `step({calls[0]['steps_per_call']})` call on a fresh simulation"
    return f"{what} (host clock)", _table(head, rows)


def _graphics(docs: list[dict], label: str) -> tuple[str, str] | None:
    doc = R.document(docs, "graphics", label)
    if doc is None or not doc["records"]:
        return None
    index = {(r["backend"], r["points"], r["substeps"], r["mode"]): r for r in doc["records"]}
    modes = [m for m in ("physics", "readback", "draw") if any(k[3] == m for k in index)]
    shares, rows = F.draw_shares(doc), []
    for key in sorted({k[:3] for k in index}):
        recs = [index.get((*key, m)) for m in modes]
        extra = [F.extra_s(index.get((*key, "physics")), index.get((*key, m))) for m in modes[1:]]
        cells = [key[0], F.size(next(r for r in recs if r)), str(key[2])]
        cells += [_num(r and r["fps"], digits=0) for r in recs]
        cells += [_extra_ms(x) for x in extra]
        rows.append(cells + [_num(shares.get(key, 0) * 100, "%", 0)])
    head = ["backend", "grid", "steps/frame"] + [f"{m} frames/s" for m in modes]
    head += [f"{m} ms/frame" for m in modes[1:]] + ["drawing share"]
    skipped = "; ".join(f"{s['what']}: {s['reason']}" for s in doc.get("skipped", []))
    how = "frames/s, and the ms a frame takes beyond the same frame without readback or drawing"
    how += f". {F.drawn_by(doc)}" if F.drawn_by(doc) else ""
    table = _table(head, rows) + (f"\n\nNot measured: {skipped}" if skipped else "")
    return how, table


def _extra_ms(x: float | None) -> str:
    """A frame's cost beyond physics alone; below zero it is the two runs' noise, said so."""
    return "–" if x is None else f"{x * 1e3:,.3f}" + (" (noise)" if x < 0 else "")


def _terms(docs: list[dict], label: str) -> tuple[str, str] | None:
    doc = R.document(docs, "terms", label)
    if doc is None or not doc["records"]:
        return None
    index = {(r["backend"], r["points"], r["terms"]): r for r in doc["records"]}
    columns = sorted({k[:2] for k in index})
    names = [t for t in doc["parameters"]["terms"] if any(k[2] == t for k in index)]
    rows = []
    for term in names:
        cells = [term]
        for backend, points in columns:
            rec, none = index.get((backend, points, term)), index.get((backend, points, "none"))
            cost = F.ratio(none, rec) if term != "none" else None
            cells.append(_m(rec) + (f" ({cost:.1f}x)" if cost else ""))
        rows.append(cells)
    head = ["terms"] + [f"{b} {F.size(index[(b, p, names[0])])}" for b, p in columns]
    threads = {r["threads"] for r in doc["records"] if r["backend"] == "cpu"}
    title = "million point-steps/s of each term alone and all at once (in brackets: how many "
    title += "times slower than the specification's model, `none`, in the same run"
    title += f"; CPU threads: {', '.join(map(str, sorted(threads)))})" if threads else ")"
    return title, _table(head, rows)


def _limits(docs: list[dict]) -> str:
    rows = []
    for label in R.labels(docs):
        cpu, gpu = R.document(docs, "cpu", label), R.document(docs, "gpu", label)
        gpus = [F.gpu_default(docs, label, b, d) for b in F.GPU_BACKENDS for d in (True, False)]
        chosen = [(cpu, R.records(docs, "cpu", label))] + [(gpu, recs) for recs in gpus]
        for doc, recs in (c for c in chosen if c[1]):
            rec = R.best_per_size(recs)[-1]  # the fastest at the largest size
            limit, name, gbps = R.copy_gbps(doc), F.engine(rec), rec["effective_gbps"]
            name += " (fastest variant)" if rec.get("steps_per_pass_asked") else ""
            share = _num(limit and 100 * gbps / limit, "%", 0)
            rows.append([f"`{label}`", name, F.size(rec), _num(gbps), _num(limit), share])
    head = ["machine", "engine", "largest grid", "effective GB/s (24 B/point-step)", "copy GB/s"]
    return (_table([*head, "of copy"], rows) + f"\n\n{BOUND}") if rows else "_No results yet._"


def _findings(docs: list[dict]) -> str:
    """What the results show, one bullet each: the figures' findings (the tables hold the rest)."""
    facts = (F.cpu_scaling, F.gpu_lead, F.numpy_lead, F.graphics_lead)
    lines = [f"- `{lb}`: {x}." for lb in R.labels(docs) for f in facts if (x := f(docs, lb))]
    return "\n".join(lines) or "_No results yet._"


CAPTION = {
    "cpu": "Left: time per step; right: point-steps per second (bars: slowest to fastest "
    "repeat; crosses: criterion's native timings, their thread count in the legend: a "
    "one-thread benchmark sits below the many-thread lines). " + BOUND,
    "engines": "Solid: each engine at its default settings; dashed: the fastest steps per "
    "launch at each size (a setting chosen per size, not a mode of its own). " + BOUND,
    "graphics": "Frames of 1 or 10 steps: physics only, then with the positions copied to "
    "the host, then with one frame drawn, each a separate timed run: a negative cost in the "
    "table (marked noise) is a copy too cheap to measure this way, not a saving.",
}
KINDS = {"cpu": ("cpu",), "engines": ("cpu", "gpu", "baseline"), "graphics": ("graphics",)}


def _figure(stem: str, docs: list[dict]) -> str:
    """Each machine's figure ``stem``, with its caption."""
    labels = [lb for lb in R.labels(docs) if any(R.document(docs, k, lb) for k in KINDS[stem])]
    links = [f"![{F.title(stem, docs, lb)}](figures/{stem}-{lb}.png)" for lb in labels]
    return "\n\n".join(links) + f"\n\n*{CAPTION[stem]}*" if links else "_No figures yet._"


BLOCKS: dict[str, Callable[[list[dict]], str]] = {
    "machines": _machines,
    "findings": _findings,
    "cpu": partial(_per_label, _cpu, "CPU"),
    "engines": partial(_per_label, _engines, "engine"),
    "gpu-variants": partial(_per_label, _variants, "GPU variant"),
    "gpu-calls": partial(_per_label, _calls, "GPU call-pattern"),
    "graphics": partial(_per_label, _graphics, "graphics"),
    "terms": partial(_per_label, _terms, "term-cost"),
    "limits": _limits,
    **{f"figures-{stem}": partial(_figure, stem) for stem in KINDS},
}


def update_document(docs: list[dict], path: str | Path = DOC_PATH) -> list[str]:
    """Fill every marked block of the document; returns the names filled."""
    path, filled = Path(path), []

    def fill(match: re.Match) -> str:
        make = BLOCKS.get(match.group("name"))
        if make is None:
            return match.group(0)
        filled.append(match.group("name"))
        return match.group(1) + make(docs).rstrip() + "\n" + match.group(4)

    path.write_text(_MARKER.sub(fill, path.read_text()))
    return filled
