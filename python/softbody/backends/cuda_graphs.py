"""Stepping by CUDA graphs of launches, each advancing the grid ``depth`` steps:
``point_kernel`` for one step (the specification's design, each mass on its own CUDA
thread), ``fused_kernel`` for more (strips of the grid, steps fused in registers).

A plan's graph is captured once and replayed. A graph holds a power of two of steps (at
most CHUNK_STEPS; n is cut into the largest that fit), and the first step after
set_state (velocity mode) is a graph of one step, so an engine ever captures at most 11
graphs per random-force variant and 2 of that first step, whatever the call pattern.
The kernels find their buffers through the control block (step number, gravity, force
scale, buffer rotation), so one captured graph serves every rotation.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import cuda_loader
from .cuda_lru import LRU
from .cuda_plan import Op, first_divergence, graph_steps, plan_ops
from .cuda_state import DeviceState

#: Captured graphs kept per engine (least recently used dropped first): room for every
#: length of graph_steps in each of the four variants.
GRAPH_CACHE_SIZE = 48


class GraphStepper:
    """Graphs of ``depth``-step launches (``depth`` 1: point_kernel)."""

    def __init__(self, state: DeviceState, module, mode: str, depth: int) -> None:
        self._state = state
        self._mode = mode
        self.depth = depth
        #: How many graphs this engine has captured (for benchmarks and tests).
        self.captures = 0
        self._graphs: LRU[tuple, object] = LRU(GRAPH_CACHE_SIZE)
        self._spec_version = state.spec_version
        get = module.get_function
        self._kernels: dict[tuple, Any] = {}
        for ext in (False, True):
            for vel in (False, True):
                self._kernels[("point", ext, vel)] = get(cuda_loader.point_name(ext, vel))
            for k, p in cuda_loader.FUSED_SHAPES:
                self._kernels[("fused", k, p, ext)] = get(cuda_loader.fused_name(k, p, ext))

    @property
    def steps_per_pass(self) -> int:
        return self.depth

    @property
    def kernel(self) -> str:
        return "per-mass" if self.depth == 1 else "fused"

    def describe(self) -> str:
        if self.depth == 1:
            return "one thread per mass, one launch per step"
        return f"graphs of {self.depth}-step launches"

    def step(self, n: int, first_step: int, gravity: bool, external: float) -> int:
        """Up to n steps, a graph at a time; how many completed before a divergence."""
        done = 0
        while done < n:
            # The first step after set_state (velocity mode) is a graph of its own, so
            # velocity-mode graphs have one length only.
            m = 1 if self._state.velocity_mode else graph_steps(n - done)
            completed = self.advance(m, first_step + done, gravity, external, self.depth)
            done += completed
            if completed < m:
                break
        return done

    def advance(self, m: int, step0: int, gravity: bool, external: float, k: int) -> int:
        """One graph of m steps of at most k per launch; on divergence restore the state
        and replay up to the diverging step."""
        s = self._state
        ext = external != 0.0
        ops, end = plan_ops(m, s.velocity_mode, k)
        free = s.free()
        perm = (s.prev, s.cur, free[0], free[1])
        graph = self._graph(m, s.velocity_mode, k, ops, ext)
        s.prepare(step0, gravity, external, perm)
        graph.launch(stream=s.stream)
        hit = first_divergence(ops, s.read_status())
        if hit is None:
            s.prev, s.cur = perm[end[0]], perm[end[1]]
            s.velocity_mode = False
            return m
        j, t = hit
        op = ops[j]
        s.prev, s.cur = perm[op.prev], perm[op.cur]
        s.velocity_mode = op.kind == "vstep"
        done = op.offset
        if t > 0:  # a fused op diverged inside: redo its first t steps one by one
            done += self.advance(t, step0 + done, gravity, external, 1)
        return done

    def _graph(self, m: int, velocity: bool, k: int, ops: tuple[Op, ...], ext: bool):
        """The captured graph of a plan (cached: the plan and flags determine its
        launches, until the special list's buffers are reallocated)."""
        s = self._state
        if s.spec_version != self._spec_version:
            self._graphs.clear()  # they point at the old buffers
            self._spec_version = s.spec_version
        key = (m, velocity, k, ext)
        graph = self._graphs.get(key)
        if graph is None:
            graph = self._graphs.put(key, self._capture(ops, ext))
            self.captures += 1
        return graph

    def _capture(self, ops: tuple[Op, ...], ext: bool):
        s = self._state
        rows, cols = s.rows, s.cols
        stream = s.stream
        stream.begin_capture()
        try:
            for j, op in enumerate(ops):
                if op.steps == 1:  # one thread per mass
                    kernel = self._kernels[("point", ext, op.kind == "vstep")]
                    block = cuda_loader.POINT_BLOCK
                    launch = ((-(-rows * cols // block), 1, 1), (block, 1, 1))
                    seg = 0  # (unused)
                else:  # a warp per strip and segment
                    f = cuda_loader.fused_launch(rows, cols, op.steps, self._mode)
                    owned = 32 * f.points_per_lane - 2 * op.steps
                    seg = f.segment_rows
                    warps = -(-cols // owned) * -(-rows // seg)
                    kernel = self._kernels[("fused", op.steps, f.points_per_lane, ext)]
                    launch = ((-(-warps // f.warps), 1, 1), (32 * f.warps, 1, 1))
                kernel(
                    *launch,
                    (
                        s.phys,
                        s.buf_table,
                        s.vel,
                        np.int32(op.prev),
                        np.int32(op.cur),
                        np.int32(op.out_prev),
                        np.int32(op.out_cur),
                        s.specials,
                        s.ctrl,
                        np.int32(op.offset),
                        np.int32(j),
                        s.status,
                        np.int32(seg),
                    ),
                )
        except BaseException:
            try:  # end the capture, but report why it failed, not that it was invalidated
                stream.end_capture()
            except Exception:
                pass
            raise
        return stream.end_capture()
