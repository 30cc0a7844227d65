"""Result documents: one JSON file (and a CSV of its records) per sweep and machine.

A document is ``{"schema", "kind", "label", "timestamp", "hardware", "software",
"parameters", "bandwidth", "records", "skipped"}``; benches/results/README.md
describes every field. :func:`load_all` also reads what other tools leave in the
results folder: the GPU benchmark's JSON (benches/gpu_bench.py) and imported
criterion summaries.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import sys
from collections.abc import Iterable
from pathlib import Path

SCHEMA = "softbody-bench/1"
KINDS = ("cpu", "gpu", "graphics", "baseline", "criterion", "gpu_bench")
RESULTS_DIR = Path("benches/results")
BYTES_PER_POINT_STEP = 24  # read prev + cur, write next: 3 x float2 (DESIGN.md "Measuring")

CSV_FIELDS = (
    "label",
    "kind",
    "backend",
    "rows",
    "cols",
    "points",
    "threads",
    "mode",
    "substeps",
    "steps",
    "repeats",
    "median_s",
    "min_s",
    "max_s",
    "q1_s",
    "q3_s",
    "step_s",
    "point_steps_per_s",
    "point_steps_per_s_min",
    "point_steps_per_s_max",
    "effective_gbps",
    "fps",
    "resets",
    "engine_mode",
    "steps_per_pass",
    "gl_renderer",
    "times_s",
)


def new_document(kind: str, parameters: dict, machine: dict, label: str | None = None) -> dict:
    """An empty result document of a sweep, stamped with the machine and the time."""
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r} is not one of {', '.join(KINDS)}")
    return {
        "schema": SCHEMA,
        "kind": kind,
        "label": label or machine["label"],
        "timestamp": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "hardware": machine["hardware"],
        "software": machine["software"],
        "parameters": parameters,
        "bandwidth": {},
        "records": [],
        "skipped": [],
    }


def result_path(out_dir: str | Path, kind: str, label: str) -> Path:
    return Path(out_dir) / f"{kind}-{label}.json"


def write(doc: dict, out_dir: str | Path = RESULTS_DIR) -> tuple[Path, Path]:
    """Write ``<kind>-<label>.json`` and ``.csv`` into out_dir; returns both paths."""
    path = result_path(out_dir, doc["kind"], doc["label"])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, sort_keys=False) + "\n")
    csv_path = path.with_suffix(".csv")
    write_csv(doc, csv_path)
    return path, csv_path


def csv_rows(doc: dict) -> list[dict[str, object]]:
    rows = []
    for rec in doc.get("records", []):
        row = {name: rec.get(name, "") for name in CSV_FIELDS}
        row["label"] = doc.get("label", "")
        row["kind"] = doc.get("kind", "")
        row["times_s"] = " ".join(f"{t:.6g}" for t in rec.get("times_s", []))
        rows.append(row)
    return rows


def write_csv(doc: dict, path: str | Path) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerows(csv_rows(doc))


def read(path: str | Path) -> dict:
    """One of our documents; raises ValueError for anything else."""
    doc = json.loads(Path(path).read_text())
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ValueError(f"{path}: not a {SCHEMA} document")
    for key in ("kind", "label", "records"):
        if key not in doc:
            raise ValueError(f"{path}: missing {key!r}")
    return doc


def _warn(message: str) -> None:
    print(f"softbody bench: {message}", file=sys.stderr)


def load_all(paths: Iterable[str | Path] = (RESULTS_DIR,)) -> list[dict]:
    """Every result document in the given files and folders (``*.json``), sorted.

    Foreign JSON that a converter understands (benches/gpu_bench.py output) is
    converted and labelled after the sweeps run on the same GPU; anything else is
    skipped with a warning.
    """
    from .foreign import adopt_labels, convert

    files: list[Path] = []
    for p in map(Path, paths):
        files.extend(sorted(p.glob("*.json")) if p.is_dir() else [p])
    docs = []
    for f in files:
        try:
            raw = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            _warn(f"skipping {f}: {exc}")
            continue
        if isinstance(raw, dict) and raw.get("schema") == SCHEMA:
            docs.append(read(f))
            continue
        converted = convert(raw, f)
        if converted is None:
            _warn(f"skipping {f}: not a result document this harness understands")
        else:
            docs.append(converted)
    adopt_labels(docs)
    return sorted(docs, key=lambda d: (d["label"], KINDS.index(d["kind"])))


def records(docs: Iterable[dict], kind: str, label: str | None = None, **match) -> list[dict]:
    """Records of one kind (and label), with every given field equal to its value."""
    out = []
    for doc in docs:
        if doc["kind"] != kind or (label is not None and doc["label"] != label):
            continue
        for rec in doc["records"]:
            if all(rec.get(k) == v for k, v in match.items()):
                out.append(rec)
    return out


def labels(docs: Iterable[dict]) -> list[str]:
    return sorted({d["label"] for d in docs})


def document(docs: Iterable[dict], kind: str, label: str) -> dict | None:
    for doc in docs:
        if doc["kind"] == kind and doc["label"] == label:
            return doc
    return None


def best_per_size(recs: Iterable[dict]) -> list[dict]:
    """The fastest record at each grid size (e.g. the best thread count), by size."""
    best: dict[int, dict] = {}
    for rec in recs:
        old = best.get(rec["points"])
        if old is None or rec["point_steps_per_s"] > old["point_steps_per_s"]:
            best[rec["points"]] = rec
    return [best[p] for p in sorted(best)]


def host_copy_gbps(doc: dict | None) -> float | None:
    """The best host copy bandwidth a CPU sweep measured, GB/s."""
    return ((doc or {}).get("bandwidth", {}).get("host_copy") or {}).get("gbps")


def device_copy_gbps(doc: dict | None) -> float | None:
    """The device-to-device copy bandwidth a GPU sweep measured, GB/s."""
    return ((doc or {}).get("bandwidth", {}).get("device_copy") or {}).get("gbps")
