"""The CUDA engine's grid in device memory, and reading and setting it.

Position buffers whose roles rotate (the state is the pair ``prev``, ``cur``; the
stepping strategies write the others and then name the new pair), an explicit velocity
buffer for the first step after ``set_state`` ("velocity mode"), a one-byte-per-point
mask of special points (pinned or pushed), a per-row flag of the rows that hold any, a
short sorted list of them with their forces, double-buffered broken-spring bits, the
control block the kernels find their buffers through, and the status words they report
divergence in.
"""

from __future__ import annotations

import numpy as np

from .. import _core, contract
from ..config import Config
from ..errors import ConfigError, StateError
from . import cuda_loader
from .cuda_lru import LRU
from .cuda_plan import NO_STEP, STATUS_WORDS

#: Host images of the kernels' by-value structs, laid out as rust/contract.rs lays them
#: out (the Rust engine owns them; cuda/contract.h is generated from the same source).
PHYS_DTYPE = contract.struct_dtype("Phys")
CONTROL_DTYPE = contract.struct_dtype("Control")
SPECIALS_DTYPE = contract.struct_dtype("Specials")
EXTENDED_DTYPE = contract.struct_dtype("Extended")
#: The index of the special list's unused entries (after every point: it stays sorted).
_NO_POINT = np.iinfo(np.int32).max
#: The grid barrier's words (a counter and a generation).
BARRIER_WORDS = 2


