"""What the results say, in words: engine names, and the findings that the report lists
and the figures' titles state. Each finding is computed from the records, never typed."""

from __future__ import annotations

from collections.abc import Iterable

from . import results as R
from .gpu import GPU_BACKENDS

BACKEND_NAMES = {"cpu": "CPU (Rust)", "cuda": "CUDA bit-exact", "cuda-fast": "CUDA fast mode"}
BACKEND_NAMES |= {"numpy": "NumPy baseline", "cpu-native": "criterion (native Rust)"}


def size(rec: dict) -> str:
    return f"{rec['rows']}²" if rec["rows"] == rec["cols"] else f"{rec['rows']}x{rec['cols']}"


def threads(n: int | None) -> str:
    return f"{n} thread" + ("" if n == 1 else "s")


def steps(k: int, per: str) -> str:
    return f"{k} step{'s' * (k != 1)}/{per}"


def engine(rec: dict, variant: bool = True) -> str:
    """``CPU (Rust), 16 threads``, ``CUDA fast mode, 4 steps/launch``, ``NumPy baseline``."""
    name = BACKEND_NAMES.get(rec["backend"], rec["backend"])
    if rec.get("threads") and rec["backend"] in ("cpu", "cpu-native"):
        name += f", {threads(rec['threads'])}"
    if variant and (k := rec.get("steps_per_pass_asked")) is not None:
        name += ", " + steps(k, "pass" if rec["backend"] == "cpu" else "launch")
    return name


def ratio(a: dict | None, b: dict | None) -> float | None:
    return a["point_steps_per_s"] / b["point_steps_per_s"] if a and b else None


def by_points(recs) -> dict[int, dict]:
    return {r["points"]: r for r in recs}


def groups(recs, key) -> dict:
    """Records by ``key(record)``, keys in the order first seen, each list by size."""
    out: dict = {}
    for r in recs:
        out.setdefault(key(r), []).append(r)
    return {k: sorted(v, key=lambda r: r["points"]) for k, v in out.items()}


def _range(ratios: Iterable[float | None], digits: int = 2) -> str:
    xs = [x for x in ratios if x is not None]
    lo, hi = f"{min(xs):.{digits}f}", f"{max(xs):.{digits}f}"
    return f"{lo}×" if lo == hi else f"{lo}–{hi}×"


def cpu_threads(docs: list[dict], label: str) -> dict[int, dict[int, dict]]:
    """CPU records at the engine's default depth: {threads: {points: record}}."""
    recs = [r for r in R.records(docs, "cpu", label) if R.is_default(r)]
    return {t: by_points(v) for (t,), v in groups(recs, lambda r: (r["threads"],)).items()}


def gpu_default(docs: list[dict], label: str, backend: str, default: bool = True) -> list[dict]:
    """GPU records of ``backend`` at its default settings (or, not ``default``, the others)."""
    recs = R.records(docs, "gpu", label, backend=backend)
    return [r for r in recs if R.is_default(r) == default]


def cpu_scaling(docs: list[dict], label: str) -> str | None:
    """One thread per core against one thread, and more threads against one per core."""
    by_t, parts = cpu_threads(docs, label), []
    cores = (R.document(docs, "cpu", label) or {}).get("parameters", {}).get("cores")
    if cores not in by_t:
        return None
    if 1 in by_t and cores != 1 and (common := sorted(set(by_t[1]) & set(by_t[cores]))):
        x, p = ratio(by_t[cores][common[-1]], by_t[1][common[-1]]), by_t[1][common[-1]]
        parts.append(f"One thread per core ({cores}) runs {x:.1f}× one thread at {size(p)}")
    more = [t for t in sorted(by_t) if t > cores]
    if xs := [ratio(by_t[t][p], by_t[cores][p]) for t in more for p in by_t[t] if p in by_t[cores]]:
        parts.append(f"{' and '.join(map(str, more))} threads run {_range(xs)} as fast as {cores}")
    return "; ".join(parts) or None


