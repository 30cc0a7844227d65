"""Markdown tables and findings from result documents, written into docs/performance.md.

The document holds marker pairs ``<!-- bench:NAME -->`` ... ``<!-- /bench:NAME -->``;
:func:`update_document` replaces what lies between each pair with the generated block
NAME (see :data:`BLOCKS`), and leaves every other line as it was.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import partial
from pathlib import Path

from . import results as R

DOC_PATH = Path("docs/performance.md")
_MARKER = re.compile(r"(<!-- bench:(?P<name>[\w-]+) -->\n)(.*?)(<!-- /bench:(?P=name) -->)", re.S)


def _m(rate: float | None) -> str:
    """Million point-steps per second."""
    return "–" if rate is None else f"{rate / 1e6:,.0f}" if rate >= 1e8 else f"{rate / 1e6:,.1f}"


def _size(rec: dict) -> str:
    return f"{rec['rows']}²" if rec["rows"] == rec["cols"] else f"{rec['rows']}x{rec['cols']}"


def _threads(n: int | None) -> str:
    return f"{n} thread" + ("" if n == 1 else "s")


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


def _records(doc: dict | None) -> list[dict]:
    return doc["records"] if doc else []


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
    return _table(head, rows) if rows else "_No results yet._"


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
            + _table(["grid"] + [_threads(t) for t in threads], rows)
        )
    return "\n\n".join(parts) or "_No CPU results yet._"


def block_engines(docs: list[dict]) -> str:
    parts = []
    for label in R.labels(docs):
        cpu_doc, gpu_doc, base_doc = (
            R.document(docs, k, label) for k in ("cpu", "gpu", "baseline")
        )
        cpu = _by_points(R.best_per_size(_records(cpu_doc)))
        gpu_recs = _records(gpu_doc)
        # The bit-exact engine ("cuda") and its fast mode ("cuda-fast") side by side.
        exact = _by_points([r for r in gpu_recs if r.get("backend") != "cuda-fast"])
        fast = _by_points([r for r in gpu_recs if r.get("backend") == "cuda-fast"])
        base = _by_points(_records(base_doc))
        if not (cpu or exact or fast):
            continue
        rows = []
        for p in sorted(set(cpu) | set(exact) | set(fast) | set(base)):
            c, g, f, b = cpu.get(p), exact.get(p), fast.get(p), base.get(p)
            row = [_size(c or g or f or b), _m(_rate(c)) + (f" ({c['threads']})" if c else "")]
            row += [_m(_rate(g)), _m(_rate(f)), _m(_rate(b))]
            row += [_times(g, c), _times(f, c), _times(c, b)]
            rows.append(row)
        head = ["grid", "CPU best (threads)", "CUDA bit-exact", "CUDA fast", "NumPy"]
        head += ["bit-exact / CPU", "fast / CPU", "CPU / NumPy"]
        parts.append(f"`{label}`, million point-steps/s:\n\n" + _table(head, rows))
    return "\n\n".join(parts) or "_No engine results yet._"


def _frame_s(rec: dict | None) -> float | None:
    return rec["median_s"] / rec["frames"] if rec else None


def _graphics_index(doc: dict) -> dict[tuple, dict]:
    return {(r["backend"], r["points"], r["substeps"], r["mode"]): r for r in doc["records"]}


def _extra_ms(index: dict, key: tuple, mode: str) -> float | None:
    """Milliseconds a frame in ``mode`` takes beyond the same frame without drawing."""
    base, other = _frame_s(index.get((*key, "physics"))), _frame_s(index.get((*key, mode)))
    return (other - base) * 1e3 if base is not None and other is not None else None


def _draw_share(index: dict, key: tuple) -> float | None:
    """The fraction of a drawn frame that goes to drawing."""
    extra, drawn = _extra_ms(index, key, "draw"), _frame_s(index.get((*key, "draw")))
    return extra / (drawn * 1e3) if extra is not None and drawn else None


def block_graphics(docs: list[dict]) -> str:
    parts = []
    for label in R.labels(docs):
        doc = R.document(docs, "graphics", label)
        if doc is None or not doc["records"]:
            continue
        index = _graphics_index(doc)
        modes = [m for m in ("physics", "readback", "draw") if any(k[3] == m for k in index)]
        rows = []
        for key in sorted({k[:3] for k in index}):
            recs = [index.get((*key, m)) for m in modes]
            first = next(r for r in recs if r)
            extra = [_extra_ms(index, key, m) for m in ("readback", "draw")]
            share = _draw_share(index, key)
            rows.append(
                [key[0], _size(first), str(key[2])]
                + [f"{r['fps']:,.0f}" if r else "–" for r in recs]
                + ["–" if x is None else f"{x:,.3f}" for x in extra]
                + ["–" if share is None else f"{100 * share:.0f}%"]
            )
        head = ["backend", "grid", "steps/frame"] + [f"{m} frames/s" for m in modes]
        head += ["readback ms/frame", "drawing ms/frame", "drawing share"]
        skipped = "; ".join(f"{s['what']}: {s['reason']}" for s in doc.get("skipped", []))
        parts.append(
            f"`{label}` (ms/frame: time beyond the same frame without drawing):\n\n"
            + _table(head, rows)
            + (f"\n\nNot measured: {skipped}" if skipped else "")
        )
    return "\n\n".join(parts) or "_No graphics results yet._"


def _engine_name(kind: str, rec: dict) -> str:
    if kind == "cpu":
        return f"CPU ({_threads(rec.get('threads'))})"
    if kind == "gpu":
        return "GPU" + (f" ({rec['engine_mode']} mode)" if rec.get("engine_mode") else "")
    return f"GPU, fastest variant ({rec['backend']})"


def block_limits(docs: list[dict]) -> str:
    rows = []
    for label in R.labels(docs):
        for kind, bound in (
            ("cpu", R.host_copy_gbps),
            ("gpu", R.device_copy_gbps),
            ("gpu_bench", R.device_copy_gbps),
        ):
            doc = R.document(docs, kind, label)
            if doc is None or not doc["records"]:
                continue
            recs = doc["records"]
            if kind == "gpu":  # one step per pass; gpu_bench's row has the fused variant's bytes
                recs = [r for r in recs if r.get("backend") != "cuda-fast"] or recs
            largest = max(r["points"] for r in recs)
            rec = max(
                (r for r in recs if r["points"] == largest),
                key=lambda r: r["point_steps_per_s"],
            )
            limit = bound(doc)
            moved = rec.get("min_bytes_per_point_step") or R.BYTES_PER_POINT_STEP
            gbps = rec["point_steps_per_s"] * moved / 1e9
            rows.append(
                [
                    f"`{label}`",
                    _engine_name(kind, rec),
                    _size(rec),
                    f"{moved:.3g}",
                    _gb(gbps),
                    _gb(limit),
                    f"{100 * gbps / limit:.0f}%" if limit else "–",
                ]
            )
    head = [
        "machine",
        "engine",
        "largest grid",
        "bytes/point-step",
        "effective GB/s",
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
                            f"`{label}`: cores ({_threads(cores)}) vs 1 thread at {_size(by_t[1][p])}: "
                            f"{x:.1f}x."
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
        graphics = R.document(docs, "graphics", label)
        if graphics and graphics["records"]:
            index = _graphics_index(graphics)
            for backend in sorted({k[0] for k in index}):
                points = max(k[1] for k in index if k[0] == backend)
                shares = [
                    (k[2], _draw_share(index, k))
                    for k in sorted({k[:3] for k in index})
                    if k[:2] == (backend, points)
                ]
                text = ", ".join(f"{100 * x:.0f}% at {n} steps/frame" for n, x in shares if x)
                if text:
                    size = _size(next(r for k, r in index.items() if k[:2] == (backend, points)))
                    lines.append(f"`{label}`: drawing {size} on {backend} takes {text}.")
    return "\n".join(f"- {line}" for line in lines) or "_No results yet._"


FIGURES = {
    "cpu": ("CPU engine: time per step and throughput per thread count", ("cpu",)),
    "engines": ("GPU vs CPU vs NumPy", ("cpu", "gpu")),
    "graphics": ("With and without drawing", ("graphics",)),
}


def block_figure(stem: str, docs: list[dict], figures: str = "figures") -> str:
    """Links to figure ``stem`` of every machine that has the results it is drawn from."""
    title, kinds = FIGURES[stem]
    lines = [
        f"![{title}, {label}]({figures}/{stem}-{label}.png)"
        for label in R.labels(docs)
        if any(R.document(docs, k, label) for k in kinds)
    ]
    return "\n\n".join(lines) or "_No figures yet._"


BLOCKS: dict[str, Callable[[list[dict]], str]] = {
    "machines": block_machines,
    "cpu": block_cpu,
    "engines": block_engines,
    "graphics": block_graphics,
    "limits": block_limits,
    "findings": block_findings,
    **{f"figures-{stem}": partial(block_figure, stem) for stem in FIGURES},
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
