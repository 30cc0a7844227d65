"""Markdown tables, findings and figure captions from result documents, written into
docs/performance.md.

The document holds marker pairs ``<!-- bench:NAME -->`` ... ``<!-- /bench:NAME -->``;
:func:`update_document` replaces what lies between each pair with block NAME (see
:data:`BLOCKS`) and leaves every other line as it was.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import partial
from pathlib import Path

from . import facts as F
from . import results as R

DOC_PATH = Path("docs/performance.md")
_MARKER = re.compile(r"(<!-- bench:(?P<name>[\w-]+) -->\n)(.*?)(<!-- /bench:(?P=name) -->)", re.S)
BOUND = (
    "The one-pass bound is the copy bandwidth measured in the same run divided by the "
    f"{R.BYTES_PER_POINT_STEP} bytes a step moves per point when it reads and writes each "
    "point once; an engine that advances K steps per pass over memory moves fewer bytes "
    "per step and can pass it."
)


def _m(rate: float | None) -> str:
    """Million point-steps per second."""
    return "–" if rate is None else f"{rate / 1e6:,.0f}" if rate >= 1e8 else f"{rate / 1e6:,.1f}"


def _gb(x: float | None) -> str:
    return f"{x:,.1f}" if x else "–"


def _x(x: float | None) -> str:
    return f"{x:,.1f}x" if x else "–"


def _rate(rec: dict | None) -> float | None:
    return rec["point_steps_per_s"] if rec else None


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def _per_label(docs: list[dict], make: Callable[[str], str | None], empty: str) -> str:
    parts = [p for p in (make(label) for label in R.labels(docs)) if p]
    return "\n\n".join(parts) or f"_No {empty} results yet._"


def block_machines(docs: list[dict]) -> str:
    rows = []
    for label in R.labels(docs):
        # the document that knows most about the machine: one that saw its GPU
        doc = max(
            (d for d in docs if d["label"] == label), key=lambda d: bool(d["hardware"].get("gpu"))
        )
        cpu, gpu = (
            (doc.get("hardware") or {}).get("cpu") or {},
            (doc.get("hardware") or {}).get("gpu") or {},
        )
        host = ((R.document(docs, "cpu", label) or {}).get("bandwidth", {}).get("host_copy")) or {}
        mem = cpu.get("memory_bytes")
        rows.append(
            [
                f"`{label}`",
                str(cpu.get("model", "?")),
                str(cpu.get("available_cpus", "?")),
                f"{mem / 2**30:,.0f} GiB" if mem else "?",
                f"{gpu['name']} (driver {gpu.get('driver') or '?'})" if gpu.get("name") else "–",
                f"{_gb((host.get('single_thread') or {}).get('gbps'))} / {_gb(host.get('gbps'))}",
                _gb(R.copy_gbps(R.document(docs, "gpu", label))),
            ]
        )
    head = [
        "label",
        "CPU",
        "CPUs",
        "memory",
        "GPU",
        "host copy GB/s (1 thread / best)",
        "GPU copy GB/s",
    ]
    return _table(head, rows) if rows else "_No results yet._"


def _cpu_table(docs: list[dict], label: str) -> str | None:
    doc = R.document(docs, "cpu", label)
    if doc is None or not doc["records"]:
        return None
    columns = sorted({(r["threads"], r.get("steps_per_pass_asked") or 0) for r in doc["records"]})
    cells = {
        (r["points"], r["threads"], r.get("steps_per_pass_asked") or 0): r for r in doc["records"]
    }
    sizes = F.by_points(doc["records"])
    head = ["grid"] + [F.threads(t) + (f", {k} steps/pass" if k else "") for t, k in columns]
    rows = [
        [F.size(sizes[p])] + [_m(_rate(cells.get((p, *c)))) for c in columns] for p in sorted(sizes)
    ]
    repeats = doc["parameters"].get("repeats")
    return f"`{label}`, million point-steps/s (median of {repeats} repeats):\n\n" + _table(
        head, rows
    )


def _engines_table(docs: list[dict], label: str) -> str | None:
    cpu = F.by_points(R.best_per_size(R.records(docs, "cpu", label)))
    exact, fast = (F.by_points(F.gpu_default(docs, label, b)) for b in F.GPU_BACKENDS)
    base = F.by_points(R.records(docs, "baseline", label))
    if not (cpu or exact or fast):
        return None
    rows = []
    for p in sorted(set(cpu) | set(exact) | set(fast) | set(base)):
        c, g, f, b = cpu.get(p), exact.get(p), fast.get(p), base.get(p)
        row = [F.size(c or g or f or b), _m(_rate(c)) + (f" ({c['threads']})" if c else "")]
        row += [_m(_rate(g)), _m(_rate(f)), _m(_rate(b))]
        rows.append(row + [_x(F.ratio(g, c)), _x(F.ratio(f, c)), _x(F.ratio(c, b))])
    head = ["grid", "CPU best (threads)", "CUDA bit-exact", "CUDA fast mode", "NumPy"]
    head += ["bit-exact / CPU", "fast mode / CPU", "CPU / NumPy"]
    note = "CUDA columns: each backend with its default steps per launch"
    return f"`{label}`, million point-steps/s ({note}):\n\n" + _table(head, rows)


def _variants_table(docs: list[dict], label: str) -> str | None:
    """Every GPU variant; the default's cell in bold."""
    recs = [r for r in R.records(docs, "gpu", label) if not R.is_default(r)]
    if not recs:
        return None
    columns = sorted(
        {(r["backend"], r["steps_per_pass"]) for r in recs},
        key=lambda c: (F.GPU_BACKENDS.index(c[0]) if c[0] in F.GPU_BACKENDS else 9, c[1]),
    )
    cells = {(r["points"], r["backend"], r["steps_per_pass"]): r for r in recs}
    defaults = {
        (r["points"], r["backend"]): r["steps_per_pass"]
        for r in F.gpu_default(docs, label, "cuda") + F.gpu_default(docs, label, "cuda-fast")
    }
    sizes = F.by_points(recs)
    rows = []
    for p in sorted(sizes):
        row = [F.size(sizes[p])]
        for b, k in columns:
            text = _m(_rate(cells.get((p, b, k))))
            row.append(f"**{text}**" if defaults.get((p, b)) == k else text)
        rows.append(row)
    head = ["grid"] + [f"{b} K={k}" for b, k in columns]
    return (
        f"`{label}`, million point-steps/s at K steps per launch (bold: the default):\n\n"
        + _table(head, rows)
    )


