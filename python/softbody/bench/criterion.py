"""Native timings from ``cargo bench --bench step`` (criterion) as a ``criterion`` document.

criterion leaves ``target/criterion/<group>/<size>/<threads>/new/{benchmark,estimates}.json``;
run the import on the machine that ran the bench: it stamps this machine's hardware.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from ..errors import ConfigError
from . import hardware
from .results import BYTES_PER_POINT_STEP, new_document

CRITERION_DIR = Path("target/criterion")
_SIZE = re.compile(r"(\d+)x(\d+)")
_THREADS = re.compile(r"(\d+)[ _-]?threads?")


def _record(bench: dict, estimates: dict, full_id: str) -> dict | None:
    size = _SIZE.search(full_id)
    if size is None:
        return None
    rows, cols = int(size.group(1)), int(size.group(2))
    threads = _THREADS.search(full_id)
    median = estimates["median"]
    ns = median["point_estimate"]
    interval = median.get("confidence_interval", {})
    rec = {
        "backend": "cpu-native",
        "id": full_id,
        "threads": int(threads.group(1)) if threads else None,
        "rows": rows,
        "cols": cols,
        "points": rows * cols,
        "median_s": ns * 1e-9,
        "min_s": interval.get("lower_bound", ns) * 1e-9,
        "max_s": interval.get("upper_bound", ns) * 1e-9,
        "spread": "95% confidence interval of criterion's median",
    }
    elements = (bench.get("throughput") or {}).get("Elements")
    if elements:  # point-steps per iteration
        rate = elements / rec["median_s"]
        rec |= {
            "steps": elements / (rows * cols),
            "step_s": rec["median_s"] * rows * cols / elements,
            "point_steps_per_s": rate,
            "point_steps_per_s_min": elements / rec["max_s"],
            "point_steps_per_s_max": elements / rec["min_s"],
            "effective_gbps": rate * BYTES_PER_POINT_STEP / 1e9,
        }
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
            rec = _record(bench, json.loads(estimates.read_text()), full_id)
            recs += [rec] if rec else []
    if not recs:
        raise ConfigError(
            "--dir", str(root), "a folder of criterion results (run cargo bench --bench step)"
        )
    doc = new_document(
        "criterion", {"source": str(root)}, machine or hardware.describe_machine(), label
    )
    doc["records"] = recs
    return doc
