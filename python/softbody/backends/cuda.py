"""The CUDA backend: cuda/softbody.cu run through CuPy, the state kept on the GPU.

``CudaEngine`` keeps the grid in device memory between calls: position buffers whose
roles rotate (the state is the pair ``prev``, ``cur``; the others are written), an
explicit velocity buffer for the first step after ``set_state`` ("velocity mode"), a
one-byte-per-point mask of special points (pinned or pushed), a per-row flag of the
rows that hold any, and a short sorted list of them with their forces.

``step(n)`` takes one of three paths:

* small grids with ``steps_per_pass=None``: the resident kernel runs all n steps in one
  launch (one block per tile, a grid-wide barrier every ``depth`` steps of its shape);
* otherwise: CUDA graphs of launches, each advancing the grid ``steps_per_pass`` steps:
  ``point_kernel`` for one step (the specification's design, each mass on its own
  CUDA thread), ``fused_kernel`` for more (strips of the grid, steps fused in
  registers), captured once per plan and replayed. A graph holds a power
  of two of steps (at most ``CHUNK_STEPS``; n is cut into the largest that fit), and
  the first step after set_state (velocity mode) is a graph of one step, so an engine
  ever captures at most 11 graphs per random-force variant and 2 of that first step,
  whatever the call pattern. The kernels find their buffers
  through a control block in device memory (step number, gravity, force scale, buffer
  rotation), so one captured graph serves every rotation;
* a config with terms beyond the specification (``cfg.has_extras``): the extended
  step, ``extended_kernel`` (one thread per point, one launch per step, three rotating
  position buffers and double-buffered broken-spring bits), chosen at construction; it
  is always compiled exact, so "cuda-fast" then equals "cuda" and "cpu" bit for bit
  (the documented slower path). The paths above are not used then.

The host synchronises once per launch, graph or batch of extended launches to read a
small status word (divergence). Positions and velocities are copied to the host only
when read.

Two arithmetic modes (``mode``): ``"parity"`` (backend "cuda"), the exact float32
operations of docs/step-contract.md, bit-identical to the CPU engine; ``"fast"``
(backend "cuda-fast"), approximate maths within a stated tolerance of a float64
reference (tests/test_cuda_parity.py).
"""

from __future__ import annotations

import functools

import numpy as np

from .. import _core, contract
from ..config import Config
from ..errors import ConfigError, StateError
from . import cuda_loader, cuda_plan
from .cuda_lru import LRU
from .cuda_plan import (
    CHUNK_STEPS,
    NO_STEP,
    RESIDENT_CHUNK,
    STATUS_WORDS,
    Card,
    Op,
    ResidentKind,
    first_divergence,
    graph_steps,
    plan_ops,
    resident_shapes,
)

__all__ = [
    "CHUNK_STEPS",
    "CONTROL_DTYPE",
    "EXTENDED_DTYPE",
    "PHYS_DTYPE",
    "RESIDENT_CHUNK",
    "SPECIALS_DTYPE",
    "STATUS_WORDS",
    "Card",
    "CudaEngine",
    "Op",
    "first_divergence",
    "graph_steps",
    "plan_ops",
    "possible_broken_bits",
    "resident_shapes",
    "unavailable_reason",
]

INSTALL_HINT = "pip install 'softbody[cuda]' (CUDA 12 drivers) or 'softbody[cuda13]' (CUDA 13)"
#: CU_FUNC_ATTRIBUTE_NON_PORTABLE_CLUSTER_SIZE_ALLOWED: a kernel may launch clusters
#: larger than cuda_loader.PORTABLE_CLUSTER.
NON_PORTABLE_CLUSTER_ATTRIBUTE = 14
#: Captured graphs kept per engine (least recently used dropped first): room for every
#: length of graph_steps in each of the four variants.
GRAPH_CACHE_SIZE = 48
#: The index of the special list's unused entries (after every point: it stays sorted).
_NO_POINT = np.iinfo(np.int32).max

#: Host images of the kernels' by-value structs, laid out as rust/contract.rs lays them
#: out (the Rust engine owns them; cuda/contract.h is generated from the same source).
PHYS_DTYPE = contract.struct_dtype("Phys")
CONTROL_DTYPE = contract.struct_dtype("Control")
SPECIALS_DTYPE = contract.struct_dtype("Specials")
EXTENDED_DTYPE = contract.struct_dtype("Extended")


