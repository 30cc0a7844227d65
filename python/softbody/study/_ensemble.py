"""The one place a study meets the engine: B cloths of one grid shape stepped together.

``_members`` returns ``softbody.Ensemble`` where the package has it; otherwise
``_LoopEnsemble``, the path used without the native ensemble: the same subset of its
API with a Python loop over separate ``Simulation``s, which are what the native
ensemble is bit-identical to.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

import softbody


def _members(configs: Sequence[softbody.Config], threads: int | None = None):
    """An ensemble of ``configs`` on the CPU backend (one grid shape for all)."""
    if hasattr(softbody, "Ensemble"):
        return softbody.Ensemble(configs, backend="cpu", threads=threads)
    return _LoopEnsemble(configs, threads)


class _LoopEnsemble:
    """Separate Simulations behind the Ensemble subset a study uses.

    As in the native ensemble, a member that diverges is frozen at its last finite state
    (``diverged`` maps its index to the step count then) instead of raising.
    """

    def __init__(self, configs: Sequence[softbody.Config], threads: int | None = None) -> None:
        shapes = {cfg.shape for cfg in configs}
        if len(shapes) > 1:
            raise softbody.ConfigError("configs", sorted(shapes), "configs of one grid shape")
        # One member at a time: a small grid runs fastest on one thread unless told otherwise.
        threads = 1 if threads is None else threads
        self._sims = [softbody.Simulation(cfg, threads=threads) for cfg in configs]
        self.diverged: dict[int, int] = {}

    def __len__(self) -> int:
        return len(self._sims)

    def __getitem__(self, b: int) -> softbody.Simulation:
        return self._sims[b].to_backend("cpu")

    def step(self, n: int = 1) -> None:
        for b, sim in enumerate(self._sims):
            if b in self.diverged:
                continue
            try:
                sim.step(n)
            except softbody.SimulationDiverged as exc:
                self.diverged[b] = exc.step

    @property
    def step_counts(self) -> np.ndarray:
        return np.array([sim.step_count for sim in self._sims], dtype=np.int64)

    @property
    def positions(self) -> np.ndarray:
        return np.stack([sim.positions for sim in self._sims])

    @property
    def velocities(self) -> np.ndarray:
        return np.stack([sim.velocities for sim in self._sims])

    @property
    def pinned(self) -> np.ndarray:
        return np.stack([sim.pinned for sim in self._sims])
