"""softbody.Ensemble: B cloths of one grid shape advanced together by one ``step(n)``.

Each member is bit-identical to a ``softbody.Simulation`` of its Config driven by the
same calls: the native ensemble (rust/ensemble.rs) steps one engine per member on one
thread pool, and a member's steps depend on its own state only. A member that diverges
is frozen at its last finite state; the others go on.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from . import ensemble_file, grid, savefile
from ._core import Ensemble as _CoreEnsemble
from ._core import FairLock
from .backends import check_backend
from .config import Config, check_flag, check_int, check_real
from .contract import MAX_FORCE
from .errors import BackendUnavailableError, ConfigError, StateError
from .simulation import MAX_STEPS_PER_CALL, MAX_THREADS, Simulation, _as_array, _force_lists

__all__ = ["Ensemble"]


class Ensemble:
    """B cloths of one (rows, cols), each with its own Config, stepped together.

    ``configs``: one ``softbody.Config`` per member, all of one grid shape; the values
    may differ otherwise (coefficients, mass, dt, gravity, random force, seed, pins).
    Configs with the terms beyond the specification (``cfg.has_extras``) are refused.
    ``backend``: "cpu" (the native ensemble: ``threads`` workers of one pool step the
    members, None: one per core), "cuda" (every member in one launch per step,
    bit-identical to "cpu") or "cuda-fast" (the same kernel with approximate maths).

    ``ens.step(n)`` advances every running member n steps in one native call (the GIL
    released). A member whose step would produce a non-finite position or velocity
    stops before it, no exception raised: ``ens.diverged`` maps it to that step and
    its ``step_counts`` entry stays there while the others go on. ``ens[b]`` is member
    b as a new ``Simulation`` in its exact state. Every bad argument raises a
    ``ConfigError`` or ``StateError`` naming the member and the field, changing nothing.
    Calls from several threads wait for each other.
    """

    def __init__(
        self, configs: Sequence[Config], backend: str = "cpu", threads: int | None = None
    ) -> None:
        cfgs = _check_configs(configs)
        check_backend(backend)
        if threads is not None:
            check_int(
                "threads", threads, 1, MAX_THREADS, f"None or an integer in [1, {MAX_THREADS}]"
            )
        self._lock = FairLock()
        self._configs = cfgs
        self._pinned = np.stack([grid.pin_mask(c.rows, c.cols, c.pin) for c in cfgs])
        self._forces = np.zeros((*self._pinned.shape, 2), np.float32)
        self._gravity = np.array([c.gravity_enabled for c in cfgs], np.bool_)
        self._external = np.array([c.external_magnitude for c in cfgs], np.float64)
        self._backend = backend
        self._core = _make_core(backend, cfgs, threads)
        for b, c in enumerate(cfgs):
            pos = grid.rest_positions(c)
            self._core.set_state(b, pos, np.zeros_like(pos))
            self._core.set_pinned(b, self._pinned[b])
            self._core.set_controls(b, 0, bool(self._gravity[b]), float(self._external[b]), None)

    # --- what it is ---------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._configs)

    @property
    def configs(self) -> tuple[Config, ...]:
        return self._configs

    @property
    def shape(self) -> tuple[int, int]:
        return self._configs[0].shape

    @property
    def backend(self) -> str:
        return self._backend

    @property
    def threads(self) -> int | None:
        """Workers of the CPU pool; None on a GPU."""
        return self._core.threads

    # --- state (arrays lead with the member) --------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """float32 (B, rows, cols, 2) copy of every member's positions, in metres."""
        with self._lock:
            return self._core.positions()

    @property
    def velocities(self) -> np.ndarray:
        """float32 (B, rows, cols, 2) copy of every member's velocities, in m/s."""
        with self._lock:
            return self._core.velocities()

    @property
    def pinned(self) -> np.ndarray:
        """bool (B, rows, cols) copy of the pin masks."""
        with self._lock:
            return self._pinned.copy()

    @property
    def forces(self) -> np.ndarray:
        """float32 (B, rows, cols, 2) copy of the user forces, in newtons."""
        with self._lock:
            return self._forces.copy()

    @property
    def gravity_enabled(self) -> np.ndarray:
        """bool (B,) copy of each member's gravity switch."""
        with self._lock:
            return self._gravity.copy()

    @property
    def external_magnitude(self) -> np.ndarray:
        """float64 (B,) copy of each member's random-force scale, N."""
        with self._lock:
            return self._external.copy()

    @property
    def step_counts(self) -> np.ndarray:
        """int64 (B,): steps each member has completed."""
        with self._lock:
            return self._core.step_counts().astype(np.int64)

    @property
    def diverged(self) -> dict[int, int]:
        """{member: step}: the members that diverged and the step (counted from 0) that
        would have produced a non-finite position or velocity; each stays frozen."""
        with self._lock:
            return dict(self._core.diverged())

    # --- changing members ---------------------------------------------------------
    def set_state(self, b: int, positions, velocities=None) -> None:
        """Replace member b's positions (and velocities, default zero), float32 arrays."""
        b = self._member(b)
        pos = self._grid_array(b, "positions", positions)
        vel = (
            np.zeros_like(pos)
            if velocities is None
            else self._grid_array(b, "velocities", velocities)
        )
        with self._lock:
            self._core.set_state(b, pos, vel)

    def set_pinned(self, mask) -> None:
        """Replace every pin mask with a bool (B, rows, cols) array."""
        arr = _as_array("pinned", mask)
        want = self._pinned.shape
        if arr.dtype != np.bool_ or arr.shape != want:
            raise StateError(
                f"pinned must be a bool array of shape {want}, got {arr.dtype} {arr.shape}"
            )
        arr = np.array(arr, order="C", copy=True)
        with self._lock:
            for b in range(len(self)):
                self._core.set_pinned(b, arr[b])
            self._pinned = arr

    def pin(self, b: int, row: int, col: int, pinned: bool = True) -> None:
        """Pin (or unpin) one point of member b."""
        b = self._member(b)
        self._check_point(b, row, col)
        flag = _named(b, check_flag, "pinned", pinned)
        with self._lock:
            mask = self._pinned[b].copy()
            mask[row, col] = flag
            self._core.set_pinned(b, mask)
            self._pinned[b] = mask

    def apply_force(self, b: int, row: int, col: int, fx: float, fy: float) -> None:
        """Add a force (N) on one point of member b; it acts every step until cleared."""
        b = self._member(b)
        self._check_point(b, row, col)
        allowed = f"a finite number within ±{MAX_FORCE:g}"
        add = (
            _named(b, check_real, "fx", fx, -MAX_FORCE, MAX_FORCE, allowed),
            _named(b, check_real, "fy", fy, -MAX_FORCE, MAX_FORCE, allowed),
        )
        with self._lock:
            total = self._forces[b, row, col].astype(np.float64) + add
            if np.any(np.abs(total) > MAX_FORCE):
                raise ConfigError(
                    f"members[{b}].fx/fy",
                    (fx, fy),
                    f"a total force per point within ±{MAX_FORCE:g} N",
                )
            forces = self._forces[b].copy()
            forces[row, col] = total.astype(np.float32)
            self._commit_forces(b, forces)

    def clear_forces(self, b: int | None = None) -> None:
        """Remove member b's user forces, or every member's when none is named."""
        members = range(len(self)) if b is None else [self._member(b)]
        with self._lock:
            for m in members:
                self._commit_forces(m, np.zeros_like(self._forces[m]))

    def set_gravity_enabled(self, b: int, enabled: bool) -> None:
        """Turn gravity on or off for member b (its G key)."""
        b = self._member(b)
        flag = _named(b, check_flag, "gravity_enabled", enabled)
        with self._lock:
            self._gravity[b] = flag
            self._push_controls(b)

    def set_external_magnitude(self, b: int, value: float) -> None:
        """Set member b's random-force scale (N)."""
        b = self._member(b)
        magnitude = _named(b, check_real, "external_magnitude", value, 0.0, 1e9)
        with self._lock:
            self._external[b] = magnitude
            self._push_controls(b)

    # --- running ------------------------------------------------------------------
    def step(self, n: int = 1) -> dict[int, int]:
        """Advance every member that has not diverged n steps (one native call, the GIL
        released, Ctrl-C answered between chunks); returns {member: step} for the
        members this call froze."""
        n = check_int("n", n, 0, MAX_STEPS_PER_CALL)
        with self._lock:
            return dict(self._core.step(n)) if n else {}

    def __getitem__(self, b: int) -> Simulation:
        """Member b as a new Simulation (default threads) in its exact state: positions,
        the step before them, pins, forces, step count, gravity and random force."""
        b = self._member(b)
        sim = Simulation(self._configs[b], backend=self._backend)
        sim._restore(self._saved(b))
        return sim

    def __repr__(self) -> str:
        rows, cols = self.shape
        where = f"threads={self.threads}" if self._backend == "cpu" else "one launch per step"
        return f"Ensemble({len(self)} x {rows}x{cols}, backend={self._backend!r}, {where})"

    # --- persistence --------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write every member's whole state to one .npz at ``path``, atomically."""
        if not isinstance(path, (str, os.PathLike)):
            raise ConfigError("path", path, "a file path (str or os.PathLike)")
        with self._lock:
            prev = [self._core.previous_positions(b) for b in range(len(self))]
            diverged = dict(self._core.diverged())
            arrays = {
                "positions": self._core.positions(),
                "previous_positions": np.stack(
                    [np.zeros_like(self._forces[0]) if p is None else p for p in prev]
                ),
                "has_previous": np.array([p is not None for p in prev]),
                "velocities": self._core.velocities(),
                "pinned": self._pinned.copy(),
                "forces": self._forces.copy(),
                "step_counts": self._core.step_counts().astype(np.int64),
                "gravity_enabled": self._gravity.copy(),
                "external_magnitude": self._external.copy(),
                "diverged": np.array([diverged.get(b, -1) for b in range(len(self))], np.int64),
            }
        ensemble_file.write(path, list(self._configs), arrays)

    @classmethod
    def load(
        cls, path: str | os.PathLike, threads: int | None = None, backend: str = "cpu"
    ) -> Ensemble:
        """Restore an ensemble written by save(); it continues bit for bit."""
        if not isinstance(path, (str, os.PathLike)):
            raise ConfigError("path", path, "a file path (str or os.PathLike)")
        saved = ensemble_file.read(path)
        a = saved.arrays
        ens = cls(saved.configs, backend=backend, threads=threads)
        ens.set_pinned(a["pinned"])
        for b in range(len(ens)):
            if a["has_previous"][b]:
                ens._core.set_positions_pair(b, a["previous_positions"][b], a["positions"][b])
            else:
                ens._core.set_state(b, a["positions"][b], a["velocities"][b])
            ens._commit_forces(b, a["forces"][b])
            ens._gravity[b] = bool(a["gravity_enabled"][b])
            ens._external[b] = float(a["external_magnitude"][b])
            div = int(a["diverged"][b])
            ens._core.set_controls(
                b,
                int(a["step_counts"][b]),
                bool(ens._gravity[b]),
                float(ens._external[b]),
                None if div < 0 else div,
            )
        return ens

    # --- internals ----------------------------------------------------------------
    def _saved(self, b: int) -> savefile.Saved:
        with self._lock:
            return savefile.Saved(
                config=self._configs[b],
                positions=self._core.positions()[b],
                velocities=self._core.velocities()[b],
                pinned=self._pinned[b].copy(),
                forces=self._forces[b].copy(),
                step_count=int(self._core.step_counts()[b]),
                gravity_enabled=bool(self._gravity[b]),
                external_magnitude=float(self._external[b]),
                previous_positions=self._core.previous_positions(b),
            )

    def _push_controls(self, b: int) -> None:
        diverged = dict(self._core.diverged()).get(b)
        count = int(self._core.step_counts()[b])
        self._core.set_controls(
            b, count, bool(self._gravity[b]), float(self._external[b]), diverged
        )

    def _commit_forces(self, b: int, forces: np.ndarray) -> None:
        """Member b's forces, engine first: a refusal changes neither copy."""
        self._core.set_forces(b, *_force_lists(forces))
        self._forces[b] = forces

    def _member(self, b: object) -> int:
        return check_int("member", b, 0, len(self) - 1)

    def _check_point(self, b: int, row: int, col: int) -> None:
        rows, cols = self.shape
        _named(b, check_int, "row", row, 0, rows - 1)
        _named(b, check_int, "col", col, 0, cols - 1)

    def _grid_array(self, b: int, name: str, value) -> np.ndarray:
        arr = _as_array(f"members[{b}].{name}", value)
        want = (*self.shape, 2)
        if arr.dtype != np.float32 or arr.shape != want or not np.all(np.isfinite(arr)):
            raise StateError(
                f"member {b}: {name} must be a finite float32 array of shape {want}, "
                f"got {arr.dtype} {arr.shape}"
            )
        return np.ascontiguousarray(arr)


