"""An Ensemble's members on one GPU: ensemble_kernel of cuda/softbody.cu steps every
member in one launch per step, the state kept on the device.

It has the native ensemble's methods (softbody._core.Ensemble), so softbody.Ensemble
drives either. Device memory: positions ``(3, B, rows, cols, 2)``, each member's pair
rotating through the three slots by its own step count (the kernel's comment says why:
a frozen member's pair stays put), explicit velocities for the first step after
``set_state``, a SPECIAL_* byte per point, dense user forces, and per member its Phys,
Control and MEMBER_* flags and a status word. A call runs in batches of at most
CHUNK_STEPS launches; the host reads the status words after each batch (a member that
diverged, and at which launch) and stops early when every member is frozen.
Velocities are computed on the host from the copied pair, (cur - prev) / dt rounded
as float32, the CPU engine's operations.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _core, contract
from ..config import Config
from ..errors import ConfigError
from . import cuda_loader
from .cuda_plan import CHUNK_STEPS
from .cuda_state import CONTROL_DTYPE, PHYS_DTYPE, force_list, host_array

#: Status word of a member frozen before the batch (the kernel skips it).
FROZEN = -1
#: The most blocks one launch has (CUDA's limit of gridDim.x).
MAX_BLOCKS = (1 << 31) - 1


class CudaEnsemble:
    """B grids of one shape on the current CUDA device; ``mode`` "parity" or "fast"."""

    def __init__(self, configs: Sequence[Config], mode: str) -> None:
        import cupy as cp

        self._cp = cp
        self._cfgs = tuple(configs)
        first = self._cfgs[0]
        self.rows, self.cols = first.rows, first.cols
        self.points = first.rows * first.cols
        self.members = len(self._cfgs)
        b, shape = self.members, (first.rows, first.cols)
        self._blocks = -(-self.points // cuda_loader.POINT_BLOCK)
        if self._blocks * b > MAX_BLOCKS:  # one launch's grid holds every member
            raise ConfigError(
                "configs", f"{b} members", f"at most {MAX_BLOCKS // self._blocks} of {shape}"
            )
        self._steps = np.zeros(b, np.uint64)
        self._velocity_mode = np.ones(b, np.bool_)
        self._gravity = np.ones(b, np.bool_)
        self._external = np.zeros(b, np.float64)
        # Each member's Control values for its gravity switch and random-force scale.
        self._gravity_step = np.zeros(b, np.float32)
        self._external_gain = np.zeros(b, np.float32)
        self._diverged: dict[int, int] = {}
        self._mask = np.zeros((b, *shape), np.uint8)
        self._dt = np.array([c.dt for c in self._cfgs], np.float32).reshape(b, 1, 1, 1)
        self._device = cp.cuda.Device(cp.cuda.runtime.getDevice())
        phys = b"".join(_core.phys_struct(c) for c in self._cfgs)
        assert len(phys) == b * PHYS_DTYPE.itemsize
        with self._device:
            module = cuda_loader.load_module(mode, self._device.id, (cuda_loader.ENSEMBLE_KERNEL,))
            self._kernel = module.get_function(cuda_loader.ENSEMBLE_KERNEL)
            self._stream = cp.cuda.Stream(non_blocking=True)
            with self._stream:
                self._pos = cp.zeros((3, b, *shape, 2), dtype=cp.float32)
                self._vel = cp.zeros((b, *shape, 2), dtype=cp.float32)
                self._d_mask = cp.zeros((b, *shape), dtype=cp.uint8)
                self._force = cp.zeros((b, *shape, 2), dtype=cp.float32)
                self._phys = cp.asarray(np.frombuffer(phys, np.uint8))
                self._ctrl = cp.zeros(b * CONTROL_DTYPE.itemsize, dtype=cp.uint8)
                self._flags = cp.zeros(b, dtype=cp.uint8)
                self._status = cp.zeros(b, dtype=cp.int32)
        for k in range(b):
            self._set_constants(k)

    @property
    def threads(self) -> None:
        """None: a GPU runs one thread per point, not a pool."""
        return None

    def __len__(self) -> int:
        return self.members

    # --- reading ------------------------------------------------------------------
    def _slots(self, offset: int) -> np.ndarray:
        return ((self._steps + np.uint64(offset)) % np.uint64(3)).astype(np.int64)

    def _gather(self, offset: int) -> np.ndarray:
        """Every member's slot (step count + offset) mod 3 on the host: one copy per
        slot in use (one when the members are in step)."""
        slots = self._slots(offset)
        out = np.empty((self.members, self.rows, self.cols, 2), np.float32)
        with self._device:
            for k in np.unique(slots):
                whole = self._pos[int(k)].get(stream=self._stream)
                out[slots == k] = whole[slots == k]
        return out

    def positions(self) -> np.ndarray:
        return self._gather(1)

    def velocities(self) -> np.ndarray:
        cur, prev = self._gather(1), self._gather(0)
        with np.errstate(all="ignore"):
            out = (cur - prev) / self._dt
        if self._velocity_mode.any():
            with self._device:
                vel = self._vel.get(stream=self._stream)
            out[self._velocity_mode] = vel[self._velocity_mode]
        return out

    def previous_positions(self, b: int) -> np.ndarray | None:
        return None if self._velocity_mode[b] else self._read(b, 0)

    def _read(self, b: int, offset: int) -> np.ndarray:
        """Member b's slot (its step count + offset) mod 3 on the host."""
        with self._device:
            return self._pos[int(self._slots(offset)[b]), b].get(stream=self._stream)

    def step_counts(self) -> np.ndarray:
        return self._steps.copy()

    def diverged(self) -> list[tuple[int, int]]:
        return sorted(self._diverged.items())

    # --- setting ------------------------------------------------------------------
    def _write(self, b: int, offset: int, value: np.ndarray) -> None:
        with self._device:
            self._pos[int(self._slots(offset)[b]), b].set(value, stream=self._stream)
            self._stream.synchronize()

    def set_state(self, b: int, positions: np.ndarray, velocities: np.ndarray) -> None:
        pos = self._grid(b, "positions", positions)
        vel = self._grid(b, "velocities", velocities)
        self._write(b, 0, pos)
        self._write(b, 1, pos)
        with self._device:
            self._vel[b].set(vel, stream=self._stream)
            self._stream.synchronize()
        self._velocity_mode[b] = True

    def set_positions_pair(self, b: int, previous: np.ndarray, positions: np.ndarray) -> None:
        prev = self._grid(b, "previous_positions", previous)
        cur = self._grid(b, "positions", positions)
        self._write(b, 0, prev)
        self._write(b, 1, cur)
        self._velocity_mode[b] = False

    def set_pinned(self, b: int, pinned: np.ndarray) -> None:
        mask = host_array(f"member {b}: pinned", pinned, (self.rows, self.cols), np.bool_)
        bits = self._mask[b] & ~np.uint8(contract.SPECIAL_PINNED)
        self._upload_mask(b, np.where(mask, bits | contract.SPECIAL_PINNED, bits))

    def set_forces(self, b: int, indices: np.ndarray, forces: np.ndarray) -> None:
        idx, val = force_list(indices, forces, self.points, f"member {b}: ")
        dense = np.zeros((self.points, 2), np.float32)
        dense[idx] = val
        bits = self._mask[b].reshape(-1) & ~np.uint8(contract.SPECIAL_FORCED)
        bits[idx] |= np.uint8(contract.SPECIAL_FORCED)
        with self._device:
            self._force[b].set(dense.reshape(self.rows, self.cols, 2), stream=self._stream)
        self._upload_mask(b, bits.reshape(self.rows, self.cols))

    def set_controls(
        self,
        b: int,
        step_count: int,
        gravity_enabled: bool,
        external_magnitude: float,
        diverged: int | None,
    ) -> None:
        count = int(step_count)
        if count != int(self._steps[b]):  # the pair moves to the slots of the new count
            prev, cur = self._read(b, 0), self._read(b, 1)
            self._steps[b] = np.uint64(count)
            self._write(b, 0, prev)
            self._write(b, 1, cur)
        self._gravity[b] = bool(gravity_enabled)
        self._external[b] = float(external_magnitude)
        self._set_constants(b)
        if diverged is None:
            self._diverged.pop(b, None)
        else:
            self._diverged[b] = int(diverged)

    # --- stepping -----------------------------------------------------------------
    def step(self, n: int) -> list[tuple[int, int]]:
        """Up to n steps of every member not frozen; the members this call froze."""
        froze: list[int] = []
        done = 0
        while done < n and len(self._diverged) < self.members:
            m = min(n - done, CHUNK_STEPS)
            froze += self._batch(m)
            done += m
        return [(b, self._diverged[b]) for b in froze]

    def _batch(self, m: int) -> list[int]:
        b = self.members
        frozen = np.zeros(b, np.bool_)
        frozen[list(self._diverged)] = True
        ctrl = np.zeros(b, CONTROL_DTYPE)
        ctrl["step0"] = self._steps
        ctrl["gravity_step"] = self._gravity_step
        ctrl["external_gain"] = self._external_gain
        flags = np.where(self._velocity_mode, contract.MEMBER_VEL, 0).astype(np.uint8)
        flags[self._external != 0.0] |= np.uint8(contract.MEMBER_EXT)
        status = np.where(frozen, FROZEN, 0).astype(np.int32)
        launched = 0
        with self._device, self._stream:
            self._ctrl.set(np.frombuffer(ctrl.tobytes(), np.uint8), stream=self._stream)
            self._flags.set(flags, stream=self._stream)
            self._status.set(status, stream=self._stream)
            args = [self._phys, self._ctrl, self._flags, self._pos, self._vel, self._d_mask]
            args += [self._force, self._status, np.int32(b), np.int32(self._blocks)]
            grid, block = (self._blocks * b, 1, 1), (cuda_loader.POINT_BLOCK, 1, 1)
            try:
                for op in range(m):
                    self._kernel(grid, block, (*args, np.int32(op)))
                    launched += 1
            finally:  # (Ctrl-C between launches: what was launched still counts)
                froze = self._settle(self._status.get(stream=self._stream), frozen, launched)
        return froze

    def _settle(self, status: np.ndarray, frozen: np.ndarray, launched: int) -> list[int]:
        """Step counts after a batch of ``launched`` launches, and the members it froze."""
        froze = []
        for b in np.flatnonzero(~frozen):
            failed = int(status[b])
            done = launched if failed == 0 else failed - 1
            self._steps[b] += np.uint64(done)
            if done:
                self._velocity_mode[b] = False
            if failed > 0:
                self._diverged[int(b)] = int(self._steps[b])
                froze.append(int(b))
        return froze

    # --- internals ----------------------------------------------------------------
    def _set_constants(self, b: int) -> None:
        k = dict(
            _core.step_constants(self._cfgs[b], bool(self._gravity[b]), float(self._external[b]))
        )
        self._gravity_step[b] = k["gravity_step"]
        self._external_gain[b] = k["external_gain"]

    def _upload_mask(self, b: int, bits: np.ndarray) -> None:
        self._mask[b] = bits
        with self._device:
            self._d_mask[b].set(np.ascontiguousarray(self._mask[b]), stream=self._stream)
            self._stream.synchronize()

    def _grid(self, b: int, name: str, value: np.ndarray) -> np.ndarray:
        return host_array(f"member {b}: {name}", value, (self.rows, self.cols, 2), np.float32)