def _calls_table(docs: list[dict], label: str) -> str | None:
    calls = (R.document(docs, "gpu", label) or {}).get("calls") or []
    if not calls:
        return None
    n = len(calls[0]["us_per_step"])
    head = (
        ["backend", "grid", "K", "warm-up call"] + [f"call {i + 1}" for i in range(n)] + ["slowest"]
    )
    rows = [
        [c["backend"], F.size(c), str(c["steps_per_pass"]), f"{c['warmup_us_per_step']:,.2f}"]
        + [f"{x:,.2f}" for x in c["us_per_step"]]
        + [f"{c['max_us_per_step']:,.2f}"]
        for c in calls
    ]
    steps = calls[0]["steps_per_call"]
    return (
        f"`{label}`, µs per step of each `step({steps})` call on a fresh simulation (host clock):\n\n"
        + _table(head, rows)
    )


def _graphics_table(docs: list[dict], label: str) -> str | None:
    doc = R.document(docs, "graphics", label)
    if doc is None or not doc["records"]:
        return None
    index = {(r["backend"], r["points"], r["substeps"], r["mode"]): r for r in doc["records"]}
    modes = [m for m in ("physics", "readback", "draw") if any(k[3] == m for k in index)]
    shares = F.draw_shares(doc)

    def extra_ms(key: tuple, mode: str) -> str:
        a, b = index.get((*key, "physics")), index.get((*key, mode))
        return (
            f"{(b['median_s'] / b['frames'] - a['median_s'] / a['frames']) * 1e3:,.3f}"
            if a and b
            else "–"
        )

    rows = []
    for key in sorted({k[:3] for k in index}):
        recs = [index.get((*key, m)) for m in modes]
        first = next(r for r in recs if r)
        rows.append(
            [key[0], F.size(first), str(key[2])]
            + [f"{r['fps']:,.0f}" if r else "–" for r in recs]
            + [extra_ms(key, "readback"), extra_ms(key, "draw")]
            + [f"{100 * shares[key]:.0f}%" if key in shares else "–"]
        )
    head = ["backend", "grid", "steps/frame"] + [f"{m} frames/s" for m in modes]
    head += ["readback ms/frame", "drawing ms/frame", "drawing share"]
    skipped = "; ".join(f"{s['what']}: {s['reason']}" for s in doc.get("skipped", []))
    how = "; ".join(
        filter(None, ["ms/frame: time beyond the same frame without drawing", F.drawn_by(doc)])
    )
    return (
        f"`{label}` ({how}):\n\n"
        + _table(head, rows)
        + (f"\n\nNot measured: {skipped}" if skipped else "")
    )


def block_limits(docs: list[dict]) -> str:
    rows = []
    for label in R.labels(docs):
        cpu_doc, gpu_doc = R.document(docs, "cpu", label), R.document(docs, "gpu", label)
        chosen = [(cpu_doc, (cpu_doc or {}).get("records", []))]
        for b in F.GPU_BACKENDS:
            chosen += [
                (gpu_doc, F.gpu_default(docs, label, b)),
                (gpu_doc, F.gpu_variants(docs, label, b)),
            ]
        for doc, recs in chosen:
            if not recs:
                continue
            largest = max(r["points"] for r in recs)
            rec = max((r for r in recs if r["points"] == largest), key=_rate)
            limit = R.copy_gbps(doc)
            share = f"{100 * rec['effective_gbps'] / limit:.0f}%" if limit else "–"
            name = F.engine(rec) + (" (fastest variant)" if rec.get("steps_per_pass_asked") else "")
            rows.append(
                [f"`{label}`", name, F.size(rec), _gb(rec["effective_gbps"]), _gb(limit), share]
            )
    head = [
        "machine",
        "engine",
        "largest grid",
        "effective GB/s (24 B/point-step)",
        "copy GB/s",
        "of copy",
    ]
    return (_table(head, rows) + f"\n\n{BOUND}") if rows else "_No results yet._"


