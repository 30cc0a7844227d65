"""The Simulation facade: the one API that the viewer, harness and users drive."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from . import grid
from .backends import check_backend, check_steps_per_pass, create_engine
from .config import PIN_MODES, Config
from .errors import ConfigError, SimulationDiverged, StateError

#: Format 2 adds the positions one step ago (when the state has them), so a loaded run
#: continues bit for bit; format 1 files (no previous positions) still load.
SAVE_FORMAT = 2
_FORMAT_1_KEYS = frozenset(
    {
        "format",
        "config",
        "positions",
        "velocities",
        "pinned",
        "forces",
        "step_count",
        "gravity_enabled",
        "external_magnitude",
    }
)
SAVE_KEYS = {1: (_FORMAT_1_KEYS,), 2: (_FORMAT_1_KEYS, _FORMAT_1_KEYS | {"previous_positions"})}
MAX_STEPS_PER_CALL = 1 << 40
MAX_THREADS = 4096
#: Largest force component accepted; float32 overflows a little above 3.4e38.
MAX_FORCE = 1e30


class Simulation:
    """A mass-spring grid on one backend.

    ``backend="cpu"`` runs the Rust engine on a thread pool of ``threads`` workers
    (``None``: one per core); ``backend="cuda"`` runs the CUDA engine, bit-identical to
    "cpu"; ``backend="cuda-fast"`` runs it with approximate maths (within a stated
    tolerance of a float64 reference).

    ``steps_per_pass`` is the engine's blocking depth: how many steps one pass over the
    grid's memory (CPU) or one kernel launch (CUDA) advances. ``None`` lets the engine
    choose; ``softbody.steps_per_pass_options(backend)`` lists the allowed values. It
    changes speed, never results.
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
        check_backend(backend)
        if threads is not None:
            _check_threads(threads)
        check_steps_per_pass(backend, steps_per_pass)
        self._config = cfg
        self._gravity_enabled = cfg.gravity_enabled
        self._external_magnitude = cfg.external_magnitude
        self._step_count = 0
        self._pinned = grid.pin_mask(cfg.rows, cfg.cols, cfg.pin)
        self._forces = np.zeros((cfg.rows, cfg.cols, 2), dtype=np.float32)
        positions = grid.rest_positions(cfg)
        velocities = np.zeros_like(positions)
        self._engine = create_engine(
            backend, cfg, threads, steps_per_pass, positions, velocities, self._pinned
        )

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
    def engine(self):
        """The backend engine itself (internal; its API may change between versions)."""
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
        return self._engine.device_positions

    @property
    def device_velocities(self):
        """The velocities on the engine's device: a fresh CuPy array on CUDA (computed
        there, no host round trip), a NumPy array on "cpu"."""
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
        return self._engine.positions()

    @property
    def velocities(self) -> np.ndarray:
        """float32 (rows, cols, 2) copy of the velocities, in m/s."""
        return self._engine.velocities()

    @property
    def pinned(self) -> np.ndarray:
        """bool (rows, cols) copy of the pin mask."""
        return self._pinned.copy()

    @property
    def previous_positions(self) -> np.ndarray | None:
        """float32 (rows, cols, 2) copy of the positions one step ago, or None right after
        a state was set with velocities (before its first step)."""
        return self._engine.previous_positions()

    @property
    def forces(self) -> np.ndarray:
        """float32 (rows, cols, 2) copy of the user-applied forces, in newtons."""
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
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError("gravity_enabled", value, "True or False")
        self._gravity_enabled = bool(value)

    @property
    def external_magnitude(self) -> float:
        return self._external_magnitude

    @external_magnitude.setter
    def external_magnitude(self, value: float) -> None:
        checked = self._config.replace(external_magnitude=value)
        self._external_magnitude = checked.external_magnitude

    def set_state(self, positions, velocities=None) -> None:
        """Replace positions (and velocities, default zero) with float32 arrays."""
        pos = self._state_array("positions", positions)
        vel = (
            np.zeros_like(pos)
            if velocities is None
            else self._state_array("velocities", velocities)
        )
        self._engine.set_state(pos, vel)

    def set_pinned(self, pinned) -> None:
        """Replace the pin mask with a bool (rows, cols) array."""
        mask = np.asarray(pinned)
        if mask.dtype != np.bool_ or mask.shape != self.shape:
            raise StateError(
                f"pinned must be a bool array of shape {self.shape}, got {mask.dtype} {mask.shape}"
            )
        self._pinned = np.ascontiguousarray(mask).copy()
        self._engine.set_pinned(self._pinned)

    def pin(self, row: int, col: int, pinned: bool = True) -> None:
        """Pin (or unpin) one point."""
        self._check_point(row, col)
        mask = self._pinned.copy()
        mask[row, col] = bool(pinned)
        self.set_pinned(mask)

    def set_pin_mode(self, mode: str) -> None:
        """Pin by mode: 'corners', 'top' or 'none' (replaces the whole mask)."""
        if mode not in PIN_MODES:
            raise ConfigError("pin", mode, f"one of {', '.join(PIN_MODES)}")
        self.set_pinned(grid.pin_mask(*self.shape, mode))

    def apply_force(self, row: int, col: int, fx: float, fy: float) -> None:
        """Add a force (N) on one point; it acts every step until cleared."""
        self._check_point(row, col)
        for name, value in (("fx", fx), ("fy", fy)):
            _check_finite(name, value)
        total = self._forces[row, col].astype(np.float64) + (float(fx), float(fy))
        if np.any(np.abs(total) > MAX_FORCE):
            raise ConfigError("fx/fy", (fx, fy), f"a total force per point within ±{MAX_FORCE:g} N")
        self._forces[row, col] = total.astype(np.float32)
        self._push_forces()

    def clear_forces(self, row: int | None = None, col: int | None = None) -> None:
        """Remove the user force on one point, or on every point when none is named."""
        if row is None and col is None:
            self._forces[:] = 0
        else:
            if row is None or col is None:
                raise ConfigError("row/col", (row, col), "both given, or neither")
            self._check_point(row, col)
            self._forces[row, col] = 0
        self._push_forces()

    def reset(self) -> None:
        """Back to the configured start: rest grid, no velocity, configured pins."""
        cfg = self._config
        self._step_count = 0
        self._gravity_enabled = cfg.gravity_enabled
        self._external_magnitude = cfg.external_magnitude
        self.clear_forces()
        self.set_pin_mode(cfg.pin)
        self.set_state(grid.rest_positions(cfg))

    # --- running ----------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance n steps of dt without returning to Python in between."""
        if (
            isinstance(n, bool)
            or not isinstance(n, (int, np.integer))
            or not 0 <= n <= MAX_STEPS_PER_CALL
        ):
            raise ConfigError("n", n, f"an integer in [0, {MAX_STEPS_PER_CALL}]")
        n = int(n)
        if n == 0:
            return
        done = self._engine.step(
            n, self._step_count, self._gravity_enabled, self._external_magnitude
        )
        self._step_count += done
        if done < n:
            raise SimulationDiverged(
                self._step_count,
                f"step {self._step_count} (counted from 0) produced a non-finite position; "
                f"the state is kept as it was after {self._step_count} steps. "
                "Lower dt or spring_coeff, or raise mass or damping_coeff.",
            )

    def to_backend(
        self, backend: str, threads: int | None = None, steps_per_pass: int | None = None
    ) -> Simulation:
        """A new Simulation on another backend carrying this exact state over."""
        other = Simulation(
            self._config, backend=backend, threads=threads, steps_per_pass=steps_per_pass
        )
        other._copy_state_from(self)
        return other

    # --- persistence ------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write the whole state to an .npz file (at exactly ``path``) that load() restores
        bit for bit."""
        previous = self.previous_positions
        extra = {} if previous is None else {"previous_positions": previous}
        with open(Path(path), "wb") as f:
            np.savez(
                f,
                **extra,
                format=np.int64(SAVE_FORMAT),
                config=np.array(json.dumps(self._config.to_dict())),
                positions=self.positions,
                velocities=self.velocities,
                pinned=self._pinned,
                forces=self._forces,
                step_count=np.int64(self._step_count),
                gravity_enabled=np.bool_(self._gravity_enabled),
                external_magnitude=np.float64(self._external_magnitude),
            )

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        backend: str = "cpu",
        threads: int | None = None,
        steps_per_pass: int | None = None,
    ) -> Simulation:
        """Restore a simulation written by save(), on any backend."""
        with np.load(Path(path), allow_pickle=False) as data:
            if "format" not in data.files or int(data["format"]) not in SAVE_KEYS:
                raise StateError(f"{path} is not a softbody save of format 1 or {SAVE_FORMAT}")
            expected = SAVE_KEYS[int(data["format"])]
            if set(data.files) not in expected:
                raise StateError(
                    f"{path} is not a softbody save: it holds {sorted(data.files)}, "
                    f"expected {' or '.join(str(sorted(k)) for k in expected)}"
                )
            fields = json.loads(str(data["config"]))
            if not isinstance(fields, dict) or set(fields) != set(Config.field_names()):
                raise StateError(f"{path}: its config does not have the fields of Config")
            step_count = int(data["step_count"])
            if not 0 <= step_count < 1 << 63:
                raise StateError(f"{path}: step_count={step_count} is not in [0, 2^63)")
            cfg = Config(**fields)
            sim = cls(cfg, backend=backend, threads=threads, steps_per_pass=steps_per_pass)
            sim._restore(
                positions=data["positions"],
                velocities=data["velocities"],
                pinned=data["pinned"],
                forces=data["forces"],
                step_count=step_count,
                gravity_enabled=bool(data["gravity_enabled"]),
                external_magnitude=float(data["external_magnitude"]),
                previous_positions=(
                    data["previous_positions"] if "previous_positions" in data.files else None
                ),
            )
        return sim

    # --- internals --------------------------------------------------------------
    def _copy_state_from(self, src: Simulation) -> None:
        self._restore(
            positions=src.positions,
            velocities=src.velocities,
            pinned=src._pinned,
            forces=src._forces,
            step_count=src._step_count,
            gravity_enabled=src._gravity_enabled,
            external_magnitude=src._external_magnitude,
            previous_positions=src.previous_positions,
        )

    def _restore(
        self,
        *,
        positions,
        velocities,
        pinned,
        forces,
        step_count,
        gravity_enabled,
        external_magnitude,
        previous_positions=None,
    ) -> None:
        if previous_positions is None:
            self.set_state(positions, velocities)
        else:
            self._engine.set_positions_pair(
                self._state_array("previous_positions", previous_positions),
                self._state_array("positions", positions),
            )
        self.set_pinned(pinned)
        self._forces = self._state_array("forces", forces).copy()
        self._push_forces()
        self._step_count = step_count
        self.gravity_enabled = gravity_enabled
        self.external_magnitude = external_magnitude

    def _push_forces(self) -> None:
        flat = self._forces.reshape(-1, 2)
        indices = np.flatnonzero(np.any(flat != 0, axis=1)).astype(np.int64)
        self._engine.set_forces(indices, np.ascontiguousarray(flat[indices]))

    def _state_array(self, name: str, value) -> np.ndarray:
        arr = np.asarray(value)
        want = (*self.shape, 2)
        if arr.dtype != np.float32:
            raise StateError(f"{name} must have dtype float32, got {arr.dtype}")
        if arr.shape != want:
            raise StateError(f"{name} must have shape {want}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise StateError(f"{name} must be finite everywhere")
        return np.ascontiguousarray(arr)

    def _check_point(self, row: int, col: int) -> None:
        rows, cols = self.shape
        for name, value, size in (("row", row, rows), ("col", col, cols)):
            ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
            if not ok or not 0 <= value < size:
                raise ConfigError(name, value, f"an integer in [0, {size - 1}]")

    def __repr__(self) -> str:
        c = self._config
        return (
            f"Simulation({c.rows}x{c.cols}, backend={self.backend!r}, threads={self.threads}, "
            f"steps_per_pass={self.steps_per_pass}, step_count={self._step_count})"
        )


def _check_threads(threads: object) -> None:
    ok = isinstance(threads, (int, np.integer)) and not isinstance(threads, bool)
    if not ok or not 1 <= threads <= MAX_THREADS:  # type: ignore[operator]
        raise ConfigError("threads", threads, f"None or an integer in [1, {MAX_THREADS}]")


def _check_finite(name: str, value: object) -> None:
    allowed = f"a finite number within ±{MAX_FORCE:g}"
    if isinstance(value, (bool, str, bytes)):
        raise ConfigError(name, value, allowed)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(name, value, allowed) from None
    if not np.isfinite(x) or abs(x) > MAX_FORCE:
        raise ConfigError(name, value, allowed)
