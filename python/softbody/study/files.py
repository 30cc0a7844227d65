"""A study's table to and from Parquet or CSV (CSV keeps a time series as JSON text)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from .store import _write_atomic

LIST_COLUMNS = ("kinetic_energy",)


def save(table: pd.DataFrame, path: str | os.PathLike) -> None:
    """Writes ``table`` to ``path``: Parquet for .parquet, else CSV."""
    path = Path(path)
    if path.suffix == ".parquet":
        _write_atomic(path, lambda f: table.to_parquet(f))
        return
    out = table.copy()
    for name in LIST_COLUMNS:
        if name in out:
            out[name] = [json.dumps(v) for v in out[name]]
    _write_atomic(path, lambda f: f.write(out.to_csv().encode()))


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
