"""A running simulation with another Config, its state carried over exactly: how the
viewer's keys change a term beyond the specification live (no Qt)."""

from __future__ import annotations

from .. import Config, Simulation


def with_config(sim: Simulation, cfg: Config) -> Simulation:
    """``sim.with_config(cfg)``: a new Simulation of ``cfg`` in ``sim``'s exact state."""
    return sim.with_config(cfg)
