"""Markdown tables and findings from result documents, written into docs/performance.md.

The document holds marker pairs ``<!-- bench:NAME -->`` ... ``<!-- /bench:NAME -->``;
:func:`update_document` replaces what lies between each pair with the generated block
NAME (see :data:`BLOCKS`), and leaves every other line as it was.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from . import results as R

DOC_PATH = Path("docs/performance.md")
_MARKER = re.compile(r"(<!-- bench:(?P<name>[\w-]+) -->\n)(.*?)(<!-- /bench:(?P=name) -->)", re.S)


def _m(rate: float | None) -> str:
    """Million point-steps per second."""
    return "–" if rate is None else f"{rate / 1e6:,.0f}" if rate >= 1e8 else f"{rate / 1e6:,.1f}"


def _size(rec: dict) -> str:
    return f"{rec['rows']}²" if rec["rows"] == rec["cols"] else f"{rec['rows']}x{rec['cols']}"


def _gb(x: float | None) -> str:
    return "–" if not x else f"{x:,.1f}"


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _rate(rec: dict | None) -> float | None:
    return rec["point_steps_per_s"] if rec else None


def _times(a: dict | None, b: dict | None) -> str:
    """How many times as fast a is as b."""
    return f"{a['point_steps_per_s'] / b['point_steps_per_s']:,.1f}x" if a and b else "–"


def _by_points(recs: list[dict]) -> dict[int, dict]:
    return {r["points"]: r for r in recs}


def block_machines(docs: list[dict]) -> str:
    rows = []
    for label in R.labels(docs):
        doc = next(d for d in docs if d["label"] == label)
        cpu_doc = R.document(docs, "cpu", label)
        gpu_doc = R.document(docs, "gpu", label)
        hw = doc.get("hardware") or {}
        cpu, gpu = hw.get("cpu") or {}, hw.get("gpu") or {}
        host = (cpu_doc or {}).get("bandwidth", {}).get("host_copy") or {}
        one = (host.get("single_thread") or {}).get("gbps")
        mem = cpu.get("memory_bytes")
        rows.append(
            [
                f"`{label}`",
                str(cpu.get("model", "?")),
                f"{cpu.get('available_cpus', '?')} ({cpu.get('physical_cores') or '?'} cores)",
                f"{mem / 2**30:,.0f} GiB" if mem else "?",
                f"{gpu.get('name')} (driver {gpu.get('driver', '?')})" if gpu.get("name") else "–",
                f"{_gb(one)} / {_gb(host.get('gbps'))}",
                _gb(R.device_copy_gbps(gpu_doc)),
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
    return _table(head, rows)


def block_cpu(docs: list[dict]) -> str:
    parts = []
    for label in R.labels(docs):
        doc = R.document(docs, "cpu", label)
        if doc is None or not doc["records"]:
            continue
        threads = sorted({r["threads"] for r in doc["records"]})
        by_threads = {
            t: _by_points([r for r in doc["records"] if r["threads"] == t]) for t in threads
        }
        sizes = sorted({r["points"]: r for r in doc["records"]}.values(), key=lambda r: r["points"])
        rows = [
            [_size(s)]
            + [_m(by_threads[t].get(s["points"], {}).get("point_steps_per_s")) for t in threads]
            for s in sizes
        ]
        parts.append(
            f"`{label}`, million point-steps/s (median of {doc['parameters'].get('repeats')} repeats):\n\n"
            + _table(["grid"] + [f"{t} threads" for t in threads], rows)
        )
    return "\n\n".join(parts) or "_No CPU results yet._"


def block_engines(docs: list[dict]) -> str:
    parts = []
    for label in R.labels(docs):
        cpu, gpu, base = (R.document(docs, k, label) for k in ("cpu", "gpu", "baseline"))
        best = _by_points(R.best_per_size(cpu["records"])) if cpu else {}
        g = _by_points(gpu["records"]) if gpu else {}
        b = _by_points(base["records"]) if base else {}
        points = sorted(set(best) | set(g) | set(b))
        if not points or not (best or g):
            continue
        rows = []
        for p in points:
            c, gr, br = best.get(p), g.get(p), b.get(p)
            rec = c or gr or br
            rows.append(
                [
                    _size(rec),
                    _m(_rate(c)) + (f" ({c['threads']})" if c else ""),
                    _m(_rate(gr)),
                    _m(_rate(br)),
                    _times(gr, c),
                    _times(c, br),
                ]
            )
        head = ["grid", "CPU best (threads)", "GPU", "NumPy", "GPU / CPU", "CPU / NumPy"]
        parts.append(f"`{label}`, million point-steps/s:\n\n" + _table(head, rows))
    return "\n\n".join(parts) or "_No engine results yet._"


def block_graphics(docs: list[dict]) -> str:
    parts = []
    for label in R.labels(docs):
        doc = R.document(docs, "graphics", label)
        if doc is None or not doc["records"]:
            continue
        modes = [
            m
            for m in ("physics", "readback", "draw")
            if any(r["mode"] == m for r in doc["records"])
        ]
        keys = sorted({(r["backend"], r["points"], r["substeps"]) for r in doc["records"]})
        index = {(r["backend"], r["points"], r["substeps"], r["mode"]): r for r in doc["records"]}
        rows = []
        for backend, points, substeps in keys:
            recs = [index.get((backend, points, substeps, m)) for m in modes]
            first = next(r for r in recs if r)
            row = [backend, _size(first), str(substeps)]
            row += [f"{r['fps']:,.0f}" if r else "–" for r in recs]
            phys, draw = (
                index.get((backend, points, substeps, "physics")),
                index.get((backend, points, substeps, "draw")),
            )
            cost = (
                (draw["median_s"] / draw["frames"] - phys["median_s"] / phys["frames"])
                if phys and draw
                else None
            )
            row.append("–" if cost is None else f"{cost * 1e3:,.2f}")
            rows.append(row)
        head = (
            ["backend", "grid", "steps/frame"]
            + [f"{m} frames/s" for m in modes]
            + ["drawing ms/frame"]
        )
        skipped = "; ".join(f"{s['what']}: {s['reason']}" for s in doc.get("skipped", []))
        parts.append(
            f"`{label}`:\n\n"
            + _table(head, rows)
            + (f"\n\nNot measured: {skipped}" if skipped else "")
        )
    return "\n\n".join(parts) or "_No graphics results yet._"


def block_limits(docs: list[dict]) -> str:
    rows = []
    for label in R.labels(docs):
        for kind, bound in (("cpu", R.host_copy_gbps), ("gpu", R.device_copy_gbps)):
            doc = R.document(docs, kind, label)
            if doc is None or not doc["records"]:
                continue
            largest = max(r["points"] for r in doc["records"])
            rec = max(
                (r for r in doc["records"] if r["points"] == largest),
                key=lambda r: r["point_steps_per_s"],
            )
            limit = bound(doc)
            rows.append(
                [
                    f"`{label}`",
                    f"{kind} ({rec.get('threads')} threads)" if kind == "cpu" else kind,
                    _size(rec),
                    _gb(rec["effective_gbps"]),
                    _gb(limit),
                    f"{100 * rec['effective_gbps'] / limit:.0f}%" if limit else "–",
                ]
            )
    head = [
        "machine",
        "engine",
        "largest grid",
        "effective GB/s (24 B/point-step)",
        "copy GB/s",
        "of copy",
    ]
    return _table(head, rows) if rows else "_No results yet._"


def _ratio_at(a: dict[int, dict], b: dict[int, dict], p: int) -> float | None:
    if p in a and p in b:
        return a[p]["point_steps_per_s"] / b[p]["point_steps_per_s"]
    return None


def block_findings(docs: list[dict]) -> str:
    """Facts read off the results, one bullet each (the prose explains them)."""
    lines = []
    for label in R.labels(docs):
        cpu, gpu, base = (R.document(docs, k, label) for k in ("cpu", "gpu", "baseline"))
        if cpu and cpu["records"]:
            cores = cpu["parameters"].get("cores")
            by_t = {}
            for r in cpu["records"]:
                by_t.setdefault(r["threads"], {})[r["points"]] = r
            best = R.best_per_size(cpu["records"])
            winners = ", ".join(f"{_size(r)}: {r['threads']}" for r in best)
            lines.append(f"`{label}`: fastest thread count per grid — {winners}.")
            if cores in by_t:
                for mult in (2, 4):
                    t = mult * cores
                    if t in by_t:
                        ratios = [_ratio_at(by_t[t], by_t[cores], p) for p in sorted(by_t[cores])]
                        text = ", ".join(
                            f"{_size(by_t[cores][p])} {x:.2f}"
                            for p, x in zip(sorted(by_t[cores]), ratios, strict=True)
                            if x
                        )
                        lines.append(
                            f"`{label}`: {mult}x cores ({t} threads) vs cores, speed ratio — {text}."
                        )
                if 1 in by_t and cores != 1:
                    p = max(by_t[cores])
                    x = _ratio_at(by_t[cores], by_t[1], p)
                    if x:
                        lines.append(
                            f"`{label}`: {cores} threads vs 1 at {_size(by_t[1][p])}: {x:.1f}x."
                        )
        if gpu and gpu["records"] and cpu and cpu["records"]:
            best = _by_points(R.best_per_size(cpu["records"]))
            g = _by_points(gpu["records"])
            common = sorted(set(best) & set(g))
            ahead = [p for p in common if g[p]["point_steps_per_s"] > best[p]["point_steps_per_s"]]
            if ahead:
                first = ahead[0]
                lines.append(
                    f"`{label}`: the GPU is faster than the best CPU run from {_size(g[first])} on "
                    f"({_ratio_at(g, best, first):.1f}x there, {_ratio_at(g, best, common[-1]):.1f}x at "
                    f"{_size(g[common[-1]])})."
                )
            elif common:
                lines.append(
                    f"`{label}`: the GPU is not faster than the CPU at any common grid size."
                )
        if base and base["records"] and cpu and cpu["records"]:
            best = _by_points(R.best_per_size(cpu["records"]))
            b = _by_points(base["records"])
            ratios = [_ratio_at(best, b, p) for p in sorted(set(best) & set(b))]
            ratios = [x for x in ratios if x]
            if ratios:
                lines.append(
                    f"`{label}`: the CPU engine is {min(ratios):.1f}x to {max(ratios):.1f}x as fast as "
                    "the NumPy baseline."
                )
    return "\n".join(f"- {line}" for line in lines) or "_No results yet._"


def block_figures(docs: list[dict], figures: str = "figures") -> str:
    lines = []
    for label in R.labels(docs):
        for kind, stem, title in (
            ("cpu", "cpu", "CPU engine: time per step and throughput per thread count"),
            (None, "engines", "GPU vs CPU vs NumPy"),
            ("graphics", "graphics", "With and without drawing"),
        ):
            has = (
                R.document(docs, kind, label) is not None
                if kind
                else any(R.document(docs, k, label) for k in ("cpu", "gpu"))
            )
            if has:
                lines.append(f"![{title}, {label}]({figures}/{stem}-{label}.png)")
    return "\n\n".join(lines) or "_No figures yet._"


BLOCKS: dict[str, Callable[[list[dict]], str]] = {
    "machines": block_machines,
    "cpu": block_cpu,
    "engines": block_engines,
    "graphics": block_graphics,
    "limits": block_limits,
    "findings": block_findings,
    "figures": block_figures,
}


def update_document(docs: list[dict], path: str | Path = DOC_PATH) -> list[str]:
    """Fill every marked block of the document; returns the names filled."""
    path = Path(path)
    text = path.read_text()
    filled = []

    def fill(match: re.Match) -> str:
        name = match.group("name")
        make = BLOCKS.get(name)
        if make is None:
            return match.group(0)
        filled.append(name)
        return match.group(1) + make(docs).rstrip() + "\n" + match.group(4)

    path.write_text(_MARKER.sub(fill, text))
    return filled