def block_findings(docs: list[dict]) -> str:
    """Facts read off the results, one bullet each (the prose explains them)."""
    out = []
    for label in R.labels(docs):
        lines = []
        by_t = F.cpu_threads(docs, label)
        if best := R.best_per_size(R.records(docs, "cpu", label)):
            lines.append(
                "Fastest thread count per grid — "
                + ", ".join(f"{F.size(r)}: {r['threads']}" for r in best)
            )
        cores = (R.document(docs, "cpu", label) or {}).get("parameters", {}).get("cores")
        for t in (t for t in sorted(by_t) if cores in by_t and t > cores):
            text = ", ".join(
                f"{F.size(r)} {F.ratio(r, by_t[cores][p]):.2f}"
                for p, r in sorted(by_t[t].items())
                if p in by_t[cores]
            )
            lines.append(
                f"{t} threads ({t / cores:g}x cores) against {cores}, speed ratio — {text}"
            )
        lines += [
            x
            for x in (
                F.cpu_scaling(docs, label),
                F.engines_lead(docs, label),
                F.graphics_lead(docs, label),
            )
            if x
        ]
        cpu = F.by_points(best)
        for b in F.GPU_BACKENDS:
            g = F.by_points(F.gpu_default(docs, label, b))
            ahead = [p for p in sorted(set(g) & set(cpu)) if F.ratio(g[p], cpu[p]) > 1]
            if ahead:
                lines.append(
                    f"{F.BACKEND_NAMES[b]} is faster than the best CPU run from {F.size(g[ahead[0]])} on ({F.ratio(g[ahead[0]], cpu[ahead[0]]):.1f}x there)"
                )
            if fastest := R.best_per_size(F.gpu_variants(docs, label, b)):
                lines.append(
                    f"{F.BACKEND_NAMES[b]}, fastest steps per launch per grid — "
                    + ", ".join(f"{F.size(r)}: {r['steps_per_pass']}" for r in fastest)
                )
        for c in (R.document(docs, "gpu", label) or {}).get("calls") or []:
            lines.append(
                f"{c['backend']} at {F.size(c)}: after one warm-up call, calls of step({c['steps_per_call']}) take {min(c['us_per_step']):.2f}–{c['max_us_per_step']:.2f} µs per step"
            )
        out += [f"- `{label}`: {line}." for line in lines]
    return "\n".join(out) or "_No results yet._"


FIGURES = {
    "cpu": (
        ("cpu",),
        "Left: time per step; right: point-steps per second (bars: slowest to fastest repeat; crosses: criterion's native timings). "
        + BOUND,
    ),
    "engines": (
        ("cpu", "gpu", "baseline"),
        "Solid: each engine as it runs by default; dashed: the fastest steps-per-launch setting at each size (a choice per size, not a mode). "
        + BOUND,
    ),
    "graphics": (
        ("graphics",),
        "Frames per second of frames of 1 or 10 steps: physics only, then with the positions copied to the host, then with one frame drawn.",
    ),
}


def block_figure(stem: str, docs: list[dict], figures: str = "figures") -> str:
    """Each machine's figure ``stem``, with its caption."""
    kinds, caption = FIGURES[stem]
    labels = [label for label in R.labels(docs) if any(R.document(docs, k, label) for k in kinds)]
    links = [f"![{stem}, {label}]({figures}/{stem}-{label}.png)" for label in labels]
    return "\n\n".join(links) + f"\n\n*{caption}*" if links else "_No figures yet._"


BLOCKS: dict[str, Callable[[list[dict]], str]] = {
    "machines": block_machines,
    "findings": block_findings,
    "cpu": lambda docs: _per_label(docs, partial(_cpu_table, docs), "CPU"),
    "engines": lambda docs: _per_label(docs, partial(_engines_table, docs), "engine"),
    "gpu-variants": lambda docs: _per_label(docs, partial(_variants_table, docs), "GPU variant"),
    "gpu-calls": lambda docs: _per_label(docs, partial(_calls_table, docs), "GPU call-pattern"),
    "graphics": lambda docs: _per_label(docs, partial(_graphics_table, docs), "graphics"),
    "limits": block_limits,
    **{f"figures-{stem}": partial(block_figure, stem) for stem in FIGURES},
}


def update_document(docs: list[dict], path: str | Path = DOC_PATH) -> list[str]:
    """Fill every marked block of the document; returns the names filled."""
    path = Path(path)
    filled = []

    def fill(match: re.Match) -> str:
        make = BLOCKS.get(match.group("name"))
        if make is None:
            return match.group(0)
        filled.append(match.group("name"))
        return match.group(1) + make(docs).rstrip() + "\n" + match.group(4)

    path.write_text(_MARKER.sub(fill, path.read_text()))
    return filled
