"""Result documents: one JSON file (and a CSV of its records) per sweep and machine;
benches/results/README.md describes every field."""

from __future__ import annotations

import csv
import datetime as _dt
import json
import sys
from collections.abc import Iterable
from pathlib import Path

from ..errors import ConfigError

SCHEMA = "softbody-bench/1"
KINDS = ("cpu", "gpu", "graphics", "baseline", "criterion", "terms", "ensemble")
RESULTS_DIR = Path("benches/results")
BYTES_PER_POINT_STEP = 24  # read prev + cur, write next: 3 x float2 (docs/performance.md)

CSV_FIELDS = (
    "label kind backend rows cols points threads steps_per_pass steps_per_pass_asked mode terms "
    "substeps steps repeats clock median_s min_s max_s q1_s q3_s spread step_s "
    "point_steps_per_s point_steps_per_s_min point_steps_per_s_max effective_gbps copy_gbps "
    "host_median_s fps resets gl_renderer times_s"
).split()


def new_document(kind: str, parameters: dict, machine: dict, label: str | None = None) -> dict:
    """An empty result document of a sweep, stamped with the machine and the time."""
    if kind not in KINDS:
        raise ConfigError("kind", kind, f"one of {', '.join(KINDS)}")
    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    doc = {"schema": SCHEMA, "kind": kind, "label": label or machine["label"], "timestamp": now}
    doc |= {"hardware": machine["hardware"], "software": machine["software"]}
    return doc | {"parameters": parameters, "bandwidth": {}, "records": [], "skipped": []}


def rates(work: float, steps: float, median_s: float, min_s: float, max_s: float) -> dict:
    """A record's rates: ``work`` point-steps (``steps`` steps) in the median, fastest and
    slowest time."""
    rate = work / median_s
    rec = {"step_s": median_s / steps, "point_steps_per_s": rate}
    rec |= {"point_steps_per_s_min": work / max_s, "point_steps_per_s_max": work / min_s}
    return rec | {"effective_gbps": rate * BYTES_PER_POINT_STEP / 1e9}


def write(doc: dict, out_dir: str | Path = RESULTS_DIR) -> tuple[Path, Path]:
    """Write ``<kind>-<label>.json`` and ``.csv`` into out_dir; returns both paths."""
    path = Path(out_dir) / f"{doc['kind']}-{doc['label']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1) + "\n")
    csv_path = path.with_suffix(".csv")
    with open(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS, extrasaction="ignore", restval="")
        writer.writeheader()
        for rec in doc["records"]:
            times = " ".join(f"{t:.6g}" for t in rec.get("times_s", []))
            writer.writerow({**rec, "label": doc["label"], "kind": doc["kind"], "times_s": times})
    return path, csv_path


def read(path: str | Path) -> dict:
    """One of our documents; raises ConfigError for anything else."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError("results file", str(path), f"a readable JSON file ({exc})") from None
    if not (isinstance(doc, dict) and doc.get("schema") == SCHEMA and doc.get("kind") in KINDS):
        raise ConfigError("results file", str(path), f"a {SCHEMA} document")
    return doc


def load_all(paths: Iterable[str | Path] = (RESULTS_DIR,)) -> list[dict]:
    """Every result document in the given files and folders (``*.json``), sorted;
    anything else is skipped with a warning."""
    files = [f for p in map(Path, paths) for f in (sorted(p.glob("*.json")) if p.is_dir() else [p])]
    docs = []
    for f in files:
        try:
            docs.append(read(f))
        except ConfigError as exc:
            print(f"softbody bench: skipping {f}: {exc}", file=sys.stderr)
    return sorted(docs, key=lambda d: (d["label"], KINDS.index(d["kind"])))


def labels(docs: Iterable[dict]) -> list[str]:
    return sorted({d["label"] for d in docs})


def document(docs: Iterable[dict], kind: str, label: str) -> dict | None:
    return next((d for d in docs if d["kind"] == kind and d["label"] == label), None)


def records(docs: Iterable[dict], kind: str, label: str, **match) -> list[dict]:
    """Records of one kind and label with every given field equal, by grid size."""
    recs = (document(docs, kind, label) or {}).get("records", [])
    return sorted((r for r in recs if match.items() <= r.items()), key=lambda r: r["points"])


def is_default(rec: dict) -> bool:
    """A record of the engine as users get it (steps_per_pass left to the engine)."""
    return rec.get("steps_per_pass_asked") is None


def best_per_size(recs: Iterable[dict]) -> list[dict]:
    """The fastest record at each grid size (e.g. the best thread count), by size."""
    best = {r["points"]: r for r in sorted(recs, key=lambda r: r["point_steps_per_s"])}
    return [best[p] for p in sorted(best)]


def copy_gbps(doc: dict | None) -> float | None:
    """The copy bandwidth a sweep measured in its run (host for CPU, device for GPU), GB/s."""
    bandwidth = (doc or {}).get("bandwidth", {})
    return (bandwidth.get("device_copy") or bandwidth.get("host_copy") or {}).get("gbps")
