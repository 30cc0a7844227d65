"""A running simulation with another Config, its state carried over exactly: how the
viewer's keys change a term beyond the specification live (no Qt).

The Simulation facade has no public call for this yet (``to_backend`` keeps the
config); this uses its own snapshot and restore, the pair that ``to_backend`` and
``save``/``load`` use, so the positions, the step before them, the pins, forces, step
count, gravity, random force and torn springs all carry over bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import Config, Simulation, StateError


def with_config(sim: Simulation, cfg: Config) -> Simulation:
    """A new Simulation of ``cfg`` (same grid) on ``sim``'s backend and threads, in
    ``sim``'s exact state. Raises a SoftbodyError (before anything changes) where the
    backend refuses the config or torn springs cannot be kept (``tear_strain=None``)."""
    if cfg.shape != sim.config.shape:
        raise StateError(f"a live change keeps the grid {sim.shape}, not {cfg.shape}")
    threads = sim.threads if sim.backend == "cpu" else None
    state = sim._snapshot()  # noqa: SLF001 - see the module's docstring
    broken = state.broken_springs
    if cfg.tear_strain is None:
        if broken is not None and np.any(broken):
            raise StateError("torn springs cannot be kept with tear_strain=None")
        broken = None
    new = Simulation(cfg, backend=sim.backend, threads=threads)
    new._restore(dataclasses.replace(state, config=cfg, broken_springs=broken))  # noqa: SLF001
    return new
