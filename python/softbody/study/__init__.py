"""Parameter studies: many cloths of one base Config run in chunks as ensembles.

``sweep`` returns a pandas DataFrame, one row per member (docs/studies.md says what
each column means); ``save`` and ``load`` keep it as Parquet or CSV. Needs the
``study`` extra (pandas, pyarrow; dask[distributed] for a cluster).
"""

from __future__ import annotations

from .files import load, save
from .measure import RECORDS
from .runner import sweep
from .spec import grid, sample_steps

__all__ = ["RECORDS", "grid", "load", "sample_steps", "save", "sweep"]
