"""Finished chunks on disk, so that a study killed half-way resumes where it stopped.

A study's chunks live in ``root/<spec key>/``: ``spec.json`` and one Parquet file per
finished chunk, each written to a temporary name and renamed into place, so a file is
either whole or absent whatever moment the process dies at.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pandas as pd

from .spec import Study


class ChunkStore:
    def __init__(self, root: str | os.PathLike, study: Study) -> None:
        self.path = Path(root) / study.key()
        self.path.mkdir(parents=True, exist_ok=True)
        spec = json.dumps(study.to_dict(), indent=1, sort_keys=True)
        _write_atomic(self.path / "spec.json", lambda f: f.write(spec.encode()))

    def _file(self, index: int) -> Path:
        return self.path / f"chunk-{index:06d}.parquet"

    def finished(self) -> dict[int, pd.DataFrame]:
        """The chunks saved so far, by index."""
        out = {}
        for path in sorted(self.path.glob("chunk-*.parquet")):
            out[int(path.stem.split("-")[1])] = pd.read_parquet(path)
        return out

    def save(self, index: int, table: pd.DataFrame) -> None:
        _write_atomic(self._file(index), lambda f: table.to_parquet(f))


def _write_atomic(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
