"""The Simulation facade: the one API that the viewer, harness and users drive.

Three guarantees hold here for every backend, so the engines need not know of them:

- **Threads.** Every call that reads or changes the engine holds the simulation's lock,
  so a call from another thread waits for a running ``step`` (or any other call) to end,
  and only for that one: the lock (``_core.FairLock``, native so that a Ctrl-C cannot
  leave it held by nobody) goes to a waiting thread before one that calls ``step`` back
  to back comes round again.
- **Failed calls change nothing.** A mutator checks its arguments first, then changes the
  engine, then the Python-side copy: an error at any point leaves both as they were.
- **Ctrl-C.** ``step(n)`` runs the engine in chunks of measured length (each about
  ``CHUNK_SECONDS``) and, in the main thread, notes a SIGINT instead of raising it in the
  middle of a chunk; between chunks, with ``step_count`` matching the state, it hands the
  signal to the previous handler (the default one raises ``KeyboardInterrupt``).
  Continuing afterwards gives the same bits as a run that was never interrupted.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import os
import threading
import time

import numpy as np

from . import grid, savefile, stability
from ._core import FairLock
from .backends import check_backend, check_steps_per_pass, create_engine
from .config import PIN_MODES, Config, check_flag, check_int, check_real
from .contract import MAX_FORCE
from .errors import ConfigError, OutOfMemoryError, SimulationDiverged, StateError

try:  # the C functions behind signal.signal/getsignal, without their enum conversion
    from _signal import SIGINT  # type: ignore[import-not-found]
    from _signal import getsignal as _get_handler
    from _signal import signal as _set_handler
except ImportError:  # pragma: no cover - other Python implementations
    from signal import SIGINT
    from signal import getsignal as _get_handler
    from signal import signal as _set_handler

SAVE_FORMAT = savefile.SAVE_FORMAT
MAX_STEPS_PER_CALL = 1 << 40
MAX_THREADS = 4096
#: Wall time one uninterruptible chunk of steps aims at; Ctrl-C is answered within about
#: this (or one step, when a single step takes longer).
CHUNK_SECONDS = 0.02
#: A chunk grows at most this much from one to the next (a noisy short timing is not
#: trusted to predict a long chunk).
CHUNK_GROWTH = 16

__all__ = ["Simulation"]


class _DeferredSigint:
    """Inside this block (main thread only), a SIGINT is noted instead of handled.

    ``deliver()`` hands a noted one to the handler that was installed before (the default
    one raises KeyboardInterrupt); leaving the block restores that handler and delivers.
    Where the previous handler is not a Python callable (SIG_IGN, SIG_DFL) nothing changes.
    Mutators use it so that neither an engine method written in Python (CUDA's) nor the
    commit of the Python-side copy after it is cut in the middle by KeyboardInterrupt.
    """

    __slots__ = ("previous", "pending")

    def __enter__(self) -> _DeferredSigint:
        self.pending: list = []
        self.previous = None
        if threading.current_thread() is threading.main_thread():
            previous = _get_handler(SIGINT)
            if callable(previous):
                self.previous = previous
                _set_handler(SIGINT, self._note)
        return self

    def _note(self, signum, frame) -> None:
        self.pending.append((signum, frame))

    def deliver(self) -> None:
        if self.pending:
            _hand_over(self.previous, self.pending)

    def __exit__(self, *exc_info) -> None:
        if self.previous is not None:
            _set_handler(SIGINT, self.previous)
            self.deliver()


def _hand_over(handler, pending: list) -> None:
    """Calls the previous SIGINT handler once for the signals noted (a burst is one)."""
    signum, frame = pending[-1]
    pending.clear()
    handler(signum, frame)


class Simulation:
    """A mass-spring grid on one backend.

    ``backend="cpu"`` runs the Rust engine on a thread pool of ``threads`` workers
    (``None``: one per core); ``backend="cuda"`` runs the CUDA engine, bit-identical to
    "cpu"; ``backend="cuda-fast"`` runs it with approximate maths (within a stated
    tolerance of a float64 reference).

    ``steps_per_pass`` is the engine's blocking depth: how many steps one pass over the
    grid's memory (CPU) or one kernel launch (CUDA) advances; on CUDA, 1 is the
    specification's design, each mass on its own thread. ``None`` lets the engine
    choose; ``softbody.steps_per_pass_options(backend)`` lists the allowed values. It
    changes speed, never results.

    A Simulation may be shared between threads: each call waits for the one running
    (a ``step`` of many steps included). ``step_count``, ``time``, ``gravity_enabled``
    and ``external_magnitude`` are read without waiting (the last committed values).
    Every invalid argument raises :class:`ConfigError` or :class:`StateError` before
    anything changes.
    """

    def __init__(
        self,
        config: Config | None = None,
        backend: str = "cpu",
        threads: int | None = None,
        steps_per_pass: int | None = None,
    ) -> None:
        cfg = Config() if config is None else config
        if not isinstance(cfg, Config):
            raise ConfigError("config", cfg, "a softbody.Config")
        _check_engine_options(backend, threads, steps_per_pass)
        self._lock = FairLock()  # a reader waits for the running call, not every later one
        self._config = cfg
        self._gravity_enabled = cfg.gravity_enabled
        self._external_magnitude = cfg.external_magnitude
        self._step_count = 0
        self._chunk = 1  # steps per uninterruptible chunk, adapted to measured time
        try:
            self._pinned = grid.pin_mask(cfg.rows, cfg.cols, cfg.pin)
            self._forces = np.zeros((cfg.rows, cfg.cols, 2), dtype=np.float32)
            positions = grid.rest_positions(cfg)
            velocities = np.zeros_like(positions)
            self._engine = create_engine(
                backend, cfg, threads, steps_per_pass, positions, velocities, self._pinned
            )
        except OutOfMemoryError:
            raise
        except MemoryError as exc:
            raise OutOfMemoryError(_bytes_asked(exc, cfg), f"a {cfg.rows}x{cfg.cols} grid") from exc

    # --- what it is -------------------------------------------------------------
    @property
    def config(self) -> Config:
        return self._config

    @property
    def backend(self) -> str:
        """The backend really running: "cpu", "cuda" or "cuda-fast"."""
        return self._engine.name

    @property
    def threads(self) -> int | None:
        """Worker threads of the CPU engine (None on CUDA: one thread per point)."""
        return self._engine.threads

    @property
    def steps_per_pass(self) -> int:
        """Steps each pass over memory (CPU) or kernel launch (CUDA) advances."""
        return self._engine.steps_per_pass

    @property
    def device_name(self) -> str:
        """The device the state lives on: the CPU's model name, or the GPU's name."""
        return self._engine.device_name

    @property
    def engine(self):
        """The backend engine itself (internal; its API may change between versions).

        It is not thread-safe: calls through it bypass the Simulation's lock."""
        return self._engine

    # --- device arrays (power users) --------------------------------------------
    @property
    def device_positions(self):
        """The positions where the engine keeps them, without a host copy.

        On "cuda"/"cuda-fast" a CuPy float32 (rows, cols, 2) view of the engine's
        current buffer: it has ``__cuda_array_interface__`` and ``__dlpack__``, so CuPy,
        PyTorch (``torch.from_dlpack``) or JAX can read it in place. It is valid until
        the next ``step`` or state change (the engine rotates its buffers); writing to
        it changes the simulation. On "cpu" it is a NumPy copy, like ``positions``.
        """
        with self._lock:
            return self._engine.device_positions

    @property
    def device_velocities(self):
        """The velocities on the engine's device: a fresh CuPy array on CUDA (computed
        there, no host round trip), a NumPy array on "cpu"."""
        with self._lock:
            return self._engine.device_velocities

    @property
    def stream(self):
        """The CuPy stream the CUDA engine queues its work on (None on "cpu").

        ``step`` returns once its steps are done, so nothing is pending between calls;
        work of your own on this stream is ordered after the simulation's.
        """
        return self._engine.stream

    @property
    def shape(self) -> tuple[int, int]:
        return self._config.shape

    # --- state ------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """float32 (rows, cols, 2) copy of the positions, in metres."""
        with self._lock:
            return self._engine.positions()

    @property
    def velocities(self) -> np.ndarray:
        """float32 (rows, cols, 2) copy of the velocities, in m/s."""
        with self._lock:
            return self._engine.velocities()

    @property
    def pinned(self) -> np.ndarray:
        """bool (rows, cols) copy of the pin mask."""
        with self._lock:
            return self._pinned.copy()

    @property
    def previous_positions(self) -> np.ndarray | None:
        """float32 (rows, cols, 2) copy of the positions one step ago, or None right after
        a state was set with velocities (before its first step)."""
        with self._lock:
            return self._engine.previous_positions()

    @property
    def broken_springs(self) -> np.ndarray | None:
        """uint8 (rows, cols) copy of which springs have torn, or None when the config
        lets none tear (``tear_strain=None``). Each point has one bit per spring it owns:
        1 right, 2 down, 4 down-right, 8 down-left, 16 two right, 32 two down."""
        with self._lock:
            return self._engine.broken_springs()

    @property
    def broken_spring_count(self) -> int:
        """How many springs have torn so far (0 when nothing can tear)."""
        bits = self.broken_springs
        return 0 if bits is None else int(np.unpackbits(bits).sum())

    @property
    def forces(self) -> np.ndarray:
        """float32 (rows, cols, 2) copy of the user-applied forces, in newtons."""
        with self._lock:
            return self._forces.copy()

    @property
    def step_count(self) -> int:
        return self._step_count

    @property
    def time(self) -> float:
        """Simulated seconds: step_count * dt."""
        return self._step_count * self._config.dt

    @property
    def gravity_enabled(self) -> bool:
        return self._gravity_enabled

    @gravity_enabled.setter
    def gravity_enabled(self, value: bool) -> None:
        flag = check_flag("gravity_enabled", value)
        with self._lock:
            self._gravity_enabled = flag

    @property
    def external_magnitude(self) -> float:
        return self._external_magnitude

    @external_magnitude.setter
    def external_magnitude(self, value: float) -> None:
        magnitude = check_real("external_magnitude", value, 0.0, 1e9)
        with self._lock:
            self._external_magnitude = magnitude

    def set_state(self, positions, velocities=None) -> None:
        """Replace positions (and velocities, default zero) with float32 arrays."""
        pos = _state_array("positions", positions, self.shape)
        vel = (
            np.zeros_like(pos)
            if velocities is None
            else _state_array("velocities", velocities, self.shape)
        )
        with self._lock, _DeferredSigint():
            self._engine.set_state(pos, vel)

    def set_pinned(self, pinned) -> None:
        """Replace the pin mask with a bool (rows, cols) array."""
        self._commit_pinned(_pin_mask_array(pinned, self.shape))

    def pin(self, row: int, col: int, pinned: bool = True) -> None:
        """Pin (or unpin) one point; ``pinned`` is True or False."""
        _check_point(self.shape, row, col)
        flag = check_flag("pinned", pinned)
        with self._lock:
            mask = self._pinned.copy()
            mask[row, col] = flag
            self._commit_pinned(mask)

    def set_pin_mode(self, mode: str) -> None:
        """Pin by mode: 'corners', 'top' or 'none' (replaces the whole mask)."""
        if not isinstance(mode, str) or mode not in PIN_MODES:
            raise ConfigError("pin", mode, f"one of {', '.join(PIN_MODES)}")
        self._commit_pinned(grid.pin_mask(*self.shape, mode))

    def apply_force(self, row: int, col: int, fx: float, fy: float) -> None:
        """Add a force (N) on one point; it acts every step until cleared."""
        _check_point(self.shape, row, col)
        add = _force_to_add(fx, fy)
        with self._lock:
            total = self._forces[row, col].astype(np.float64) + add
            _check_total_force(total, fx, fy)
            self._commit_force(row, col, total.astype(np.float32))

    def clear_forces(self, row: int | None = None, col: int | None = None) -> None:
        """Remove the user force on one point, or on every point when none is named."""
        if row is None and col is None:
            with self._lock, _DeferredSigint():
                self._push_forces(np.zeros(0, np.int64), np.zeros((0, 2), np.float32))
                self._forces = np.zeros_like(self._forces)
            return
        if row is None or col is None:
            raise ConfigError("row/col", (row, col), "both given, or neither")
        _check_point(self.shape, row, col)
        with self._lock:
            self._commit_force(row, col, np.zeros(2, np.float32))

    def reset(self) -> None:
        """Back to the configured start: rest grid, no velocity, configured pins."""
        cfg = self._config
        pinned = grid.pin_mask(cfg.rows, cfg.cols, cfg.pin)
        positions = grid.rest_positions(cfg)
        with self._lock, _DeferredSigint():
            self._push_forces(np.zeros(0, np.int64), np.zeros((0, 2), np.float32))
            self._forces = np.zeros_like(self._forces)
            self._engine.set_pinned(pinned)
            self._pinned = pinned
            self._engine.set_state(positions, np.zeros_like(positions))
            intact = self._engine.broken_springs()
            if intact is not None:  # every torn spring mended
                self._engine.set_broken_springs(np.zeros_like(intact))
            self._step_count = 0
            self._gravity_enabled = cfg.gravity_enabled
            self._external_magnitude = cfg.external_magnitude

    # --- running ----------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance n steps of dt.

        The engine runs whole chunks of steps without returning to Python; Ctrl-C is
        answered between chunks (within about ``CHUNK_SECONDS``) with KeyboardInterrupt,
        ``step_count`` and the state then being those of the last completed step.
        A non-finite position or velocity raises :class:`SimulationDiverged`, keeping the state
        from before the step that produced it.
        """
        if type(n) is not int or not 0 < n <= MAX_STEPS_PER_CALL:  # the common case first
            n = check_int("n", n, 0, MAX_STEPS_PER_CALL)
            if n == 0:
                return
        with self._lock:
            # Inlined _DeferredSigint: this is the viewer's per-frame call, kept lean.
            previous = None
            if threading.get_ident() == threading.main_thread().ident:
                previous = _get_handler(SIGINT)
                if callable(previous):
                    pending: list = []
                    _set_handler(SIGINT, lambda signum, frame: pending.append((signum, frame)))
                else:
                    previous = None
            try:
                gravity, external = self._gravity_enabled, self._external_magnitude
                while True:
                    m = n if n < self._chunk else self._chunk
                    start = time.perf_counter()
                    done = self._engine.step(m, self._step_count, gravity, external)
                    elapsed = time.perf_counter() - start
                    self._step_count += done
                    n -= done
                    if done < m:
                        raise SimulationDiverged(self._step_count, self._divergence_message())
                    if elapsed > CHUNK_SECONDS or m == self._chunk:
                        self._adapt_chunk(m, elapsed)
                    if not n:
                        break
                    if previous is not None and pending:  # between chunks: state committed
                        _hand_over(previous, pending)
            finally:
                if previous is not None:
                    _set_handler(SIGINT, previous)
                    if pending:
                        _hand_over(previous, pending)

    def show(self, **options):
        """A live notebook widget of this simulation (``softbody.show``; needs
        ``pip install 'softbody[notebook]'``)."""
        # By name, as softbody.show: the optional notebook part, loaded on first use.
        return importlib.import_module("softbody.notebook").show(self, **options)

    def to_backend(
        self, backend: str, threads: int | None = None, steps_per_pass: int | None = None
    ) -> Simulation:
        """A new Simulation on another backend carrying this exact state over."""
        other = Simulation(
            self._config, backend=backend, threads=threads, steps_per_pass=steps_per_pass
        )
        other._restore(self._snapshot())
        return other

    def with_config(self, config: Config) -> Simulation:
        """A new Simulation of ``config`` (the same grid) on this backend, threads and
        steps per pass, in this exact state: positions, the step before them, pins,
        forces, step count, gravity, random force and torn springs carry over bit for bit.
        How a running cloth changes a term (the viewer's keys). Raises a SoftbodyError,
        changing nothing, where the backend refuses ``config`` or torn springs could not
        be kept (``tear_strain=None``)."""
        if not isinstance(config, Config):
            raise ConfigError("config", config, "a softbody.Config")
        if config.shape != self.shape:
            raise StateError(f"with_config keeps the grid {self.shape}, not {config.shape}")
        state = self._snapshot()
        broken = state.broken_springs
        if config.tear_strain is None:
            if broken is not None and np.any(broken):
                raise StateError("torn springs cannot be kept with tear_strain=None")
            broken = None
        threads = self.threads if self.backend == "cpu" else None
        other = Simulation(config, backend=self.backend, threads=threads)
        other._restore(dataclasses.replace(state, config=config, broken_springs=broken))
        return other

    # --- persistence ------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write the whole state to an .npz file (at exactly ``path``) that load() restores
        bit for bit.

        The write is atomic: a temporary file beside ``path`` is written, flushed to disk
        and renamed over it, so a failure (full disk, file-size limit, Ctrl-C) leaves the
        previous file untouched and raises OSError saying so. The state saved is one
        between two calls, even while another thread steps.
        """
        _check_path(path)
        savefile.write_saved(path, self._snapshot())

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        backend: str = "cpu",
        threads: int | None = None,
        steps_per_pass: int | None = None,
    ) -> Simulation:
        """Restore a simulation written by save(), on any backend.

        The file is checked whole before anything large is allocated: bad content raises
        StateError (or ConfigError for a bad configuration value), I/O failures OSError.
        """
        _check_path(path)
        _check_engine_options(backend, threads, steps_per_pass)  # before reading the file
        state = savefile.read(path)
        sim = cls(state.config, backend=backend, threads=threads, steps_per_pass=steps_per_pass)
        sim._restore(state)
        return sim

    # --- internals --------------------------------------------------------------
    def _snapshot(self) -> savefile.Saved:
        with self._lock:
            return savefile.Saved(
                config=self._config,
                positions=self._engine.positions(),
                velocities=self._engine.velocities(),
                pinned=self._pinned.copy(),
                forces=self._forces.copy(),
                step_count=self._step_count,
                gravity_enabled=self._gravity_enabled,
                external_magnitude=self._external_magnitude,
                previous_positions=self._engine.previous_positions(),
                broken_springs=self._engine.broken_springs(),
            )

    def _restore(self, state: savefile.Saved) -> None:
        """Takes over a checked state (on a new Simulation of the same config)."""
        forces = _state_array("forces", state.forces, self.shape)
        if not np.all(np.abs(forces) <= MAX_FORCE):
            raise StateError(f"forces must be within ±{MAX_FORCE:g} N per component")
        if state.previous_positions is None:
            self.set_state(state.positions, state.velocities)
        else:
            prev = _state_array("previous_positions", state.previous_positions, self.shape)
            pos = _state_array("positions", state.positions, self.shape)
            with self._lock, _DeferredSigint():
                self._engine.set_positions_pair(prev, pos)
        self.set_pinned(state.pinned)
        with self._lock, _DeferredSigint():
            if state.broken_springs is not None:
                if self._config.tear_strain is None:
                    raise StateError("the save holds broken springs, its config no tearing")
                self._engine.set_broken_springs(np.ascontiguousarray(state.broken_springs))
            self._push_forces(*_force_lists(forces))
            self._forces = forces.copy()
            self._step_count = state.step_count
            self._gravity_enabled = check_flag("gravity_enabled", state.gravity_enabled)
            self._external_magnitude = check_real(
                "external_magnitude", state.external_magnitude, 0.0, 1e9
            )

    def _commit_pinned(self, mask: np.ndarray) -> None:
        """Engine first, then the Python-side copy: a refusal changes neither."""
        with self._lock, _DeferredSigint():
            self._engine.set_pinned(mask)
            self._pinned = mask

    def _commit_force(self, row: int, col: int, value: np.ndarray) -> None:
        """Sets one point's total force in the engine, then in the Python-side copy."""
        cols = self.shape[1]
        flat = self._forces.reshape(-1, 2)
        live = np.any(flat != 0, axis=1)
        k = row * cols + col
        live[k] = bool(np.any(value != 0))
        indices = np.flatnonzero(live).astype(np.int64)
        values = np.ascontiguousarray(flat[indices])
        if live[k]:
            values[np.searchsorted(indices, k)] = value
        with _DeferredSigint():
            self._push_forces(indices, values)
            self._forces[row, col] = value

    def _push_forces(self, indices: np.ndarray, values: np.ndarray) -> None:
        self._engine.set_forces(indices, values)

    def _adapt_chunk(self, m: int, elapsed: float) -> None:
        """Sizes the next chunk so that it takes about CHUNK_SECONDS: smaller after one
        that took longer, larger (at most CHUNK_GROWTH times) after a full one that was
        quicker."""
        if elapsed > CHUNK_SECONDS:
            chunk = max(1, int(m * CHUNK_SECONDS / elapsed))
        else:
            fit = m * CHUNK_SECONDS / elapsed if elapsed > 0 else math.inf
            chunk = int(min(m * CHUNK_GROWTH, max(m, fit)))
        # Whole passes, at least one: a chunk shorter than a pass would cut the engine's
        # temporal blocking short (at 2048^2 on one thread a step takes 20 ms, so 1-step
        # chunks ran 2.5x slower). Ctrl-C then waits at most one pass.
        k = self._engine.steps_per_pass
        self._chunk = max(k, chunk - chunk % k)

    def _divergence_message(self) -> str:
        return (
            f"step {self._step_count} (counted from 0) produced a non-finite position or velocity; "
            f"the state is kept as it was after {self._step_count} steps. "
            f"{stability.divergence_advice(self._config)}."
        )

    def __repr__(self) -> str:
        c = self._config
        return (
            f"Simulation({c.rows}x{c.cols}, backend={self.backend!r}, threads={self.threads}, "
            f"steps_per_pass={self.steps_per_pass}, step_count={self._step_count})"
        )


def _check_engine_options(backend: object, threads: object, steps_per_pass: object) -> None:
    check_backend(backend)
    if threads is not None:
        check_int("threads", threads, 1, MAX_THREADS, f"None or an integer in [1, {MAX_THREADS}]")
    check_steps_per_pass(str(backend), steps_per_pass)  # check_backend took a str


def _check_path(path: object) -> None:
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError("path", path, "a file path (str or os.PathLike)")


def _as_array(name: str, value) -> np.ndarray:
    """``np.asarray(value)``, or a StateError naming the array (a ragged list, say)."""
    try:
        return np.asarray(value)
    except (ValueError, TypeError) as exc:
        raise StateError(f"{name} is not an array: {exc}") from None


def _state_array(name: str, value, shape: tuple[int, int]) -> np.ndarray:
    """A checked float32 (rows, cols, 2) state array (C-contiguous), or a StateError."""
    arr = _as_array(name, value)
    want = (*shape, 2)
    if arr.dtype != np.float32:
        raise StateError(f"{name} must have dtype float32, got {arr.dtype}")
    if arr.shape != want:
        raise StateError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name} must be finite everywhere")
    return np.ascontiguousarray(arr)


