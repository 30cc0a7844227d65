"""What the CUDA engine will launch, decided without a GPU: the stepping path a config
takes on a card, the one-launch shapes a grid may run with, and the ops of a graph.

Pure functions of their arguments (no CuPy, no device state), so all of it is unit
tested without a GPU.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..config import Config
from . import cuda_loader

#: Most steps one captured graph holds; the host reads the status word once per graph.
CHUNK_STEPS = 1024
#: Most steps one resident launch runs (the host checks for divergence in between).
RESIDENT_CHUNK = 1 << 16
#: Status words: graphs: [0] = op+1 of the op that diverged, [1 + t] = its step t;
#: resident: [0] = diverged, [1] = first diverging step, [2] = barrier timed out;
#: extended: [0] = launch+1 of the launch that diverged.
STATUS_WORDS = 1 + max(cuda_loader.STEPS_PER_PASS)
#: status[1] before a resident launch: no step has diverged (the kernel takes a minimum).
NO_STEP = int(np.iinfo(np.int32).max)

ResidentKind = cuda_loader.ResidentShape | cuda_loader.ClusterShape


@dataclass(frozen=True)
class Card:
    """What the plan needs to know of a CUDA device."""

    id: int
    name: str
    multiprocessors: int
    capability: int  # compute capability as major * 10 + minor


@dataclass(frozen=True)
class Path:
    """How an engine steps: "extended" (extended_kernel, one launch per step),
    "resident" (one launch per call with the fastest of ``candidates``, graphs where
    none is usable) or "graphs" (CUDA graphs of ``graph_depth``-step launches)."""

    kind: str
    compile_mode: str  # the mode its module is compiled in
    graph_depth: int
    candidates: tuple[ResidentKind, ...] = ()

    @property
    def kernel_names(self) -> tuple[str, ...]:
        if self.kind == "extended":
            return cuda_loader.extended_kernel_names()
        return cuda_loader.kernel_names()

    @property
    def buffers(self) -> int:
        """Position buffers: a resident launch keeps its input pair while it ping-pongs
        between two more; graphs rotate four slots; the extended step three."""
        return {"resident": 6, "graphs": 4, "extended": 3}[self.kind]


def choose_path(cfg: Config, mode: str, steps_per_pass: int | None, card: Card) -> Path:
    """Terms beyond the specification take the extended step (always compiled exact);
    else a grid small enough for one launch, without an explicit ``steps_per_pass``,
    runs resident; else graphs of the asked (or default) depth."""
    depth = steps_per_pass or cuda_loader.default_depth(cfg.rows, cfg.cols, mode)
    if cfg.has_extras:
        return Path("extended", cuda_loader.EXTENDED_MODE, depth)
    if steps_per_pass is None:
        shapes = resident_shapes(cfg.rows, cfg.cols, card.multiprocessors, card.capability)
        if shapes:
            return Path("resident", mode, depth, tuple(shapes))
    return Path("graphs", mode, depth)


def resident_shapes(
    rows: int,
    cols: int,
    multiprocessors: int,
    capability: int = 0,
    max_cluster: int = 1 << 30,
) -> list[ResidentKind]:
    """The one-launch shapes a grid may run with: the first cluster shape of at most
    ``max_cluster`` blocks that holds it (where the card has clusters), and the first
    resident tile that covers it with at most one block per SM. Empty for big grids."""
    out: list[ResidentKind] = []
    if capability >= cuda_loader.CLUSTER_CAPABILITY:
        fit = [
            c for c in cuda_loader.CLUSTER_SHAPES if c.blocks <= max_cluster and c.fits(rows, cols)
        ]
        out += fit[:1]
    tiles = [
        t
        for t in cuda_loader.RESIDENT_SHAPES
        if -(-rows // t.ty) * -(-cols // t.tx) <= multiprocessors
    ]
    return out + tiles[:1]


# --- the ops of one graph ----------------------------------------------------------------
@dataclass(frozen=True)
class Op:
    """One launch: a step ("vstep" reads the velocity buffer) or K fused steps.

    Buffers are logical slots 0-3 of the batch (the state starts in 0, 1); the control
    block maps them to buffers.
    """

    kind: str
    steps: int
    offset: int  # steps before this op within its batch
    prev: int
    cur: int
    out_prev: int  # the slot of the new previous positions (== cur for one step)
    out_cur: int


@functools.lru_cache(maxsize=64)
def graph_steps(remaining: int) -> int:
    """Steps of the next graph: the largest power of two not above ``remaining`` or
    ``CHUNK_STEPS``. Graph lengths then never depend on how a call was cut up."""
    return 1 << (min(remaining, CHUNK_STEPS).bit_length() - 1)


def plan_ops(
    n: int, velocity_first: bool, steps_per_pass: int
) -> tuple[tuple[Op, ...], tuple[int, int]]:
    """The ops of n steps from slots (0, 1); returns them and the final (prev, cur)."""
    ops: list[Op] = []
    prev, cur = 0, 1
    done = 0
    while done < n:
        free = sorted({0, 1, 2, 3} - {prev, cur})
        vel = velocity_first and done == 0
        k = 1 if vel else min(steps_per_pass, n - done)
        k = max(s for s in cuda_loader.STEPS_PER_PASS if s <= k)
        if k == 1:
            ops.append(Op("vstep" if vel else "step", 1, done, prev, cur, cur, free[0]))
            prev, cur = cur, free[0]
        else:
            ops.append(Op("fused", k, done, prev, cur, free[0], free[1]))
            prev, cur = free[0], free[1]
        done += k
    return tuple(ops), (prev, cur)


def first_divergence(ops: tuple[Op, ...], status: np.ndarray) -> tuple[int, int] | None:
    """(op index, inner step) of the first non-finite step named by ``status``, or None."""
    if int(status[0]) == 0:
        return None
    j = int(status[0]) - 1
    if not 0 <= j < len(ops):
        raise RuntimeError(f"CUDA status word names op {j} of {len(ops)}")
    hits = np.flatnonzero(status[1 : 1 + ops[j].steps])
    return j, int(hits[0]) if hits.size else 0
