"""Finished chunks on disk, so that a study killed half-way resumes where it stopped.

A study's chunks live in ``root/<spec key>/``: ``spec.json`` and one Parquet file per
finished chunk, each written atomically (files.write_atomic).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from .files import write_atomic, write_parquet
from .spec import Study


class ChunkStore:
    def __init__(self, root: str | os.PathLike, study: Study) -> None:
        self.path = Path(root) / study.key()
        self.path.mkdir(parents=True, exist_ok=True)
        spec = json.dumps(study.to_dict(), indent=1, sort_keys=True)
        write_atomic(self.path / "spec.json", lambda f: f.write(spec.encode()))

    def _file(self, index: int) -> Path:
        return self.path / f"chunk-{index:06d}.parquet"

    def finished(self) -> dict[int, pd.DataFrame]:
        """The chunks saved so far, by index."""
        out = {}
        for path in sorted(self.path.glob("chunk-*.parquet")):
            out[int(path.stem.split("-")[1])] = pd.read_parquet(path)
        return out

    def save(self, index: int, table: pd.DataFrame) -> None:
        write_parquet(table, self._file(index))
