"""The extended step (shear, bend, tearing, wind, obstacles): ``extended_kernel``, one
thread per point, one launch per step, three rotating position buffers and
double-buffered broken-spring bits. Always compiled exact, so "cuda-fast" then equals
"cuda" and "cpu" bit for bit (the documented slower path).
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..config import Config
from . import cuda_loader
from .cuda_lru import LRU
from .cuda_plan import CHUNK_STEPS
from .cuda_state import EXTENDED_DTYPE, DeviceState


class ExtendedStepper:
    """One extended_kernel launch per step; the status read once per chunk of launches."""

    steps_per_pass = 1
    kernel = "extended"

    def __init__(self, state: DeviceState, module, cfg: Config) -> None:
        self._state = state
        self._cfg = cfg
        self._structs: LRU[tuple[bool, float], np.ndarray] = LRU(64)
        get = module.get_function
        self._kernels = {
            (ext, vel): get(cuda_loader.extended_name(ext, vel))
            for ext in (False, True)
            for vel in (False, True)
        }

    def describe(self) -> str:
        return "extended step, one launch per step, exact"

    def step(self, n: int, first_step: int, gravity: bool, external: float) -> int:
        """Up to n steps; how many completed before a divergence."""
        key = (gravity, external)
        x = self._structs.get_or_make(
            key,
            lambda: np.frombuffer(
                _core.extended_struct(self._cfg, gravity, external), dtype=EXTENDED_DTYPE
            ).copy(),
        )
        ext = external != 0.0
        done = 0
        while done < n:
            m = min(n - done, CHUNK_STEPS)
            completed = self._advance(m, first_step + done, x, ext)
            done += completed
            if completed < m:
                break
        return done

    def _advance(self, m: int, step0: int, x: np.ndarray, ext: bool) -> int:
        """m launches; on divergence keep the state before the failed step (its launch
        wrote only buffers outside that state, later launches wrote nothing)."""
        s = self._state
        bufs, broken = s.bufs, s.broken
        block = cuda_loader.EXTENDED_BLOCK
        grid = (-(-s.points // block), 1, 1)
        before = []  # (prev, cur, velocity mode, broken slot) before each launch
        prev, cur, vel, slot = s.prev, s.cur, s.velocity_mode, s.broken_slot
        s.status.fill(0)
        for j in range(m):
            before.append((prev, cur, vel, slot))
            out = 3 - prev - cur  # the third of the three buffers
            self._kernels[(ext, vel)](
                grid,
                (block, 1, 1),
                (
                    x,
                    s.vel if vel else bufs[prev],
                    bufs[cur],
                    bufs[out],
                    broken[slot],
                    broken[slot ^ 1],
                    s.specials,
                    np.uint64(step0 + j),
                    np.int32(j),
                    s.status,
                ),
            )
            prev, cur, vel = cur, out, False
            if s.tear:
                slot ^= 1
        status = s.read_status()
        bad = int(status[0])
        if bad:
            if not 1 <= bad <= m:
                raise RuntimeError(f"CUDA status word names launch {bad - 1} of {m}")
            prev, cur, vel, slot = before[bad - 1]
        s.prev, s.cur, s.velocity_mode, s.broken_slot = prev, cur, vel, slot
        return bad - 1 if bad else m