def _make_core(backend: str, cfgs: tuple[Config, ...], threads: int | None):
    """The engine that steps the members: the native ensemble, or the CUDA one."""
    if backend == "cpu":
        return _CoreEnsemble(cfgs, threads)
    from .backends import cuda

    reason = cuda.unavailable_reason()
    if reason is not None:
        raise BackendUnavailableError(f"backend {backend!r} is not available: {reason}")
    from .backends.cuda_ensemble import CudaEnsemble

    return CudaEnsemble(cfgs, "fast" if backend == "cuda-fast" else "parity")


def _named(b: int, check, field: str, *args):
    """``check(field, *args)`` with a ConfigError naming member b's field."""
    try:
        return check(field, *args)
    except ConfigError as exc:
        raise ConfigError(f"members[{b}].{field}", exc.value, exc.allowed) from None


def _check_configs(configs: object) -> tuple[Config, ...]:
    if isinstance(configs, (str, bytes, Config)) or not isinstance(configs, Sequence):
        raise ConfigError("configs", configs, "a sequence of softbody.Config")
    cfgs = tuple(configs)
    if not cfgs:
        raise ConfigError("configs", configs, "a sequence of at least one softbody.Config")
    for b, c in enumerate(cfgs):
        if not isinstance(c, Config):
            raise ConfigError(f"configs[{b}]", c, "a softbody.Config")
        if c.shape != cfgs[0].shape:
            raise ConfigError(
                f"configs[{b}].rows*cols", c.shape, f"the grid of configs[0], {cfgs[0].shape}"
            )
        if c.has_extras:
            raise ConfigError(
                f"configs[{b}]",
                c,
                "a Config without the extended terms (an Ensemble runs the specification's step)",
            )
    return cfgs