def gpu_lead(docs: list[dict], label: str) -> str | None:
    """How far each GPU engine is ahead of the best CPU run, at the largest common size."""
    cpu = by_points(R.best_per_size(R.records(docs, "cpu", label)))
    gpus = [(b, by_points(gpu_default(docs, label, b))) for b in GPU_BACKENDS]
    if not (gpus := [(b, g) for b, g in gpus if set(g) & set(cpu)]):
        return None
    p = max(set(cpu).intersection(*(g for _, g in gpus)))
    lead = " and ".join(f"{BACKEND_NAMES[b]} {ratio(g[p], cpu[p]):.0f}×" for b, g in gpus)
    return f"At {size(cpu[p])}, {lead} as fast as the best CPU run"


def numpy_lead(docs: list[dict], label: str) -> str | None:
    cpu = by_points(R.best_per_size(R.records(docs, "cpu", label)))
    base = by_points(R.records(docs, "baseline", label))
    xs = [ratio(cpu[p], base[p]) for p in sorted(set(cpu) & set(base))]
    return f"The CPU engine runs {_range(xs, 1)} as fast as the NumPy baseline" if xs else None


def extra_s(base: dict | None, rec: dict | None) -> float | None:
    """Seconds a frame of ``rec`` takes beyond the same frame of ``base``."""
    if base and rec:
        return rec["median_s"] / rec["frames"] - base["median_s"] / base["frames"]
    return None


def draw_shares(doc: dict) -> dict[tuple, float]:
    """Share of each drawn frame spent drawing, by (backend, points, substeps)."""
    index = {(r["backend"], r["points"], r["substeps"], r["mode"]): r for r in doc["records"]}
    return {
        k[:3]: extra_s(index[(*k[:3], "physics")], r) / (r["median_s"] / r["frames"])
        for k, r in index.items()
        if k[3] == "draw" and (*k[:3], "physics") in index
    }


def graphics_lead(docs: list[dict], label: str) -> str | None:
    if not (doc := R.document(docs, "graphics", label)) or not (shares := draw_shares(doc)):
        return None
    share = _range([100 * x for x in shares.values()], 0)[:-1]
    drawn = groups([r for r in doc["records"] if r["mode"] == "draw"], lambda r: r["substeps"])
    fps = [[r["fps"] for r in v if r["points"] == p] for v in drawn.values() for p in by_points(v)]
    alike = all(len(v) > 1 and max(v) / min(v) < 1.5 for v in fps)  # several engines, alike
    same = ", so with drawing every engine gives about the same frame rate" if alike else ""
    return f"Drawing takes {share}% of each drawn frame{same}"


def title(stem: str, docs: list[dict], label: str) -> str:
    """What figure ``stem`` of ``label`` shows: its finding."""
    if stem == "cpu":
        return cpu_scaling(docs, label) or "The CPU engine at each thread count"
    if stem == "engines":
        return gpu_lead(docs, label) or numpy_lead(docs, label) or "The engines side by side"
    return graphics_lead(docs, label) or "Frame rates with and without drawing"


def drawn_by(doc: dict) -> str | None:
    """Which renderer drew the ``draw`` frames, and how."""
    renderer = next((r["gl_renderer"] for r in doc["records"] if r.get("gl_renderer")), None)
    if renderer is None:
        return None
    if "(EGL" in renderer:
        name = renderer.split("(EGL")[0].split("/")[0].strip()
        return f"Drawn through EGL (moderngl, no Qt window) on {name}, a compute card"
    software = ": OpenGL in software, on the CPU" if "llvmpipe" in renderer else ""
    return f"Drawn by the viewer (Qt) on {renderer}{software}"


def machine(doc: dict) -> str:
    cpu, gpu = doc["hardware"].get("cpu") or {}, doc["hardware"].get("gpu") or {}
    text = f"{cpu.get('model', '?')}, {cpu.get('available_cpus', '?')} CPUs"
    return text + (f"; {gpu['name']}" if gpu.get("name") else "")