def _pin_mask_array(value, shape: tuple[int, int]) -> np.ndarray:
    """A checked bool (rows, cols) pin mask, as a C-contiguous copy, or a StateError."""
    mask = _as_array("pinned", value)
    if mask.dtype != np.bool_ or mask.shape != shape:
        raise StateError(
            f"pinned must be a bool array of shape {shape}, got {mask.dtype} {mask.shape}"
        )
    return np.array(mask, order="C", copy=True)


def _check_point(shape: tuple[int, int], row: int, col: int) -> None:
    rows, cols = shape
    check_int("row", row, 0, rows - 1)
    check_int("col", col, 0, cols - 1)


def _force_to_add(fx: float, fy: float) -> tuple[float, float]:
    """apply_force's arguments, checked."""
    allowed = f"a finite number within ±{MAX_FORCE:g}"
    return (
        check_real("fx", fx, -MAX_FORCE, MAX_FORCE, allowed),
        check_real("fy", fy, -MAX_FORCE, MAX_FORCE, allowed),
    )


def _check_total_force(total: np.ndarray, fx: float, fy: float) -> None:
    """A point's force after apply_force stays within the bound, or a ConfigError."""
    if np.any(np.abs(total) > MAX_FORCE):
        raise ConfigError("fx/fy", (fx, fy), f"a total force per point within ±{MAX_FORCE:g} N")


def _force_lists(forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The engine's form of a force array: the points with a force, and their forces."""
    flat = forces.reshape(-1, 2)
    indices = np.flatnonzero(np.any(flat != 0, axis=1)).astype(np.int64)
    return indices, np.ascontiguousarray(flat[indices])


def _bytes_asked(exc: MemoryError, cfg: Config) -> int:
    """The size a refused allocation asked for (NumPy says so; else the grid's state)."""
    shape, dtype = getattr(exc, "shape", None), getattr(exc, "dtype", None)
    if shape is not None and dtype is not None:
        return math.prod(shape) * np.dtype(dtype).itemsize
    return cfg.points * 2 * 4
