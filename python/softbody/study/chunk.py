"""One chunk of a study: its members run as one ensemble, one table row per member.

``run_chunk`` depends on nothing but its task (plain data, small), so any process (a
Dask worker, a resumed run) computes the same bits for the same chunk.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import grid
from ..ensemble import Ensemble
from . import measure
from .spec import Task, sample_steps, task_configs


def run_chunk(task: Task, threads: int | None = None, backend: str = "cpu") -> pd.DataFrame:
    """The rows of the members of one chunk, ``task`` being its ``Study.task``, run as one
    ``softbody.Ensemble`` on ``backend`` (its members bit-identical to Simulations)."""
    configs = task_configs(task)
    steps = task["steps"]
    members = range(task["first"], task["first"] + len(configs))
    ens = Ensemble(configs, backend=backend, threads=threads)
    rest = grid.rest_positions(configs[0])
    masses = np.array([c.mass for c in configs])
    rest_lengths = np.array([c.rest_length for c in configs])
    samples = sample_steps(steps, task["every"])
    energy = np.full((len(configs), len(samples)), np.nan)
    strain = np.zeros(len(configs))
    done = 0
    for s, at in enumerate(samples + ([steps] if samples[-1] != steps else [])):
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
    table = pd.DataFrame(task["params"], index=list(members))
    for name in task["records"]:
        table[name] = columns[name]
    table.index.name = "member"
    return table
