"""One chunk of a study: its members run as one ensemble, one table row per member.

``run_chunk`` depends on nothing but its arguments, so any process (a Dask worker, a
resumed run) computes the same bits for the same chunk.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from .. import grid
from . import measure
from ._ensemble import _members
from .spec import Study


def run_chunk(spec: Mapping[str, object], index: int, threads: int | None = None) -> pd.DataFrame:
    """Rows of the members of chunk ``index`` of the study ``spec`` (Study.to_dict())."""
    study = Study.from_dict(spec)
    members = study.chunks()[index]
    configs = [study.members[i] for i in members]
    ens = _members(configs, threads)
    rest = grid.rest_positions(configs[0])
    masses = np.array([c.mass for c in configs])
    rest_lengths = np.array([c.rest_length for c in configs])
    samples = study.sample_steps
    energy = np.full((len(configs), len(samples)), np.nan)
    strain = np.zeros(len(configs))
    done = 0
    for s, at in enumerate(samples + ([study.steps] if samples[-1] != study.steps else [])):
        ens.step(at - done)
        done = at
        pos = ens.positions
        alive = ens.step_counts == at  # a frozen member has no sample past its divergence
        strain = np.maximum(strain, np.where(alive, measure.max_strain(pos, rest_lengths), 0))
        if s < len(samples):
            energy[alive, s] = measure.kinetic_energy(ens.velocities, masses)[alive]
    pos = ens.positions
    strain = np.maximum(strain, measure.max_strain(pos, rest_lengths))  # the frozen states
    diverged = [ens.diverged.get(b) for b in range(len(configs))]
    columns = {
        "sag": measure.sag(pos, rest),
        "lowest_y": measure.lowest_y(pos),
        "max_strain": strain,
        "diverged_step": pd.array(diverged, dtype="Int64"),
        "kinetic_energy": [row.tolist() for row in energy],
    }
    table = pd.DataFrame([study.params[i] for i in members], index=list(members))
    for name in study.records:
        table[name] = columns[name]
    table.index.name = "member"
    return table
