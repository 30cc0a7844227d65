"""A study's table to and from Parquet or CSV (CSV keeps a time series as JSON text)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

LIST_COLUMNS = ("kinetic_energy",)


def save(table: pd.DataFrame, path: str | os.PathLike) -> None:
    """Writes ``table`` to ``path``: Parquet for .parquet, else CSV."""
    path = Path(path)
    if path.suffix == ".parquet":
        write_parquet(table, path)
        return
    out = table.copy()
    for name in LIST_COLUMNS:
        if name in out:
            out[name] = [json.dumps(v) for v in out[name]]
    write_atomic(path, lambda f: f.write(out.to_csv().encode()))


def write_parquet(table: pd.DataFrame, path: Path) -> None:
    """``table`` as Parquet, written atomically. Lists go as float64 arrays: from Python
    floats, a column whose values are all NaN would be typed as nulls and read as None."""
    out = table.copy()
    for name in LIST_COLUMNS:
        if name in out:
            out[name] = [np.asarray(v, dtype=np.float64) for v in out[name]]
    write_atomic(path, lambda f: out.to_parquet(f))


def write_atomic(path: Path, write) -> None:
    """Calls ``write(file)`` on a temporary file beside ``path``, then renames it into
    place: ``path`` is either whole or absent, whenever the process dies."""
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


def load(path: str | os.PathLike) -> pd.DataFrame:
    """A table written by ``save`` (the same columns, dtypes and values)."""
    path = Path(path)
    if path.suffix == ".parquet":
        table = pd.read_parquet(path)
        for name in LIST_COLUMNS:
            if name in table:
                table[name] = [list(map(float, v)) for v in table[name]]
        return table
    table = pd.read_csv(path, index_col="member")
    for name in LIST_COLUMNS:
        if name in table:
            table[name] = [json.loads(v) for v in table[name]]
    if "diverged_step" in table:
        table["diverged_step"] = table["diverged_step"].astype("Int64")
    return table