@functools.cache
def unavailable_reason() -> str | None:
    """Why the CUDA backend cannot run here (with how to fix it), or None when it can."""
    try:
        import cupy
    except Exception as exc:  # ImportError, or a broken CUDA library underneath
        return f"CuPy is not importable ({exc}); install it with {INSTALL_HINT}"
    try:
        count = cupy.cuda.runtime.getDeviceCount()
    except Exception as exc:
        return (
            f"no usable CUDA device ({exc}); check the NVIDIA driver and that the CuPy "
            f"wheel matches its CUDA version: {INSTALL_HINT}"
        )
    if count == 0:
        return "no CUDA device found; the CUDA backend needs an NVIDIA GPU"
    try:
        cupy.cuda.nvrtc.getVersion()
    except Exception as exc:
        return f"NVRTC (CUDA's run-time compiler) did not load ({exc}); reinstall CuPy"
    return None


#: Seconds per step of each one-launch shape a (device, grid, mode) could take, where it
#: had two to choose from.
_RESIDENT_TIMES: dict[tuple, dict[ResidentKind, float]] = {}
#: How long each timed launch of a candidate shape lasts (about), and how many rounds
#: time every candidate in turn (the best round counts: the card's clock may still be
#: rising during the first).
CHOICE_SECONDS = 5e-4
CHOICE_ROUNDS = 3


