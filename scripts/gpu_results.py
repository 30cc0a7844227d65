#!/usr/bin/env python3
"""Bring a GPU session's results (``scripts/gpu_session.sh``'s session.tgz) into
benches/results/: the sweeps as they are, the depth sweep's records merged into the CPU
sweep of the same machine (dashed lines in its figure), the peers under peers/ with the
machine's label in their names, the traces into the folder given.

    python scripts/gpu_results.py SESSION.tgz [--traces DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from softbody.bench.results import write  # noqa: E402

RESULTS = ROOT / "benches" / "results"


def merge_depths(main: dict, depths: dict) -> dict:
    """The CPU sweep with the depth sweep's records added (same machine, same run)."""
    merged = dict(main)
    merged["records"] = main["records"] + depths["records"]
    merged["parameters"] = dict(main["parameters"], depth_sweep=depths["parameters"])
    return merged


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("session", type=Path)
    p.add_argument("--traces", type=Path, default=ROOT / ".devcarry" / "traces")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        with tarfile.open(args.session) as tar:
            tar.extractall(tmp, filter="data")
        res = Path(tmp) / "results"
        docs = {f.name: json.loads(f.read_text()) for f in sorted(res.glob("*.json"))}
        depth_files = sorted((res / "depths").glob("cpu-*.json"))
        for f in depth_files:
            depths = json.loads(f.read_text())
            if f.name in docs:
                docs[f.name] = merge_depths(docs[f.name], depths)
            else:
                docs[f.name] = depths
        labels = {d["label"] for d in docs.values()}
        for doc in docs.values():
            for path in write(doc, RESULTS):
                print(f"wrote {path.relative_to(ROOT)}")
        label = min(labels, key=len) if labels else "device"
        for f in sorted((res / "peers").glob("*.json")):
            dest = RESULTS / "peers" / f.name.replace(".json", f"-{label}.json")
            shutil.copy(f, dest)
            print(f"wrote {dest.relative_to(ROOT)}")
        traces = Path(tmp) / "traces"
        if traces.is_dir():
            args.traces.mkdir(parents=True, exist_ok=True)
            for f in traces.glob("*.npz"):
                shutil.copy(f, args.traces / f.name)
                print(f"trace {args.traces / f.name}")
        for log in sorted(Path(tmp).glob("*.log")) + sorted(Path(tmp).glob("*.txt")):
            dest = Path("/tmp/gpu-session-logs")
            dest.mkdir(exist_ok=True)
            shutil.copy(log, dest / log.name)
        print("logs in /tmp/gpu-session-logs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
