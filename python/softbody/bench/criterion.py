"""Native timings from ``cargo bench --bench step`` (criterion) as a ``criterion`` document;
import them on the machine that ran the bench: the document names this machine."""

from __future__ import annotations

import json
import re
from pathlib import Path

from ..errors import ConfigError
from . import hardware
from .results import new_document, rates

CRITERION_DIR = Path("target/criterion")


def _record(bench: dict, estimates: dict, full_id: str) -> dict | None:
    size, threads = re.search(r"(\d+)x(\d+)", full_id), re.search(r"(\d+)[ _-]?threads?", full_id)
    if size is None:
        return None
    rows, cols = int(size.group(1)), int(size.group(2))
    ns = estimates["median"]["point_estimate"]
    interval = estimates["median"].get("confidence_interval", {})
    rec = {"backend": "cpu-native", "id": full_id, "threads": threads and int(threads.group(1))}
    rec |= {"rows": rows, "cols": cols, "points": rows * cols, "median_s": ns * 1e-9}
    lo, hi = (interval.get(f"{b}_bound", ns) * 1e-9 for b in ("lower", "upper"))
    rec |= {"min_s": lo, "max_s": hi, "spread": "95% confidence interval of criterion's median"}
    elements = (bench.get("throughput") or {}).get("Elements")  # point-steps per iteration
    if elements:
        steps = elements / (rows * cols)
        rec |= {"steps": steps} | rates(elements, steps, ns * 1e-9, lo, hi)
    return rec


def criterion_document(
    root: str | Path = CRITERION_DIR, machine: dict | None = None, label: str | None = None
) -> dict:
    """A ``criterion`` document of every benchmark under ``root`` whose id names ``RxC``."""
    recs = []
    for bench_file in sorted(Path(root).glob("**/new/benchmark.json")):
        estimates = bench_file.with_name("estimates.json")
        if estimates.exists():
            bench = json.loads(bench_file.read_text())
            full_id = bench.get("full_id") or bench_file.parent.parent.relative_to(root).as_posix()
            recs.append(_record(bench, json.loads(estimates.read_text()), full_id))
    if not any(recs):
        raise ConfigError("--dir", str(root), "criterion results (run cargo bench --bench step)")
    machine = machine or hardware.describe_machine()
    doc = new_document("criterion", {"source": str(root)}, machine, label)
    return doc | {"records": [r for r in recs if r]}