class DeviceState:
    """One grid on one device; every copy and launch goes to ``stream``.

    ``velocity_kernel`` reads velocities out; ``control_kernel`` (None for the extended
    step's module, which has none) prepares each batch of the other paths.
    """

    def __init__(
        self,
        cp,
        cfg: Config,
        device,
        stream,
        buffers: int,
        velocity_kernel,
        control_kernel=None,
    ) -> None:
        self._cp = cp
        self._cfg = cfg
        self.device = device
        self.stream = stream
        self.rows, self.cols = cfg.rows, cfg.cols
        self.shape = (cfg.rows, cfg.cols, 2)
        self.points = cfg.rows * cfg.cols
        self.tear = cfg.tear_strain is not None
        self._velocity_kernel = velocity_kernel
        self._control_kernel = control_kernel
        self._constants: LRU[tuple[bool, float], dict[str, float]] = LRU(64)
        self.phys = np.frombuffer(_core.phys_struct(cfg), dtype=PHYS_DTYPE).copy()
        with device, stream:
            self.bufs = [cp.empty(self.shape, dtype=cp.float32) for _ in range(buffers)]
            self.buf_table = cp.asarray(np.array([b.data.ptr for b in self.bufs], dtype=np.uint64))
            self.vel = cp.zeros(self.shape, dtype=cp.float32)
            self._mask = cp.zeros((cfg.rows, cfg.cols), dtype=cp.uint8)
            self._row_flags = cp.zeros(cfg.rows, dtype=cp.uint8)
            self.ctrl = cp.zeros(CONTROL_DTYPE.itemsize, dtype=cp.uint8)
            self.status = cp.zeros(STATUS_WORDS, dtype=cp.int32)
            self.barrier = cp.zeros(BARRIER_WORDS, dtype=cp.uint32)
            self._status_host = cp.cuda.alloc_pinned_memory(STATUS_WORDS * 4)
            # Broken-spring bits, double-buffered (a step reads one, writes the other).
            self.broken = [
                cp.zeros((cfg.rows, cfg.cols) if self.tear else 1, dtype=cp.uint8) for _ in range(2)
            ]
        self.broken_slot = 0
        self.prev, self.cur = 0, 1
        self.velocity_mode = True
        self._pinned = np.zeros(self.points, dtype=bool)
        self._force_index = np.zeros(0, dtype=np.int64)
        self._force_value = np.zeros((0, 2), dtype=np.float32)
        self._spec_index_host = np.zeros(0, dtype=np.int64)
        # The special-point list keeps its buffers until it must grow, so a captured
        # graph stays valid while only the forces' values (the mouse grab) or the list's
        # contents or length change (the kernels search its whole capacity); the version
        # counts reallocations.
        self._spec_capacity = 0
        self.spec_version = 0
        self.specials = np.zeros(1, dtype=SPECIALS_DTYPE)
        self._spec_bufs: tuple = ()
        self._rebuild_specials()

    def free(self) -> list[int]:
        """The buffers outside the state, in order."""
        return [b for b in range(len(self.bufs)) if b not in (self.prev, self.cur)]

    # --- a batch of launches ---------------------------------------------------------
    def prepare(
        self,
        step0: int,
        gravity: bool,
        external: float,
        perm: tuple[int, ...],
        *,
        one_launch: bool = False,
    ) -> None:
        """One launch ahead of a batch: writes the control block and resets the status
        words; for a resident launch (``one_launch``) also the first diverging step
        (none yet) and the grid barrier. Stream order puts it before the batch."""
        key = (bool(gravity), float(external))
        consts = self._constants.get_or_make(
            key, lambda: dict(_core.step_constants(self._cfg, *key))
        )
        value = np.zeros(1, dtype=CONTROL_DTYPE)
        value["step0"] = step0
        value["gravity_step"] = consts["gravity_step"]
        value["external_gain"] = consts["external_gain"]
        value["perm"] = perm
        self._control_kernel(
            (1, 1, 1),
            (1, 1, 1),
            (
                self.ctrl,
                value,
                self.status,
                np.int32(STATUS_WORDS),
                np.int32(NO_STEP if one_launch else 0),
                self.barrier,
                np.int32(BARRIER_WORDS if one_launch else 0),
            ),
        )

    def read_status(self) -> np.ndarray:
        """The status words on the host (waits for the stream)."""
        status = np.frombuffer(self._status_host, dtype=np.int32, count=STATUS_WORDS)
        self.status.get(stream=self.stream, out=status)  # synchronises
        return status

    # --- reading -----------------------------------------------------------------------
    @property
    def device_velocities(self):
        """The velocities on the GPU, as a fresh CuPy float32 (rows, cols, 2) array."""
        cp = self._cp
        with self.device, self.stream:
            if self.velocity_mode:
                return self.vel.copy()
            out = cp.empty(self.shape, dtype=cp.float32)
            block = cuda_loader.VELOCITY_BLOCK
            self._velocity_kernel(
                (-(-self.points // block), 1, 1),
                (block, 1, 1),
                (
                    self.bufs[self.prev],
                    self.bufs[self.cur],
                    out,
                    np.int32(self.points),
                    np.float32(self._cfg.dt),
                ),
            )
            return out

    def positions(self) -> np.ndarray:
        with self.device:
            return self.bufs[self.cur].get(stream=self.stream)

    def velocities(self) -> np.ndarray:
        with self.device:
            return self.device_velocities.get(stream=self.stream)

    def previous_positions(self) -> np.ndarray | None:
        if self.velocity_mode:
            return None
        with self.device:
            return self.bufs[self.prev].get(stream=self.stream)

    def broken_springs(self) -> np.ndarray | None:
        if not self.tear:
            return None
        with self.device:
            return self.broken[self.broken_slot].get(stream=self.stream)

    # --- setting -----------------------------------------------------------------------
    def set_broken_springs(self, bits: np.ndarray) -> None:
        """Restores the broken-spring state; every bit must name a spring of this grid."""
        if not self.tear:
            raise StateError("broken_springs: this config lets no spring tear (tear_strain=None)")
        arr = host_array("broken_springs", bits, self.shape[:2], np.uint8)
        c = self._cfg
        extra = arr & ~_core.possible_broken_bits(
            c.rows, c.cols, c.shear_coeff != 0.0, c.bend_coeff != 0.0
        )
        if np.any(extra):
            i = int(np.flatnonzero(extra)[0])
            raise ConfigError(
                "broken",
                f"{int(arr.reshape(-1)[i]):#04x} at point {i}",
                "bits of springs that exist in the grid",
            )
        with self.device:
            self.broken[self.broken_slot].set(arr, stream=self.stream)
            self.stream.synchronize()

    def set_state(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        pos = host_array("positions", positions, self.shape, np.float32)
        vel = host_array("velocities", velocities, self.shape, np.float32)
        with self.device:
            self.bufs[self.cur].set(pos, stream=self.stream)
            self.bufs[self.prev].set(pos, stream=self.stream)
            self.vel.set(vel, stream=self.stream)
            self.stream.synchronize()
        self.velocity_mode = True

    def set_positions_pair(self, previous: np.ndarray, positions: np.ndarray) -> None:
        prev = host_array("previous_positions", previous, self.shape, np.float32)
        cur = host_array("positions", positions, self.shape, np.float32)
        with self.device:
            self.bufs[self.prev].set(prev, stream=self.stream)
            self.bufs[self.cur].set(cur, stream=self.stream)
            self.stream.synchronize()
        self.velocity_mode = False

    def rows_pair(self, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows [r0, r1) of (previous positions, positions), copied to the host."""
        self._check_rows(r0, r1)
        with self.device:
            prev = self.bufs[self.prev][r0:r1].get(stream=self.stream)
            return prev, self.bufs[self.cur][r0:r1].get(stream=self.stream)

    def set_rows_pair(self, r0: int, previous: np.ndarray, positions: np.ndarray) -> None:
        """Overwrites rows [r0, r0 + n) of the pair from host (n, cols, 2) arrays."""
        n = len(previous)
        self._check_rows(r0, r0 + n)
        prev = host_array("previous_positions", previous, (n, *self.shape[1:]), np.float32)
        cur = host_array("positions", positions, (n, *self.shape[1:]), np.float32)
        with self.device:
            self.bufs[self.prev][r0 : r0 + n].set(prev, stream=self.stream)
            self.bufs[self.cur][r0 : r0 + n].set(cur, stream=self.stream)
            self.stream.synchronize()

    def snapshot(self) -> tuple:
        """The state as device copies (a distributed run's checkpoint: no host copy)."""
        with self.device, self.stream:
            return (
                self.velocity_mode,
                self.bufs[self.prev].copy(),
                self.bufs[self.cur].copy(),
                self.vel.copy() if self.velocity_mode else None,
                self.broken[self.broken_slot].copy() if self.tear else None,
            )

    def restore(self, snap: tuple) -> None:
        """Puts a ``snapshot`` back, as set_state / set_positions_pair would."""
        velocity_mode, prev, cur, vel, broken = snap
        with self.device, self.stream:
            self.bufs[self.prev][...] = prev
            self.bufs[self.cur][...] = cur
            if vel is not None:
                self.vel[...] = vel
            if broken is not None:
                self.broken[self.broken_slot][...] = broken
            self.stream.synchronize()
        self.velocity_mode = velocity_mode

    def _check_rows(self, r0: int, r1: int) -> None:
        if self.velocity_mode:
            raise StateError(
                "the state was set with velocities and not stepped since: "
                "it has no positions one step ago"
            )
        if not 0 <= r0 <= r1 <= self.rows:
            raise ConfigError("rows", f"[{r0}, {r1})", f"a range of rows within [0, {self.rows})")

    def set_pinned(self, pinned: np.ndarray) -> None:
        mask = host_array("pinned", pinned, self.shape[:2], np.bool_)
        self._pinned = mask.reshape(-1).copy()
        self._rebuild_specials()

    def set_forces(self, indices: np.ndarray, forces: np.ndarray) -> None:
        self._force_index, self._force_value = force_list(indices, forces, self.points)
        self._rebuild_specials()

    def _rebuild_specials(self) -> None:
        cp = self._cp
        pinned_idx = np.flatnonzero(self._pinned)
        idx = np.union1d(pinned_idx, self._force_index).astype(np.int64)
        flags = np.zeros(idx.size, dtype=np.uint8)
        flags[np.isin(idx, pinned_idx, assume_unique=True)] |= contract.SPECIAL_PINNED
        force = np.zeros((idx.size, 2), dtype=np.float32)
        where = np.searchsorted(idx, self._force_index)
        flags[where] |= contract.SPECIAL_FORCED
        force[where] = self._force_value
        rows = np.zeros(self.rows, dtype=np.uint8)
        rows[idx // self.cols] = 1
        count = int(idx.size)
        with self.device, self.stream:
            if count > self._spec_capacity or not self._spec_bufs:  # (the first call: none yet)
                capacity = max(16, count, 2 * self._spec_capacity)
                self._spec_bufs = (
                    cp.zeros(capacity, dtype=cp.int32),
                    cp.zeros((capacity, 2), dtype=cp.float32),
                )
                self._spec_capacity = capacity
                self.spec_version += 1  # captured graphs point at the old buffers
            d_idx, d_force = self._spec_bufs
            flat_mask = self._mask.reshape(-1)
            if self._spec_index_host.size:
                flat_mask[cp.asarray(self._spec_index_host)] = 0
            if count:
                d_idx[:count].set(idx.astype(np.int32), stream=self.stream)
                d_force[:count].set(force, stream=self.stream)
                flat_mask[d_idx[:count]] = cp.asarray(flags)
            # The rest of the list: indices past every point, so the kernels search the
            # whole capacity (a captured argument that changes only when the list grows).
            d_idx[count:].fill(_NO_POINT)
            self._row_flags.set(rows, stream=self.stream)
            self.stream.synchronize()  # the host arrays may be freed after we return
        self._spec_index_host = idx
        s = self.specials
        s["mask"], s["row_flags"] = self._mask.data.ptr, self._row_flags.data.ptr
        s["index"], s["force"] = d_idx.data.ptr, d_force.data.ptr
        s["count"] = self._spec_capacity


def force_list(
    indices: np.ndarray, forces: np.ndarray, points: int, who: str = ""
) -> tuple[np.ndarray, np.ndarray]:
    """The engine's form of user forces checked (``who``: the member, in messages): the
    point indices (int64, sorted, distinct, in the grid) and their forces (float32)."""
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    val = np.asarray(forces, dtype=np.float32).reshape(-1, 2)
    if idx.size != val.shape[0]:
        raise StateError(f"{who}forces has {val.shape[0]} rows, expected {idx.size}")
    if idx.size and (idx.min() < 0 or idx.max() >= points):
        raise StateError(f"{who}point index outside the grid of {points} points")
    order = np.argsort(idx, kind="stable")
    idx, val = idx[order], val[order]
    if np.any(idx[1:] == idx[:-1]):
        raise StateError(f"{who}a point index is given more than once")
    return idx, np.ascontiguousarray(val)


def host_array(name: str, value, shape: tuple[int, ...], dtype) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != dtype or arr.shape != shape:
        raise StateError(
            f"{name} must be {np.dtype(dtype).name} of shape {shape}, got {arr.dtype} {arr.shape}"
        )
    return np.ascontiguousarray(arr)
