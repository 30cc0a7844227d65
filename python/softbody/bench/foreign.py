"""Results made by other tools, turned into this harness's documents.

- criterion (``cargo bench --bench step``) leaves ``target/criterion/<group>/<size>/
  <threads>/new/{benchmark,estimates}.json``; :func:`criterion_document` summarises
  them (run it on the machine that ran the bench: it stamps this machine's hardware).
- benches/gpu_bench.py writes its own JSON (every engine variant, mode x steps per
  pass, per size); :func:`convert` maps it to a ``gpu_bench`` document, and any other
  JSON with a list of per-size entries (``rows``/``cols`` and a time or rate per step)
  to a ``gpu`` document. Such files name no machine label; :func:`adopt_labels` gives
  them the label of the sweep documents measured on the same GPU.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from .results import BYTES_PER_POINT_STEP, SCHEMA, new_document

CRITERION_DIR = Path("target/criterion")
_SIZE = re.compile(r"(\d+)x(\d+)")
_THREADS = re.compile(r"(\d+)[ _-]?threads?")


# --- criterion --------------------------------------------------------------------------
def read_criterion(root: str | Path = CRITERION_DIR) -> list[dict]:
    """One record per criterion benchmark whose id names a grid size ``RxC``."""
    out = []
    for bench_file in sorted(Path(root).glob("**/new/benchmark.json")):
        estimates_file = bench_file.with_name("estimates.json")
        if not estimates_file.exists():
            continue
        bench = json.loads(bench_file.read_text())
        est = json.loads(estimates_file.read_text())
        full_id = bench.get("full_id") or bench_file.parent.parent.relative_to(root).as_posix()
        size = _SIZE.search(full_id)
        if size is None:
            continue
        rows, cols = int(size.group(1)), int(size.group(2))
        threads = _THREADS.search(full_id)
        median = est["median"]
        ns = median["point_estimate"]
        lo = median.get("confidence_interval", {}).get("lower_bound", ns)
        hi = median.get("confidence_interval", {}).get("upper_bound", ns)
        elements = (bench.get("throughput") or {}).get("Elements")
        steps = elements / (rows * cols) if elements else None
        rec = {
            "backend": "cpu-native",
            "id": full_id,
            "threads": int(threads.group(1)) if threads else None,
            "rows": rows,
            "cols": cols,
            "points": rows * cols,
            "steps": steps,
            "median_s": ns * 1e-9,
            "min_s": lo * 1e-9,
            "max_s": hi * 1e-9,
            "spread": "95% confidence interval of criterion's median",
        }
        if steps:
            rec["step_s"] = rec["median_s"] / steps
            rec["point_steps_per_s"] = elements / rec["median_s"]
            rec["point_steps_per_s_min"] = elements / rec["max_s"]
            rec["point_steps_per_s_max"] = elements / rec["min_s"]
            rec["effective_gbps"] = rec["point_steps_per_s"] * BYTES_PER_POINT_STEP / 1e9
        out.append(rec)
    return out


def criterion_document(
    root: str | Path = CRITERION_DIR, machine: dict | None = None, label: str | None = None
) -> dict:
    """A ``criterion`` document of everything under ``root``; raises if there is nothing."""
    from . import hardware

    recs = read_criterion(root)
    if not recs:
        raise FileNotFoundError(
            f"no criterion results with a grid size under {root}; run cargo bench --bench step"
        )
    doc = new_document(
        "criterion", {"source": str(root)}, machine or hardware.describe_machine(), label
    )
    doc["records"] = recs
    return doc


# --- other JSON ---------------------------------------------------------------------------
_RATE_KEYS = ("point_steps_per_s", "point_steps_per_second", "throughput")
_STEP_TIME_KEYS = {"step_s": 1.0, "seconds_per_step": 1.0, "ms_per_step": 1e-3, "us_per_step": 1e-6}


def _entries(raw: dict) -> list[dict] | None:
    for key in ("records", "results", "points", "measurements"):
        value = raw.get(key)
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            return value
    return None


def _record(entry: dict) -> dict | None:
    rows, cols = entry.get("rows"), entry.get("cols")
    if rows is None and "n" in entry:
        rows = cols = entry["n"]
    if not isinstance(rows, int) or not isinstance(cols, int):
        return None
    points = rows * cols
    rate = next((entry[k] for k in _RATE_KEYS if isinstance(entry.get(k), (int, float))), None)
    step_s = next(
        (
            entry[k] * scale
            for k, scale in _STEP_TIME_KEYS.items()
            if isinstance(entry.get(k), (int, float))
        ),
        None,
    )
    if rate is None and step_s:
        rate = points / step_s
    if step_s is None and rate:
        step_s = points / rate
    if rate is None:
        return None
    rec = {k: v for k, v in entry.items() if isinstance(v, (int, float, str, bool, type(None)))}
    rec.update(
        backend=str(entry.get("backend", "cuda")),
        rows=rows,
        cols=cols,
        points=points,
        step_s=step_s,
        point_steps_per_s=rate,
        point_steps_per_s_min=entry.get("point_steps_per_s_min", rate),
        point_steps_per_s_max=entry.get("point_steps_per_s_max", rate),
        effective_gbps=rate * BYTES_PER_POINT_STEP / 1e9,
    )
    return rec


def _stat(value, key: str = "median"):
    return value.get(key) if isinstance(value, dict) else value


def _from_gpu_bench(raw: dict, path: Path) -> dict | None:
    """benches/gpu_bench.py output: results with mode, steps_per_pass, point_steps_per_s."""
    entries = raw.get("results")
    if not isinstance(entries, list) or not entries or "steps_per_pass" not in entries[0]:
        return None
    hw = raw.get("hardware") or {}
    recs = []
    for e in entries:
        rows, cols = e["rows"], e["cols"]
        rate = e["point_steps_per_s"]
        call = e.get("seconds_per_call_event") or {}
        recs.append(
            {
                "backend": f"cuda {e['mode']} x{e['steps_per_pass']}",
                "mode": e["mode"],
                "steps_per_pass": e["steps_per_pass"],
                "threads": None,
                "rows": rows,
                "cols": cols,
                "points": rows * cols,
                "steps": e.get("steps_per_call"),
                "repeats": _stat(call, "n"),
                "median_s": _stat(call),
                "min_s": _stat(call, "min"),
                "max_s": _stat(call, "max"),
                "step_s": e["us_per_step_event"] * 1e-6,
                "point_steps_per_s": _stat(rate),
                "point_steps_per_s_min": _stat(rate, "min"),
                "point_steps_per_s_max": _stat(rate, "max"),
                "effective_gbps": _stat(rate) * BYTES_PER_POINT_STEP / 1e9,
                "min_bytes_per_point_step": e.get("min_bytes_per_point_step"),
            }
        )
    copy = _stat((raw.get("copy_bandwidth") or {}).get("GBps"))
    gpu = {"name": hw.get("card"), "driver": hw.get("driver")}
    gpu.update({k: hw[k] for k in ("compute_capability", "multiprocessors") if k in hw})
    software = {k: hw.get(k) for k in ("python", "cupy", "cuda_runtime", "nvrtc")}
    return {
        "schema": SCHEMA,
        "kind": "gpu_bench",
        "label": raw.get("label"),
        "timestamp": raw.get("date"),
        "hardware": {"cpu": None, "gpu": gpu},
        "software": software,
        "parameters": {"timing": raw.get("timing"), "bytes_model": raw.get("bytes_model")},
        "bandwidth": {"device_copy": {"gbps": copy}} if copy else {},
        "records": recs,
        "skipped": [
            {"what": str(f), "reason": "gpu_bench failure"} for f in raw.get("failures", [])
        ],
        "source": str(path),
    }


def adopt_labels(docs: list[dict]) -> None:
    """Give each unlabelled document the label of the sweeps run on the same GPU."""
    from .hardware import gpu_slug

    by_gpu: dict[str, set[str]] = {}
    for doc in docs:
        name = ((doc.get("hardware") or {}).get("gpu") or {}).get("name")
        if doc.get("label") and name:
            by_gpu.setdefault(name, set()).add(doc["label"])
    for doc in docs:
        if doc.get("label"):
            continue
        name = ((doc.get("hardware") or {}).get("gpu") or {}).get("name") or "unknown-gpu"
        labels = by_gpu.get(name, set())
        doc["label"] = labels.pop() if len(labels) == 1 else gpu_slug(name)


def convert(raw: object, path: Path) -> dict | None:
    """A document from foreign JSON, or None if it holds nothing this harness reads."""
    if not isinstance(raw, dict) or raw.get("schema") == SCHEMA:
        return None
    return _from_gpu_bench(raw, path) or _from_entries(raw, path)


def _from_entries(raw: dict, path: Path) -> dict | None:
    """Any JSON with a list of per-size entries (rows, cols, a step time or rate)."""
    entries = _entries(raw)
    if entries is None:
        return None
    recs = [r for r in map(_record, entries) if r is not None]
    if not recs:
        return None
    hardware = raw.get("hardware") or {"gpu": raw.get("gpu") or raw.get("device")}
    label = raw.get("label")
    kind = raw.get("kind") if raw.get("kind") in ("cpu", "gpu") else "gpu"
    return {
        "schema": SCHEMA,
        "kind": kind,
        "label": str(label) if label else None,
        "timestamp": raw.get("timestamp"),
        "hardware": hardware,
        "software": raw.get("software", {}),
        "parameters": raw.get("parameters", {}),
        "bandwidth": raw.get("bandwidth", {}),
        "records": recs,
        "skipped": [],
        "source": str(path),
    }
