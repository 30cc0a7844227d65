"""The CUDA backend: cuda/softbody.cu run through CuPy, the state kept on the GPU.

``CudaEngine`` keeps the grid in device memory between calls: position buffers that
rotate (``prev``, ``cur`` are read, a free one is written), an explicit velocity buffer
for the first step after ``set_state`` ("velocity mode"), a one-byte-per-point mask of
special points and a short sorted list of them (pinned or pushed). ``step(n)`` queues
the n steps as CUDA graphs of kernel launches (at most ``CHUNK_STEPS`` steps a graph),
captured once and replayed, so there is no Python round trip per step; the host
synchronises once per graph to read a small status word (divergence). Positions and
velocities are copied to the host only when read.

Two arithmetic modes (``mode``):

* ``"parity"`` (default): IEEE float32 without fused multiply-add, the exact
  expression order of docs/step-contract.md: bit-identical to the CPU engine.
* ``"fast"``: FMA and approximate maths, within a stated tolerance of a float64
  reference (tests/test_cuda_parity.py).

and a launch shape (``steps_per_pass``): 1 runs one thread per point, one step per
launch, the special points recomputed by a small fix-up kernel; K > 1 advances each
tile of the grid K steps per launch in shared memory (a halo of K points around each
tile), which moves a K-th of the bytes per step. Both shapes give the same bits in
parity mode. Choose them with the constructor's keywords or, on a running
simulation, ``sim.engine.configure(mode="fast", steps_per_pass=4)``.

Power users can reach the device arrays without a copy: ``device_positions`` (the
current positions, a CuPy view valid until the next step or state change) and
``device_velocities`` (a fresh CuPy array).
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..errors import ConfigError, StateError
from . import cuda_loader

INSTALL_HINT = "pip install 'softbody[cuda]'"
#: Most steps one captured graph holds; the host reads the status word once per graph.
CHUNK_STEPS = 1024
#: Captured graphs kept per engine (least recently used dropped first).
GRAPH_CACHE_SIZE = 24
#: Default steps per launch for each mode.
DEFAULT_STEPS_PER_PASS = {"parity": 1, "fast": 4}
#: Status words: [0] = op+1 of the op that diverged (0: none), [1 + t] = inner step t.
STATUS_WORDS = 1 + max(cuda_loader.FUSED_TILES)

_STEP_BLOCK = (32, 8, 1)  # softbody.cu STEP_BLOCK_X, STEP_BLOCK_Y
_FIXUP_BLOCK = 128  # softbody.cu FIXUP_BLOCK
_VELOCITY_BLOCK = 256  # softbody.cu VELOCITY_BLOCK
_PINNED, _FORCED = np.uint8(1), np.uint8(2)  # softbody.cu SPECIAL_PINNED, SPECIAL_FORCED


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
            f"wheel matches its CUDA version ({INSTALL_HINT} installs cupy-cuda12x)"
        )
    if count == 0:
        return "no CUDA device found; the CUDA backend needs an NVIDIA GPU"
    try:
        cupy.cuda.nvrtc.getVersion()
    except Exception as exc:
        return f"NVRTC (CUDA's run-time compiler) did not load ({exc}); reinstall CuPy"
    return None


# --- the plan of a batch of steps (pure Python, no GPU) ---------------------------------
@dataclass(frozen=True)
class Op:
    """One launch group: a step ("step", "vstep" reading the velocity buffer) or K fused."""

    kind: str
    steps: int
    offset: int  # steps before this op within its batch
    prev: int  # input buffers
    cur: int
    out: tuple[int, ...]  # (next,) for a step, (out_prev, out_cur) for fused


@functools.lru_cache(maxsize=64)
def plan_ops(
    n: int, velocity_first: bool, pair: tuple[int, int], steps_per_pass: int, buffers: int
) -> tuple[tuple[Op, ...], tuple[int, int]]:
    """The ops of n steps from buffers ``pair`` = (prev, cur); returns them and the end pair.

    A step writes the lowest-numbered free buffer; a fused op writes the two lowest free
    ones. The same inputs always give the same plan, so captured graphs can be reused.
    """
    ops: list[Op] = []
    prev, cur = pair
    done = 0
    if velocity_first and n > 0:
        nxt = min(set(range(buffers)) - {prev, cur})
        ops.append(Op("vstep", 1, 0, prev, cur, (nxt,)))
        prev, cur, done = cur, nxt, 1
    k = steps_per_pass
    while done < n:
        free = sorted(set(range(buffers)) - {prev, cur})
        if k > 1 and n - done >= k:
            ops.append(Op("fused", k, done, prev, cur, (free[0], free[1])))
            prev, cur = free[0], free[1]
            done += k
        else:
            ops.append(Op("step", 1, done, prev, cur, (free[0],)))
            prev, cur = cur, free[0]
            done += 1
    return tuple(ops), (prev, cur)


def first_divergence(ops: tuple[Op, ...], status: np.ndarray) -> tuple[int, int] | None:
    """(op index, inner step) of the first non-finite step named by ``status``, or None."""
    if int(status[0]) == 0:
        return None
    j = int(status[0]) - 1
    if not 0 <= j < len(ops):
        raise RuntimeError(f"CUDA status word names op {j} of {len(ops)}")
    flags = status[1 : 1 + ops[j].steps]
    hits = np.flatnonzero(flags)
    return j, int(hits[0]) if hits.size else 0


# --- the engine -------------------------------------------------------------------------------
class CudaEngine:
    """The grid on one CUDA device. See the module docstring for modes and shapes."""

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

        self._cp = cupy
        self._cfg = cfg
        self._shape = (cfg.rows, cfg.cols, 2)
        self._points = cfg.rows * cfg.cols
        self._device = cupy.cuda.Device(cupy.cuda.runtime.getDevice() if device is None else device)
        self._mode = "parity"
        self._steps_per_pass = 1
        self._kernels: dict[str, object] = {}
        self._graphs: OrderedDict[tuple, object] = OrderedDict()
        self.graph_captures = 0  # how many graphs this engine has captured (for benchmarks)
        self._phys = _phys_args(cfg)
        with self._device:
            self._stream = cupy.cuda.Stream(non_blocking=True)
            with self._stream:
                self._bufs = [cupy.empty(self._shape, dtype=cupy.float32) for _ in range(3)]
                self._vel = cupy.zeros(self._shape, dtype=cupy.float32)
                self._mask = cupy.zeros((cfg.rows, cfg.cols), dtype=cupy.uint8)
                self._ctrl = cupy.zeros(2, dtype=cupy.uint64)
                self._status = cupy.zeros(STATUS_WORDS, dtype=cupy.int32)
                self._status_host = cupy.cuda.alloc_pinned_memory(STATUS_WORDS * 4)
        self._prev, self._cur = 0, 1
        self._velocity_mode = True
        self._pinned = np.zeros(self._points, dtype=bool)
        self._force_index = np.zeros(0, dtype=np.int64)
        self._force_value = np.zeros((0, 2), dtype=np.float32)
        self._spec_index_host = np.zeros(0, dtype=np.int64)
        self._spec = (None, None, None, 0)  # device (index, force, flags, count)
        # The special-point buffers keep their addresses until they must grow, so a
        # captured graph stays valid while only the forces' values (the mouse grab) or
        # the list's contents change; the version counts reallocations.
        self._spec_capacity = 0
        self._spec_version = 0
        self.configure(mode=mode, steps_per_pass=steps_per_pass)
        self.set_state(positions, velocities)
        self.set_pinned(pinned)

    # --- what it is -------------------------------------------------------------------
    @property
    def threads(self) -> None:
        """None: a GPU runs one thread per point, not a pool."""
        return None

    @property
    def name(self) -> str:
        """The backend this engine is: "cuda" (parity mode) or "cuda-fast"."""
        return "cuda-fast" if self._mode == "fast" else "cuda"

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def steps_per_pass(self) -> int:
        return self._steps_per_pass

    @property
    def stream(self):
        """The CuPy stream every launch of this engine goes to (for event timing)."""
        return self._stream

    @property
    def device_name(self) -> str:
        props = self._cp.cuda.runtime.getDeviceProperties(self._device.id)
        name = props["name"]
        return name.decode() if isinstance(name, bytes) else str(name)

    def configure(self, *, mode: str | None = None, steps_per_pass: int | None = None) -> None:
        """Pick the arithmetic ("parity" or "fast") and the steps per launch (1 or fused K).

        ``steps_per_pass=None`` takes the mode's default (parity 1, fast 4). The state
        stays where it is; the kernels of a new mode are compiled (and cached) on first use.
        """
        mode = self._mode if mode is None else mode
        if mode not in cuda_loader.MODES:
            raise ConfigError("mode", mode, f"one of {', '.join(cuda_loader.MODES)}")
        if steps_per_pass is None:
            steps_per_pass = DEFAULT_STEPS_PER_PASS[mode]
        allowed = (1, *sorted(cuda_loader.FUSED_TILES))
        ok = isinstance(steps_per_pass, (int, np.integer)) and not isinstance(steps_per_pass, bool)
        if not ok or int(steps_per_pass) not in allowed:
            raise ConfigError("steps_per_pass", steps_per_pass, f"one of {allowed}")
        with self._device:
            self._kernels = self._load_kernels(mode)
            if int(steps_per_pass) > 1 and len(self._bufs) < 4:
                with self._stream:
                    self._bufs.append(self._cp.empty(self._shape, dtype=self._cp.float32))
        self._mode = mode
        self._steps_per_pass = int(steps_per_pass)

    # --- state --------------------------------------------------------------------------
    @property
    def device_positions(self):
        """The current positions on the GPU: CuPy float32 (rows, cols, 2), no copy.

        A view of an engine buffer: valid until the next step or state change; writing
        to it changes the simulation.
        """
        return self._bufs[self._cur]

    @property
    def device_velocities(self):
        """The velocities on the GPU, as a fresh CuPy float32 (rows, cols, 2) array."""
        cp = self._cp
        with self._device, self._stream:
            if self._velocity_mode:
                return self._vel.copy()
            out = cp.empty(self._shape, dtype=cp.float32)
            blocks = (self._points + _VELOCITY_BLOCK - 1) // _VELOCITY_BLOCK
            self._kernels["velocity"](
                (blocks, 1, 1),
                (_VELOCITY_BLOCK, 1, 1),
                (
                    self._bufs[self._prev],
                    self._bufs[self._cur],
                    out,
                    np.int32(self._points),
                    self._phys[6],
                ),
            )
            return out

    def positions(self) -> np.ndarray:
        with self._device:
            return self._bufs[self._cur].get(stream=self._stream)

    def velocities(self) -> np.ndarray:
        vel = self.device_velocities
        with self._device:
            return vel.get(stream=self._stream)

    def set_state(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        pos = _host_array("positions", positions, self._shape, np.float32)
        vel = _host_array("velocities", velocities, self._shape, np.float32)
        with self._device, self._stream:
            self._bufs[self._cur].set(pos, stream=self._stream)
            self._bufs[self._prev].set(pos, stream=self._stream)
            self._vel.set(vel, stream=self._stream)
            self._stream.synchronize()  # the host arrays may be freed after we return
        self._velocity_mode = True

    def set_pinned(self, pinned: np.ndarray) -> None:
        mask = _host_array("pinned", pinned, self._shape[:2], np.bool_)
        self._pinned = mask.ravel().copy()
        self._rebuild_specials()

    def set_forces(self, indices: np.ndarray, forces: np.ndarray) -> None:
        idx = np.asarray(indices)
        val = np.asarray(forces)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
            raise StateError(
                f"force indices must be a 1-D integer array, got {idx.dtype} {idx.shape}"
            )
        if val.dtype != np.float32 or val.shape != (idx.size, 2):
            raise StateError(
                f"forces must be float32 of shape ({idx.size}, 2), got {val.dtype} {val.shape}"
            )
        if idx.size and (idx.min() < 0 or idx.max() >= self._points):
            raise StateError(f"force indices must lie in [0, {self._points - 1}]")
        order = np.argsort(idx, kind="stable")
        idx, val = idx[order].astype(np.int64), val[order]
        uniq, start, count = np.unique(idx, return_index=True, return_counts=True)
        summed = val[start].copy()
        # A later entry for the same point adds to the earlier one, in float32 and in
        # the order given, as the CPU engine does.
        for g in np.flatnonzero(count > 1):
            for extra in val[start[g] + 1 : start[g] + count[g]]:
                summed[g] = summed[g] + extra
        self._force_index = uniq
        self._force_value = np.ascontiguousarray(summed)
        self._rebuild_specials()

    def _rebuild_specials(self) -> None:
        cp = self._cp
        pinned_idx = np.flatnonzero(self._pinned)
        idx = np.union1d(pinned_idx, self._force_index).astype(np.int64)
        flags = np.zeros(idx.size, dtype=np.uint8)
        flags[np.isin(idx, pinned_idx, assume_unique=True)] |= _PINNED
        force = np.zeros((idx.size, 2), dtype=np.float32)
        where = np.searchsorted(idx, self._force_index)
        flags[where] |= _FORCED
        force[where] = self._force_value
        count = int(idx.size)
        with self._device, self._stream:
            if count > self._spec_capacity or self._spec[0] is None:
                capacity = max(1, count, 2 * self._spec_capacity)  # kernels need valid pointers
                self._spec = (
                    cp.zeros(capacity, dtype=cp.int32),
                    cp.zeros((capacity, 2), dtype=cp.float32),
                    cp.zeros(capacity, dtype=cp.uint8),
                    0,
                )
                self._spec_capacity = capacity
                self._spec_version += 1
                self._graphs.clear()  # they point at the old buffers
            d_idx, d_force, d_flags, _ = self._spec
            flat_mask = self._mask.reshape(-1)
            if self._spec_index_host.size:
                flat_mask[cp.asarray(self._spec_index_host)] = 0
            if count:
                d_idx[:count].set(idx.astype(np.int32), stream=self._stream)
                d_force[:count].set(force, stream=self._stream)
                d_flags[:count].set(flags, stream=self._stream)
                flat_mask[d_idx[:count]] = d_flags[:count]
            self._stream.synchronize()  # the host arrays may be freed after we return
        self._spec_index_host = idx
        self._spec = (d_idx, d_force, d_flags, count)

    # --- running ------------------------------------------------------------------------
    def step(
        self, n: int, first_step: int, gravity_enabled: bool, external_magnitude: float
    ) -> int:
        """Run up to n steps; return how many completed before the first non-finite one.

        The state is left as it was after the completed steps (the diverging step is not
        committed), exactly as on the CPU.
        """
        ext = np.float32(external_magnitude)
        done = 0
        with self._device, self._stream:
            while done < n:
                m = min(n - done, CHUNK_STEPS)
                completed = self._advance(
                    m, first_step + done, bool(gravity_enabled), ext, self._steps_per_pass
                )
                done += completed
                if completed < m:
                    break
        return done

    def _advance(self, m: int, step0: int, gravity: bool, ext: np.float32, k: int) -> int:
        """One graph of m steps; on divergence restore the state and replay up to it."""
        plan = (m, self._velocity_mode, (self._prev, self._cur), k, len(self._bufs))
        ops, end = plan_ops(*plan)
        graph = self._graph(plan, ops, gravity, bool(ext != 0))
        cp = self._cp
        self._kernels["control"](
            (1, 1, 1),
            (1, 1, 1),
            (self._ctrl, np.uint64(step0), np.uint32(ext.view(np.uint32))),
        )
        cp.cuda.runtime.memsetAsync(self._status.data.ptr, 0, self._status.nbytes, self._stream.ptr)
        graph.launch(stream=self._stream)
        status = np.frombuffer(self._status_host, dtype=np.int32, count=STATUS_WORDS)
        self._status.get(stream=self._stream, out=status)  # synchronises
        hit = first_divergence(ops, status)
        if hit is None:
            self._prev, self._cur = end
            self._velocity_mode = False
            return m
        j, t = hit
        op = ops[j]
        self._prev, self._cur = op.prev, op.cur
        self._velocity_mode = op.kind == "vstep"
        done = op.offset
        if t > 0:  # a fused op diverged inside: redo its first t steps one by one
            done += self._advance(t, step0 + done, gravity, ext, 1)
        return done

    def _graph(self, plan: tuple, ops: tuple[Op, ...], gravity: bool, external: bool):
        """The captured graph of a plan (cached: a plan's key determines its launches)."""
        spec_idx, spec_force, spec_flags, count = self._spec
        key = (self._mode, plan, gravity, external, self._spec_version, count)
        graph = self._graphs.get(key)
        if graph is not None:
            self._graphs.move_to_end(key)
            return graph
        kern = self._kernels
        bufs = self._bufs
        rows, cols = self._shape[:2]
        step_grid = (-(-cols // _STEP_BLOCK[0]), -(-rows // _STEP_BLOCK[1]), 1)
        fix_grid = (max(1, -(-count // _FIXUP_BLOCK)), 1, 1)
        tail = (self._ctrl,)
        stream = self._stream
        stream.begin_capture()
        try:
            for j, op in enumerate(ops):
                ctl = (*tail, np.int32(op.offset), np.int32(j), self._status)
                if op.kind in ("step", "vstep"):
                    vel = op.kind == "vstep"
                    io = (bufs[op.prev], bufs[op.cur], self._vel, bufs[op.out[0]])
                    kern[("step", vel, gravity, external)](
                        step_grid, _STEP_BLOCK, (*io, self._mask, *self._phys, *ctl)
                    )
                    if count:
                        kern[("fixup", vel, gravity, external)](
                            fix_grid,
                            (_FIXUP_BLOCK, 1, 1),
                            (
                                *io,
                                spec_idx,
                                spec_force,
                                spec_flags,
                                np.int32(count),
                                *self._phys,
                                *ctl,
                            ),
                        )
                else:
                    tx, ty, nt = cuda_loader.FUSED_TILES[op.steps]
                    grid = (-(-cols // tx), -(-rows // ty), 1)
                    kern[("fused", op.steps, gravity, external)](
                        grid,
                        (nt, 1, 1),
                        (
                            bufs[op.prev],
                            bufs[op.cur],
                            bufs[op.out[0]],
                            bufs[op.out[1]],
                            self._mask,
                            spec_idx,
                            spec_force,
                            np.int32(count),
                            *self._phys,
                            *ctl,
                        ),
                    )
        finally:
            graph = stream.end_capture()
        self.graph_captures += 1
        self._graphs[key] = graph
        while len(self._graphs) > GRAPH_CACHE_SIZE:
            self._graphs.popitem(last=False)
        return graph

    def _load_kernels(self, mode: str) -> dict:
        module = cuda_loader.load_module(mode, self._device.id)
        get = module.get_function
        kernels: dict[object, object] = {
            "velocity": get(cuda_loader.VELOCITY_KERNEL),
            "control": get(cuda_loader.CONTROL_KERNEL),
        }
        for v in (False, True):
            for g in (False, True):
                for e in (False, True):
                    kernels[("step", v, g, e)] = get(cuda_loader.step_name(v, g, e))
                    kernels[("fixup", v, g, e)] = get(cuda_loader.fixup_name(v, g, e))
        for k, tile in cuda_loader.FUSED_TILES.items():
            for g in (False, True):
                for e in (False, True):
                    kernels[("fused", k, g, e)] = get(cuda_loader.fused_name(k, tile, g, e))
        for kernel in kernels.values():
            _ = kernel.kernel  # load now, not while a graph is being captured
        return kernels

    def __repr__(self) -> str:
        return (
            f"CudaEngine({self._cfg.rows}x{self._cfg.cols}, mode={self._mode!r}, "
            f"steps_per_pass={self._steps_per_pass}, device={self._device.id})"
        )


def _phys_args(cfg: Config) -> tuple:
    """The kernels' physical constants, typed for the launch (softbody.cu PHYS_PARAMS).

    Float32 values come from the float64 config exactly as the CPU engine rounds them;
    the derived ones follow docs/step-contract.md (float32, in its order).
    """
    f32 = np.float32
    k, rest, damp = f32(cfg.spring_coeff), f32(cfg.rest_length), f32(cfg.damping_coeff)
    mass, gravity, dt = f32(cfg.mass), f32(cfg.gravity), f32(cfg.dt)
    with np.errstate(over="ignore", under="ignore"):
        gravity_force = -(gravity * mass)
        half_dt2 = (f32(0.5) * dt) * dt
    # Fast mode's folded constants, from float64 and rounded once.
    h64 = 0.5 * cfg.dt * cfg.dt
    keep = f32(1.0 - cfg.damping_coeff * h64 / (cfg.mass * cfg.dt))
    gain = f32(h64 / cfg.mass)
    return (
        np.int32(cfg.rows),
        np.int32(cfg.cols),
        k,
        rest,
        -damp,
        mass,
        dt,
        f32(gravity_force),
        f32(half_dt2),
        f32(1.0 / cfg.dt),
        keep,
        gain,
        f32(cfg.spring_coeff * cfg.rest_length),
        np.uint64(cfg.seed),
    )


def _host_array(name: str, value, shape: tuple[int, ...], dtype) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != dtype or arr.shape != shape:
        raise StateError(
            f"{name} must be {np.dtype(dtype).name} of shape {shape}, got {arr.dtype} {arr.shape}"
        )
    return np.ascontiguousarray(arr)
