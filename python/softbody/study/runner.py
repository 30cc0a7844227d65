"""``sweep``: run a parameter study in chunks, here or on a Dask cluster, resumably."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from ..backends import check_backend
from ..config import Config
from .chunk import run_chunk
from .progress import Progress
from .spec import Study, make_study
from .store import ChunkStore


def sweep(
    params: Mapping[str, Sequence[object]] | Sequence[Mapping[str, object]],
    base: Config | None = None,
    steps: int = 1000,
    every: int | None = None,
    records: Sequence[str] | None = None,
    chunk_size: int = 16,
    store: str | os.PathLike | None = None,
    client: object = None,
    threads: int | None = None,
    progress: bool = False,
    backend: str = "cpu",
) -> pd.DataFrame:
    """One row per member: the varied fields, then the records (docs/studies.md).

    ``params`` is a grid (field -> values: their Cartesian product) or a list of members
    (field -> value each), applied to ``base``. Each member runs ``steps`` steps; kinetic
    energy is sampled every ``every`` steps. Members run as ensembles of ``chunk_size``.
    With ``store`` (a directory), each finished chunk is saved there and a repeated call
    with the same study loads it instead of running it again. With ``client`` (a
    ``distributed.Client`` or a scheduler address), each chunk is one Dask task.
    ``backend`` and ``threads``: the engine of each chunk's ensemble.
    """
    check_backend(backend)
    study = make_study(params, base, steps, every, chunk_size, records)
    chunks = study.chunks()
    saved = ChunkStore(store, study) if store is not None else None
    results = saved.finished() if saved is not None else {}
    todo = [i for i in range(len(chunks)) if i not in results]
    bar = Progress(len(chunks), len(chunks) - len(todo), progress)
    try:
        for index, table in _run(study, todo, client, (threads, backend)):
            if saved is not None:
                saved.save(index, table)
            results[index] = table
            bar.advance()
    finally:
        bar.close()
    table = pd.concat([_normal(results[i]) for i in range(len(chunks))])
    table.attrs["sample_steps"] = study.sample_steps
    table.attrs["study_key"] = study.key()
    return table


def _run(study: Study, todo: list[int], client: Any, engine: tuple[int | None, str]):
    """(chunk index, table) for each chunk of ``todo``, in the order they finish."""
    if client is None:
        for index in todo:
            yield index, run_chunk(study.task(index), *engine)
        return
    import distributed

    own = not isinstance(client, distributed.Client)
    dask: Any = distributed.Client(client) if own else client
    key = study.key()
    futures: dict[Any, int] = {}
    try:
        # Keyed by study and chunk: a chunk lost with its worker is run again by the
        # scheduler, and gives the same bits wherever it runs.
        for i in todo:
            futures[dask.submit(run_chunk, study.task(i), *engine, key=f"softbody-{key}-{i}")] = i
        for future in distributed.as_completed(futures):
            yield futures[future], future.result()
            future.release()
    finally:
        if own:
            dask.close()
        else:  # a failed or abandoned study leaves no work on the user's cluster
            dask.cancel(list(futures))


def _normal(table: pd.DataFrame) -> pd.DataFrame:
    """One form for fresh and reloaded chunks (Parquet gives arrays for lists)."""
    if "kinetic_energy" in table:
        table = table.copy()
        table["kinetic_energy"] = [list(map(float, v)) for v in table["kinetic_energy"]]
    return table
