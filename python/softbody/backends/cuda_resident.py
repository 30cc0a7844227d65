"""Stepping small grids in one launch per call: ``cluster_kernel`` (one thread-block
cluster, a hardware barrier per step) or ``resident_kernel`` (one block per tile, at
most one per multiprocessor, a grid-wide barrier every ``depth`` steps). Both give the
same bits; which is faster differs between cards of one architecture, so where a grid
may take both they are timed once and the faster kept.

The first step after set_state (velocity mode) runs as a one-step graph.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import cuda_loader, cuda_plan
from .cuda_graphs import GraphStepper
from .cuda_plan import RESIDENT_CHUNK, Card, ResidentKind
from .cuda_state import DeviceState

#: CU_FUNC_ATTRIBUTE_NON_PORTABLE_CLUSTER_SIZE_ALLOWED: a kernel may launch clusters
#: larger than cuda_loader.PORTABLE_CLUSTER.
NON_PORTABLE_CLUSTER_ATTRIBUTE = 14
#: How long each timed launch of a candidate shape lasts (about), and how many rounds
#: time every candidate in turn (the best round counts: the card's clock may still be
#: rising during the first).
CHOICE_SECONDS = 5e-4
CHOICE_ROUNDS = 3
#: Seconds per step of each one-launch shape a (device, grid, mode) could take, where it
#: had two to choose from.
_RESIDENT_TIMES: dict[tuple, dict[ResidentKind, float]] = {}


class LeaveResident(Exception):
    """The one-launch path cannot go on: a block never reached the grid barrier (the
    card is shared?), or the card schedules none of the shapes. Nothing of the state
    was written; it is as after ``done`` steps of the call."""

    def __init__(self, done: int) -> None:
        super().__init__(f"the one-launch path stopped after {done} steps")
        self.done = done


class ResidentStepper:
    """The one-launch path with the fastest usable shape of its candidates; ``take``
    builds it, or gives None where the card can run none of them."""

    def __init__(
        self, cp, state: DeviceState, module, mode: str, card: Card, graphs: GraphStepper
    ) -> None:
        self._cp = cp
        self._state = state
        self._module = module
        self._mode = mode
        self._card = card
        self._graphs = graphs
        self.shape: ResidentKind | None = None
        self._kernels: dict[bool, Any] = {}
        #: Seconds per step the candidate shapes took (empty: not timed).
        self.times: dict[ResidentKind, float] = {}

    @classmethod
    def take(
        cls,
        cp,
        state: DeviceState,
        module,
        mode: str,
        card: Card,
        graphs: GraphStepper,
        candidates: tuple[ResidentKind, ...],
    ) -> ResidentStepper | None:
        stepper = cls(cp, state, module, mode, card, graphs)
        return stepper if stepper._choose(list(candidates)) else None

    @property
    def steps_per_pass(self) -> int:
        assert self.shape is not None
        return self.shape.depth

    @property
    def kernel(self) -> str:
        return "resident"

    def describe(self) -> str:
        if isinstance(self.shape, cuda_loader.ClusterShape):
            return f"resident, one cluster of {self.shape.blocks} blocks"
        return f"resident, {self.steps_per_pass} steps per pass"

    def step(self, n: int, first_step: int, gravity: bool, external: float) -> int:
        """Up to n steps; how many completed before a divergence. Raises LeaveResident
        (the state intact) where the one-launch path cannot go on."""
        done = 0
        while done < n:
            step0 = first_step + done
            if self._state.velocity_mode:
                m = 1
                completed = self._graphs.advance(1, step0, gravity, external, self._graphs.depth)
            else:
                m = min(n - done, RESIDENT_CHUNK)
                one = self._advance(m, step0, gravity, external)
                if one is None:
                    raise LeaveResident(done)
                completed = one
            done += completed
            if completed < m:
                break
        return done

    def _advance(self, m: int, step0: int, gravity: bool, external: float) -> int | None:
        """m steps in one launch; on divergence replay up to the diverging step. None
        where the path cannot go on (the state as before)."""
        s = self._state
        shape = self.shape
        assert shape is not None
        free = s.free()
        a, b = (free[0], free[1]), (free[2], free[3])
        cluster = isinstance(shape, cuda_loader.ClusterShape)
        try:
            self._launch(m, step0, gravity, external)
        except self._cp.cuda.driver.CUDADriverError:
            if not isinstance(shape, cuda_loader.ClusterShape):
                raise
            if shape.blocks <= cuda_loader.PORTABLE_CLUSTER:
                raise
            # The card cannot schedule the cluster (nothing ran): a portable shape.
            c = self._card
            portable = cuda_plan.resident_shapes(
                s.rows, s.cols, c.multiprocessors, c.capability, cuda_loader.PORTABLE_CLUSTER
            )
            if not self._choose(portable):
                return None
            return self._advance(m, step0, gravity, external)
        status = s.read_status()
        if int(status[2]):  # a block never reached the grid barrier (the card is shared?)
            return None
        if int(status[0]):
            bad = int(status[1])
            return self._advance(bad, step0, gravity, external) if bad > 0 else 0
        # The cluster writes the first free pair; the tiles' last pass says which pair.
        last_pass = 0 if cluster else (m + shape.depth - 1) // shape.depth - 1
        s.prev, s.cur = a if last_pass % 2 == 0 else b
        return m

    def _launch(self, m: int, step0: int, gravity: bool, external: float) -> None:
        """One launch of the shape for m steps, from (prev, cur) into the free buffers
        (the cluster kernel writes the first free pair, the tiles ping-pong between the
        first and the second), after the launch that prepares it."""
        s = self._state
        shape = self.shape
        assert shape is not None
        bufs, free = s.bufs, s.free()
        s.prepare(step0, gravity, external, (s.prev, s.cur, free[0], free[1]), one_launch=True)
        kernel = self._kernels[external != 0.0]
        inputs = (s.phys, bufs[s.prev], bufs[s.cur], bufs[free[0]], bufs[free[1]])
        if isinstance(shape, cuda_loader.ClusterShape):
            kernel(
                (shape.blocks, 1, 1),
                (shape.threads, 1, 1),
                (*inputs, s.specials, s.ctrl, np.int64(m), s.status),
            )
            return
        kernel(
            (-(-s.cols // shape.tx) * -(-s.rows // shape.ty), 1, 1),
            (shape.threads, 1, 1),
            (
                *inputs,
                bufs[free[2]],
                bufs[free[3]],
                s.specials,
                s.ctrl,
                np.int64(m),
                s.status,
                s.barrier,
            ),
        )

    # --- the choice of shape ------------------------------------------------------------
    def _shape_kernels(self, shape: ResidentKind) -> dict[bool, Any] | None:
        """A shape's two kernels (random force off, on); None where the card refuses the
        cluster size (more blocks than the portable size)."""
        get = self._module.get_function
        if isinstance(shape, cuda_loader.ClusterShape):
            kernels = {ext: get(cuda_loader.cluster_name(shape, ext)) for ext in (False, True)}
            if shape.blocks > cuda_loader.PORTABLE_CLUSTER:
                try:
                    for k in kernels.values():
                        self._cp.cuda.driver.funcSetAttribute(
                            k.kernel.ptr, NON_PORTABLE_CLUSTER_ATTRIBUTE, 1
                        )
                except self._cp.cuda.driver.CUDADriverError:
                    return None
            return kernels
        return {ext: get(cuda_loader.resident_name(shape, ext)) for ext in (False, True)}

    def _choose(self, candidates: list[ResidentKind]) -> bool:
        """Takes the fastest of ``candidates`` on this card: where there are two (a
        cluster and tiles), both are timed once per device, grid and mode from the
        current state, in turns, for CHOICE_ROUNDS rounds of launches of about
        CHOICE_SECONDS. False where none is usable."""
        usable = dict((s, k) for s in candidates if (k := self._shape_kernels(s)) is not None)
        s, card = self._state, self._card
        key = (card.id, card.name, s.rows, s.cols, self._mode, tuple(usable))
        times = _RESIDENT_TIMES.get(key, {})
        if len(usable) > 1 and not times:
            steps = 8  # the first round's length, then enough for CHOICE_SECONDS
            for _ in range(CHOICE_ROUNDS + 1):
                for shape, kernels in usable.items():
                    self.shape, self._kernels = shape, kernels
                    try:
                        t = self._time(steps) / steps
                    except self._cp.cuda.driver.CUDADriverError:
                        continue  # the card cannot schedule it
                    times[shape] = min(t, times.get(shape, t))
                if times:
                    steps = int(min(1024, max(8, CHOICE_SECONDS / min(times.values()))))
            _RESIDENT_TIMES[key] = times
        self.times = dict(times)
        ranked = sorted(times, key=times.__getitem__) + list(usable)
        if not ranked:
            return False
        self.shape = ranked[0]
        self._kernels = usable[self.shape]
        return True

    def _time(self, m: int) -> float:
        """Seconds of one launch of m steps of the current shape from the current state
        (CUDA events), after a one-step warm-up; the state is left as it was."""
        cp, s = self._cp, self._state
        start, end = cp.cuda.Event(), cp.cuda.Event()
        with s.device, s.stream:
            self._launch(1, 0, True, 0.0)
            start.record(s.stream)
            self._launch(m, 0, True, 0.0)
            end.record(s.stream)
            end.synchronize()
        return cp.cuda.get_elapsed_time(start, end) / 1e3  # ms