# --- the engine -------------------------------------------------------------------------------
class CudaEngine:
    """The grid on one CUDA device. See the module docstring for modes and paths."""

    def __init__(
        self,
        cfg: Config,
        threads: int | None,
        positions: np.ndarray,
        velocities: np.ndarray,
        pinned: np.ndarray,
        *,
        mode: str = "parity",
        steps_per_pass: int | None = None,
        device: int | None = None,
    ) -> None:
        import cupy

        if mode not in cuda_loader.MODES:
            raise ConfigError("mode", mode, f"one of {', '.join(cuda_loader.MODES)}")
        self._cp = cupy
        self._cfg = cfg
        self._mode = mode
        self._tear = cfg.tear_strain is not None
        self._shape = (cfg.rows, cfg.cols, 2)
        self._points = cfg.rows * cfg.cols
        self._device = cupy.cuda.Device(cupy.cuda.runtime.getDevice() if device is None else device)
        props = cupy.cuda.runtime.getDeviceProperties(self._device.id)
        name = props["name"]
        self._device_name = name.decode() if isinstance(name, bytes) else str(name)
        self._multiprocessors = int(props["multiProcessorCount"])
        self._card = Card(
            self._device.id,
            self._device_name,
            self._multiprocessors,
            int(self._device.compute_capability),
        )
        path = cuda_plan.choose_path(cfg, mode, steps_per_pass, self._card)
        self._extended = path.kind == "extended"
        candidates = list(path.candidates)
        shape = candidates[0] if candidates else None
        self._resident: ResidentKind | None = shape
        #: Seconds per step the candidate one-launch shapes took (empty: not timed).
        self.resident_times: dict[ResidentKind, float] = {}
        self._graph_depth = path.graph_depth
        self._steps_per_pass = (
            1 if self._extended else shape.depth if shape is not None else self._graph_depth
        )
        self._graphs: LRU[tuple, object] = LRU(GRAPH_CACHE_SIZE)
        self.graph_captures = 0  # how many graphs this engine has captured (for benchmarks)
        self._consts: LRU[tuple[bool, float], dict[str, float]] = LRU(64)
        self._phys = np.frombuffer(_core.phys_struct(cfg), dtype=PHYS_DTYPE).copy()
        self._ext_structs: LRU[tuple[bool, float], np.ndarray] = LRU(64)
        with self._device:
            self._kernels = (
                self._load_extended_kernels() if self._extended else self._load_kernels()
            )
            self._stream = cupy.cuda.Stream(non_blocking=True)
            with self._stream:
                # Six buffers let a resident run keep its input while it ping-pongs; the
                # extended step rotates three (prev, cur, out).
                count = path.buffers
                self._bufs = [cupy.empty(self._shape, dtype=cupy.float32) for _ in range(count)]
                self._buf_table = cupy.asarray(
                    np.array([b.data.ptr for b in self._bufs], dtype=np.uint64)
                )
                self._vel = cupy.zeros(self._shape, dtype=cupy.float32)
                self._mask = cupy.zeros((cfg.rows, cfg.cols), dtype=cupy.uint8)
                self._row_flags = cupy.zeros(cfg.rows, dtype=cupy.uint8)
                self._ctrl = cupy.zeros(CONTROL_DTYPE.itemsize, dtype=cupy.uint8)
                self._status = cupy.zeros(STATUS_WORDS, dtype=cupy.int32)
                self._barrier = cupy.zeros(2, dtype=cupy.uint32)
                self._status_host = cupy.cuda.alloc_pinned_memory(STATUS_WORDS * 4)
                # Broken-spring bits, double-buffered (a step reads one, writes the other).
                self._broken = [
                    cupy.zeros((cfg.rows, cfg.cols) if self._tear else 1, dtype=cupy.uint8)
                    for _ in range(2)
                ]
        self._broken_slot = 0
        self._prev, self._cur = 0, 1
        self._velocity_mode = True
        self._pinned = np.zeros(self._points, dtype=bool)
        self._force_index = np.zeros(0, dtype=np.int64)
        self._force_value = np.zeros((0, 2), dtype=np.float32)
        self._spec_index_host = np.zeros(0, dtype=np.int64)
        # The special-point list keeps its buffers until it must grow, so a captured
        # graph stays valid while only the forces' values (the mouse grab) or the list's
        # contents or length change (the kernels search its whole capacity); the version
        # counts reallocations.
        self._spec_capacity = 0
        self._spec_version = 0
        self._spec_count = 0
        self._specials = np.zeros(1, dtype=SPECIALS_DTYPE)
        self._spec_bufs: tuple = ()
        self._rebuild_specials()
        self.set_state(positions, velocities)
        self.set_pinned(pinned)
        if candidates:
            self._take_resident(candidates)

    # --- what it is -------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The backend this engine is: "cuda" (parity mode) or "cuda-fast"."""
        return "cuda-fast" if self._mode == "fast" else "cuda"

    @property
    def threads(self) -> None:
        """None: a GPU runs one thread per point (or a few), not a pool."""
        return None

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def steps_per_pass(self) -> int:
        return self._steps_per_pass

    @property
    def resident(self) -> bool:
        """True when step(n) runs all its steps in one launch (small grids)."""
        return self._resident is not None

    @property
    def resident_shape(self) -> ResidentKind | None:
        """The cluster or tile shape of the one-launch path, None off it."""
        return self._resident

    @property
    def card(self) -> Card:
        """The device as the plan sees it."""
        return self._card

    @property
    def kernel(self) -> str:
        """What runs the steps: "extended" (terms beyond the specification), "resident"
        (every step of a call in one launch), "per-mass" (the specification's design:
        one CUDA thread per mass, one launch per step) or "fused" (several steps per
        launch over strips of the grid)."""
        if self._extended:
            return "extended"
        if self._resident is not None:
            return "resident"
        return "per-mass" if self._steps_per_pass == 1 else "fused"

    @property
    def stream(self):
        """The CuPy stream every launch of this engine goes to (for event timing)."""
        return self._stream

    @property
    def device_name(self) -> str:
        return self._device_name

    # --- state --------------------------------------------------------------------------
    @property
    def device_positions(self):
        """The current positions on the GPU: CuPy float32 (rows, cols, 2), no copy."""
        return self._bufs[self._cur]

    @property
    def device_velocities(self):
        """The velocities on the GPU, as a fresh CuPy float32 (rows, cols, 2) array."""
        cp = self._cp
        with self._device, self._stream:
            if self._velocity_mode:
                return self._vel.copy()
            out = cp.empty(self._shape, dtype=cp.float32)
            block = cuda_loader.VELOCITY_BLOCK
            self._kernels["velocity"](
                (-(-self._points // block), 1, 1),
                (block, 1, 1),
                (
                    self._bufs[self._prev],
                    self._bufs[self._cur],
                    out,
                    np.int32(self._points),
                    np.float32(self._cfg.dt),
                ),
            )
            return out

    def positions(self) -> np.ndarray:
        with self._device:
            return self._bufs[self._cur].get(stream=self._stream)

    def velocities(self) -> np.ndarray:
        with self._device:
            return self.device_velocities.get(stream=self._stream)

    @property
    def extended(self) -> bool:
        """True when the config has terms beyond the specification: every step then runs
        the exact extended kernel (also on "cuda-fast"), one step per launch."""
        return self._extended

    def broken_springs(self) -> np.ndarray | None:
        """Broken-spring bits, uint8 (rows, cols), or None when nothing can tear."""
        if not self._tear:
            return None
        with self._device:
            return self._broken[self._broken_slot].get(stream=self._stream)

    def set_broken_springs(self, bits: np.ndarray) -> None:
        """Restores the broken-spring state; every bit must name a spring of this grid."""
        if not self._tear:
            raise StateError("broken_springs: this config lets no spring tear (tear_strain=None)")
        arr = _host_array("broken_springs", bits, self._shape[:2], np.uint8)
        c = self._cfg
        extra = arr & ~possible_broken_bits(
            c.rows, c.cols, c.shear_coeff != 0.0, c.bend_coeff != 0.0
        )
        if np.any(extra):
            i = int(np.flatnonzero(extra)[0])
            raise ConfigError(
                "broken",
                f"{int(arr.reshape(-1)[i]):#04x} at point {i}",
                "bits of springs that exist in the grid",
            )
        with self._device:
            self._broken[self._broken_slot].set(arr, stream=self._stream)
            self._stream.synchronize()

    def previous_positions(self) -> np.ndarray | None:
        if self._velocity_mode:
            return None
        with self._device:
            return self._bufs[self._prev].get(stream=self._stream)

    def set_state(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        pos = _host_array("positions", positions, self._shape, np.float32)
        vel = _host_array("velocities", velocities, self._shape, np.float32)
        with self._device:
            self._bufs[self._cur].set(pos, stream=self._stream)
            self._bufs[self._prev].set(pos, stream=self._stream)
            self._vel.set(vel, stream=self._stream)
            self._stream.synchronize()
        self._velocity_mode = True

    def set_positions_pair(self, previous: np.ndarray, positions: np.ndarray) -> None:
        prev = _host_array("previous_positions", previous, self._shape, np.float32)
        cur = _host_array("positions", positions, self._shape, np.float32)
        with self._device:
            self._bufs[self._prev].set(prev, stream=self._stream)
            self._bufs[self._cur].set(cur, stream=self._stream)
            self._stream.synchronize()
        self._velocity_mode = False

    def set_pinned(self, pinned: np.ndarray) -> None:
        mask = _host_array("pinned", pinned, self._shape[:2], np.bool_)
        self._pinned = mask.reshape(-1).copy()
        self._rebuild_specials()

    def set_forces(self, indices: np.ndarray, forces: np.ndarray) -> None:
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        val = np.asarray(forces, dtype=np.float32).reshape(-1, 2)
        if idx.size != val.shape[0]:
            raise StateError(f"forces has {val.shape[0]} rows, expected {idx.size}")
        if idx.size and (idx.min() < 0 or idx.max() >= self._points):
            raise StateError(f"point index outside the grid of {self._points} points")
        order = np.argsort(idx, kind="stable")
        idx, val = idx[order], val[order]
        if np.any(idx[1:] == idx[:-1]):
            raise StateError("a point index is given more than once")
        self._force_index = idx
        self._force_value = np.ascontiguousarray(val)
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
        rows = np.zeros(self._cfg.rows, dtype=np.uint8)
        rows[idx // self._cfg.cols] = 1
        count = int(idx.size)
        with self._device, self._stream:
            if count > self._spec_capacity or not self._spec_bufs:  # (the first call: none yet)
                capacity = max(16, count, 2 * self._spec_capacity)
                self._spec_bufs = (
                    cp.zeros(capacity, dtype=cp.int32),
                    cp.zeros((capacity, 2), dtype=cp.float32),
                )
                self._spec_capacity = capacity
                self._spec_version += 1
                self._graphs.clear()  # they point at the old buffers
            d_idx, d_force = self._spec_bufs
            flat_mask = self._mask.reshape(-1)
            if self._spec_index_host.size:
                flat_mask[cp.asarray(self._spec_index_host)] = 0
            if count:
                d_idx[:count].set(idx.astype(np.int32), stream=self._stream)
                d_force[:count].set(force, stream=self._stream)
                flat_mask[d_idx[:count]] = cp.asarray(flags)
            # The rest of the list: indices past every point, so the kernels search the
            # whole capacity (a captured argument that changes only when the list grows).
            d_idx[count:].fill(_NO_POINT)
            self._row_flags.set(rows, stream=self._stream)
            self._stream.synchronize()  # the host arrays may be freed after we return
        self._spec_index_host = idx
        s = self._specials
        s["mask"], s["row_flags"] = self._mask.data.ptr, self._row_flags.data.ptr
        s["index"], s["force"] = d_idx.data.ptr, d_force.data.ptr
        s["count"] = self._spec_capacity
        self._spec_count = count

    # --- running ------------------------------------------------------------------------
    def step(
        self, n: int, first_step: int, gravity_enabled: bool, external_magnitude: float
    ) -> int:
        """Run up to n steps; return how many completed before the first non-finite one.

        The state is left as it was after the completed steps (the diverging step is not
        committed), exactly as on the CPU.
        """
        if self._extended:
            return self._step_extended(n, first_step, gravity_enabled, external_magnitude)
        consts = self._constants(bool(gravity_enabled), float(external_magnitude))
        ext = float(external_magnitude) != 0.0
        done = 0
        with self._device, self._stream:
            while done < n:
                step0 = first_step + done
                if self._resident is not None and not self._velocity_mode:
                    m = min(n - done, RESIDENT_CHUNK)
                    completed = self._advance_resident(m, step0, consts, ext)
                else:
                    # The first step after set_state (velocity mode) is a graph of its
                    # own, so velocity-mode graphs have one length only.
                    alone = self._resident is not None or self._velocity_mode
                    m = 1 if alone else graph_steps(n - done)
                    completed = self._advance_graph(m, step0, consts, ext, self._graph_depth)
                done += completed
                if completed < m:
                    break
        return done

    def _constants(self, gravity: bool, ext: float) -> dict[str, float]:
        """The step's float32 constants, from the native module (the one place)."""
        return self._consts.get_or_make(
            (gravity, ext), lambda: dict(_core.step_constants(self._cfg, gravity, ext))
        )

    def _set_control(
        self,
        step0: int,
        consts: dict[str, float],
        perm: tuple[int, ...],
        *,
        one_launch: bool = False,
    ) -> None:
        """One launch ahead of a batch: writes the control block and resets the status
        words; for a resident launch (``one_launch``) also the first diverging step
        (none yet) and the grid barrier. Stream order puts it before the batch."""
        value = np.zeros(1, dtype=CONTROL_DTYPE)
        value["step0"] = step0
        value["gravity_step"] = consts["gravity_step"]
        value["external_gain"] = consts["external_gain"]
        value["perm"] = perm
        self._kernels["control"](
            (1, 1, 1),
            (1, 1, 1),
            (
                self._ctrl,
                value,
                self._status,
                np.int32(STATUS_WORDS),
                np.int32(NO_STEP if one_launch else 0),
                self._barrier,
                np.int32(self._barrier.size if one_launch else 0),
            ),
        )

    def _read_status(self) -> np.ndarray:
        status = np.frombuffer(self._status_host, dtype=np.int32, count=STATUS_WORDS)
        self._status.get(stream=self._stream, out=status)  # synchronises
        return status

    def _advance_graph(self, m: int, step0: int, consts: dict, ext: bool, k: int) -> int:
        """One graph of m steps; on divergence restore the state and replay up to it."""
        ops, end = plan_ops(m, self._velocity_mode, k)
        free = [b for b in range(len(self._bufs)) if b not in (self._prev, self._cur)]
        perm = (self._prev, self._cur, free[0], free[1])
        graph = self._graph(m, self._velocity_mode, k, ops, ext)
        self._set_control(step0, consts, perm)
        graph.launch(stream=self._stream)
        hit = first_divergence(ops, self._read_status())
        if hit is None:
            self._prev, self._cur = perm[end[0]], perm[end[1]]
            self._velocity_mode = False
            return m
        j, t = hit
        op = ops[j]
        self._prev, self._cur = perm[op.prev], perm[op.cur]
        self._velocity_mode = op.kind == "vstep"
        done = op.offset
        if t > 0:  # a fused op diverged inside: redo its first t steps one by one
            done += self._advance_graph(t, step0 + done, consts, ext, 1)
        return done

    def _graph(self, m: int, velocity: bool, k: int, ops: tuple[Op, ...], ext: bool):
        """The captured graph of a plan (cached: the plan and flags determine its launches)."""
        key = (m, velocity, k, ext, self._spec_version)
        graph = self._graphs.get(key)
        if graph is not None:
            return graph
        rows, cols = self._shape[:2]
        stream = self._stream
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
                        self._phys,
                        self._buf_table,
                        self._vel,
                        np.int32(op.prev),
                        np.int32(op.cur),
                        np.int32(op.out_prev),
                        np.int32(op.out_cur),
                        self._specials,
                        self._ctrl,
                        np.int32(op.offset),
                        np.int32(j),
                        self._status,
                        np.int32(seg),
                    ),
                )
        except BaseException:
            try:  # end the capture, but report why it failed, not that it was invalidated
                stream.end_capture()
            except Exception:
                pass
            raise
        graph = stream.end_capture()
        self.graph_captures += 1
        return self._graphs.put(key, graph)

    def _advance_resident(self, m: int, step0: int, consts: dict, ext: bool) -> int:
        """m steps in one launch; on divergence replay up to the diverging step."""
        shape = self._resident
        assert shape is not None
        rows, cols = self._shape[:2]
        free = [b for b in range(len(self._bufs)) if b not in (self._prev, self._cur)]
        a, b = (free[0], free[1]), (free[2], free[3])
        cluster = isinstance(shape, cuda_loader.ClusterShape)
        try:
            self._launch_resident(m, step0, consts, ext)
        except self._cp.cuda.driver.CUDADriverError:
            if not cluster or shape.blocks <= cuda_loader.PORTABLE_CLUSTER:
                raise
            # The card cannot schedule the cluster (nothing ran): a portable shape.
            self._take_resident(
                cuda_plan.resident_shapes(
                    rows,
                    cols,
                    self._multiprocessors,
                    int(self._device.compute_capability),
                    cuda_loader.PORTABLE_CLUSTER,
                )
            )
            return self._advance_resident(m, step0, consts, ext)
        status = self._read_status()
        if int(status[2]):  # (only the tiles' grid barrier can time out)
            # A block never reached the barrier (the card is shared?): the input is
            # intact, so take the multi-launch path from here on.
            self._resident = None
            self._steps_per_pass = self._graph_depth
            done = 0  # all m steps (fewer only on divergence), a graph at a time
            while done < m:
                chunk = graph_steps(m - done)
                completed = self._advance_graph(
                    chunk, step0 + done, consts, ext, self._steps_per_pass
                )
                done += completed
                if completed < chunk:
                    break
            return done
        if int(status[0]):
            bad = int(status[1])
            return self._advance_resident(bad, step0, consts, ext) if bad > 0 else 0
        # The cluster writes the first free pair; the tiles' last pass says which pair.
        last_pass = 0 if cluster else (m + shape.depth - 1) // shape.depth - 1
        self._prev, self._cur = a if last_pass % 2 == 0 else b
        return m

    def _launch_resident(self, m: int, step0: int, consts: dict, ext: bool) -> None:
        """One launch of the resident shape for m steps, from (prev, cur) into the free
        buffers: the cluster kernel writes the first free pair, the tiles ping-pong
        between the first and the second; after the launch that prepares it."""
        shape = self._resident
        assert shape is not None
        rows, cols = self._shape[:2]
        bufs = self._bufs
        free = [b for b in range(len(bufs)) if b not in (self._prev, self._cur)]
        perm = (self._prev, self._cur, free[0], free[1])
        self._set_control(step0, consts, perm, one_launch=True)
        inputs = (self._phys, bufs[self._prev], bufs[self._cur], bufs[free[0]], bufs[free[1]])
        if isinstance(shape, cuda_loader.ClusterShape):
            self._kernels[("resident", ext)](
                (shape.blocks, 1, 1),
                (shape.threads, 1, 1),
                (*inputs, self._specials, self._ctrl, np.int64(m), self._status),
            )
            return
        self._kernels[("resident", ext)](
            (-(-cols // shape.tx) * -(-rows // shape.ty), 1, 1),
            (shape.threads, 1, 1),
            (
                *inputs,
                bufs[free[2]],
                bufs[free[3]],
                self._specials,
                self._ctrl,
                np.int64(m),
                self._status,
                self._barrier,
            ),
        )

    # --- the extended step ----------------------------------------------------------------
    def _step_extended(
        self, n: int, first_step: int, gravity_enabled: bool, external_magnitude: float
    ) -> int:
        """n steps of extended_kernel, one launch each, the status read once a chunk."""
        key = (bool(gravity_enabled), float(external_magnitude))
        x = self._extended_struct(*key)
        ext = key[1] != 0.0
        done = 0
        with self._device, self._stream:
            while done < n:
                m = min(n - done, CHUNK_STEPS)
                completed = self._advance_extended(m, first_step + done, x, ext)
                done += completed
                if completed < m:
                    break
        return done

    def _advance_extended(self, m: int, step0: int, x: np.ndarray, ext: bool) -> int:
        """m launches; on divergence keep the state before the failed step (its launch
        wrote only buffers outside that state, later launches wrote nothing)."""
        bufs, broken = self._bufs, self._broken
        block = cuda_loader.EXTENDED_BLOCK
        grid = (-(-self._points // block), 1, 1)
        before = []  # (prev, cur, velocity mode, broken slot) before each launch
        prev, cur, vel, slot = self._prev, self._cur, self._velocity_mode, self._broken_slot
        self._status.fill(0)
        for j in range(m):
            before.append((prev, cur, vel, slot))
            out = 3 - prev - cur  # the third of the three buffers
            self._kernels[("extended", ext, vel)](
                grid,
                (block, 1, 1),
                (
                    x,
                    self._vel if vel else bufs[prev],
                    bufs[cur],
                    bufs[out],
                    broken[slot],
                    broken[slot ^ 1],
                    self._specials,
                    np.uint64(step0 + j),
                    np.int32(j),
                    self._status,
                ),
            )
            prev, cur, vel = cur, out, False
            if self._tear:
                slot ^= 1
        status = self._read_status()
        bad = int(status[0])
        if bad:
            if not 1 <= bad <= m:
                raise RuntimeError(f"CUDA status word names launch {bad - 1} of {m}")
            prev, cur, vel, slot = before[bad - 1]
        self._prev, self._cur, self._velocity_mode, self._broken_slot = prev, cur, vel, slot
        return bad - 1 if bad else m

    def _extended_struct(self, gravity: bool, external: float) -> np.ndarray:
        """The Extended struct of these controls (cached per gravity switch and scale)."""
        return self._ext_structs.get_or_make(
            (gravity, external),
            lambda: np.frombuffer(
                _core.extended_struct(self._cfg, gravity, external), dtype=EXTENDED_DTYPE
            ).copy(),
        )

    def _load_extended_kernels(self) -> dict:
        """The extended step's module: always compiled exact (EXTENDED_MODE)."""
        module = cuda_loader.load_module(
            cuda_loader.EXTENDED_MODE, self._device.id, cuda_loader.extended_kernel_names()
        )
        get = module.get_function
        kernels: dict[object, object] = {"velocity": get(cuda_loader.VELOCITY_KERNEL)}
        for ext in (False, True):
            for vel in (False, True):
                kernels[("extended", ext, vel)] = get(cuda_loader.extended_name(ext, vel))
        return kernels

    def _load_kernels(self) -> dict:
        module = cuda_loader.load_module(self._mode, self._device.id)
        get = module.get_function
        kernels: dict[object, object] = {
            "velocity": get(cuda_loader.VELOCITY_KERNEL),
            "control": get(cuda_loader.CONTROL_KERNEL),
        }
        for ext in (False, True):
            for vel in (False, True):
                kernels[("point", ext, vel)] = get(cuda_loader.point_name(ext, vel))
            for k, p in cuda_loader.FUSED_SHAPES:
                kernels[("fused", k, p, ext)] = get(cuda_loader.fused_name(k, p, ext))
        return kernels

    def _resident_kernels(self, shape: ResidentKind) -> dict | None:
        """A one-launch shape's two kernels (random force off, on); None where the card
        refuses the cluster size (more blocks than the portable size)."""
        module = cuda_loader.load_module(self._mode, self._device.id)
        names = [
            cuda_loader.cluster_name(shape, ext)
            if isinstance(shape, cuda_loader.ClusterShape)
            else cuda_loader.resident_name(shape, ext)
            for ext in (False, True)
        ]
        kernels = {
            ("resident", ext): module.get_function(n)
            for ext, n in zip((False, True), names, strict=True)
        }
        if (
            isinstance(shape, cuda_loader.ClusterShape)
            and shape.blocks > cuda_loader.PORTABLE_CLUSTER
        ):
            try:
                for k in kernels.values():
                    self._cp.cuda.driver.funcSetAttribute(
                        k.kernel.ptr, NON_PORTABLE_CLUSTER_ATTRIBUTE, 1
                    )
            except self._cp.cuda.driver.CUDADriverError:
                return None
        return kernels

    def _take_resident(self, candidates: list[ResidentKind]) -> None:
        """Runs small grids with the fastest of ``candidates`` on this card: where there
        are two (a cluster and tiles), both are timed once per device, grid and mode from
        the current state, in turns, for CHOICE_ROUNDS rounds of launches of about
        CHOICE_SECONDS (all of them give the same bits; which is faster differs between
        cards of one architecture)."""
        usable = dict((s, k) for s in candidates if (k := self._resident_kernels(s)) is not None)
        rows, cols = self._shape[:2]
        key = (self._device.id, self._device_name, rows, cols, self._mode, tuple(usable))
        times = _RESIDENT_TIMES.get(key, {})
        if len(usable) > 1 and not times:
            steps = 8  # the first round's length, then enough for CHOICE_SECONDS
            for _ in range(CHOICE_ROUNDS + 1):
                for shape, kernels in usable.items():
                    self._kernels.update(kernels)
                    self._resident = shape
                    try:
                        t = self._time_resident(steps) / steps
                    except self._cp.cuda.driver.CUDADriverError:
                        continue  # the card cannot schedule it
                    times[shape] = min(t, times.get(shape, t))
                if times:
                    steps = int(min(1024, max(8, CHOICE_SECONDS / min(times.values()))))
            _RESIDENT_TIMES[key] = times
        self.resident_times = dict(times)
        ranked = sorted(times, key=times.__getitem__) + list(usable)
        best = ranked[0] if ranked else None
        self._resident = best
        self._kernels.update(usable[best] if best is not None else {})
        self._steps_per_pass = best.depth if best is not None else self._graph_depth

    def _time_resident(self, m: int) -> float:
        """Seconds of one launch of m steps of the current resident shape from the
        current state (CUDA events), after a one-step warm-up; the state is left as it
        was."""
        cp = self._cp
        consts = self._constants(True, 0.0)
        start, end = cp.cuda.Event(), cp.cuda.Event()
        with self._device, self._stream:
            self._launch_resident(1, 0, consts, False)
            start.record(self._stream)
            self._launch_resident(m, 0, consts, False)
            end.record(self._stream)
            end.synchronize()
        return cp.cuda.get_elapsed_time(start, end) / 1e3  # ms

    def __repr__(self) -> str:
        path = {
            "extended": "extended step, one launch per step, exact",
            "resident": (
                f"resident, one cluster of {self._resident.blocks} blocks"
                if isinstance(self._resident, cuda_loader.ClusterShape)
                else f"resident, {self._steps_per_pass} steps per pass"
            ),
            "per-mass": "one thread per mass, one launch per step",
            "fused": f"graphs of {self._steps_per_pass}-step launches",
        }[self.kernel]
        return (
            f"CudaEngine({self._cfg.rows}x{self._cfg.cols}, mode={self._mode!r}, {path}, "
            f"device={self._device.id} {self._device_name})"
        )


def possible_broken_bits(rows: int, cols: int, shear: bool, bend: bool) -> np.ndarray:
    """uint8 (rows, cols): the bits of the springs each point owns (rust/extended.rs
    ``possible``: 1 right, 2 down, 4 down-right, 8 down-left, 16 two right, 32 two down)."""
    r = np.arange(rows)[:, None]
    c = np.arange(cols)[None, :]
    bits = np.where(c + 1 < cols, 1, 0) | np.where(r + 1 < rows, 2, 0)
    if shear:
        bits = bits | np.where((r + 1 < rows) & (c + 1 < cols), 4, 0)
        bits = bits | np.where((r + 1 < rows) & (c > 0), 8, 0)
    if bend:
        bits = bits | np.where(c + 2 < cols, 16, 0) | np.where(r + 2 < rows, 32, 0)
    return np.broadcast_to(bits, (rows, cols)).astype(np.uint8)


def _host_array(name: str, value, shape: tuple[int, ...], dtype) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != dtype or arr.shape != shape:
        raise StateError(
            f"{name} must be {np.dtype(dtype).name} of shape {shape}, got {arr.dtype} {arr.shape}"
        )
    return np.ascontiguousarray(arr)
