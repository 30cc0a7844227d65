"""DistributedSimulation: one grid stepped by many MPI ranks, bit-identical to one
``Simulation`` of the same config for every rank count, band cut, K and backend.

Every method is collective: each rank of the communicator calls it with the same
arguments, in the same order (SPMD, as with mpi4py and PETSc). Pins and user forces are
kept by the ranks whose windows hold the point; whole-grid arrays are gathered only
when asked for (``positions``, ``gather``, ``save``)."""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import grid, savefile, stability
from ..backends import check_backend
from ..config import PIN_MODES, Config, check_flag, check_int, check_real
from ..errors import BackendUnavailableError, ConfigError, SimulationDiverged, StateError
from ..simulation import (
    MAX_STEPS_PER_CALL,
    MAX_THREADS,
    _check_path,
    _check_point,
    _check_total_force,
    _DeferredSigint,
    _force_to_add,
    _pin_mask_array,
    _state_array,
)
from . import bands as cutting
from . import parts
from .ending import say_how_it_ended
from .exchange import Halo
from .window import Window

#: Steps between two in-memory checkpoints of a window, the point a chunk that reported a
#: divergence is replayed from (a copy of the state every this many steps: about 1% of
#: the stepping's time).
CHECKPOINT_STEPS = 256


def mpi():
    """mpi4py's MPI module, or a clear error saying how to get it."""
    try:
        from mpi4py import MPI
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise BackendUnavailableError(
            f"DistributedSimulation needs mpi4py and an MPI library ({exc}): "
            "pip install 'softbody[mpi]' and install Open MPI or MPICH "
            "(Debian: apt install openmpi-bin)"
        ) from None
    return MPI


class DistributedSimulation:
    """A mass-spring grid cut into bands of rows, one per rank of ``comm`` (default
    ``MPI.COMM_WORLD``), each stepped by the ``backend`` engine on its rank.

    ``bands`` gives the rows of each rank (default: as even as possible);
    ``steps_per_exchange`` is K, the steps between halo exchanges (default: chosen from
    the bands); neither changes a bit of the result. ``threads`` is each CPU rank's pool
    (default: the cores this rank may run on, shared with the other ranks of its node).
    Launch with ``mpirun -n N python -m mpi4py script.py``, so that an error on one rank
    ends the whole job rather than leaving the others waiting.
    """

    def __init__(
        self,
        config: Config | None = None,
        backend: str = "cpu",
        comm=None,
        threads: int | None = None,
        steps_per_exchange: int | None = None,
        bands: Sequence[int] | None = None,
    ) -> None:
        cfg = Config() if config is None else config
        if not isinstance(cfg, Config):
            raise ConfigError("config", cfg, "a softbody.Config")
        check_backend(backend)
        if threads is not None:
            check_int(
                "threads", threads, 1, MAX_THREADS, f"None or an integer in [1, {MAX_THREADS}]"
            )
        MPI = mpi()
        self._MPI = MPI
        self._comm = MPI.COMM_WORLD if comm is None else comm
        self._rank, size = self._comm.Get_rank(), self._comm.Get_size()
        self._config = cfg
        counts = cutting.band_rows(cfg.rows, size, bands)
        self._k = cutting.steps_per_exchange(cfg, counts, steps_per_exchange)
        self._bands = cutting.cut(cfg, counts, self._k)
        band = self._bands[self._rank]
        positions = grid.rest_positions(cfg, band.window_first, band.window_stop)
        pinned = grid.pin_mask(cfg.rows, cfg.cols, cfg.pin, band.window_first, band.window_stop)
        if backend != "cpu":
            _use_card_of_rank(self._comm, MPI)
        self._window = Window(
            cfg,
            band,
            backend,
            _threads(self._comm, MPI) if threads is None and backend == "cpu" else threads,
            positions,
            np.zeros_like(positions),
            pinned,
        )
        self._halo = Halo(
            self._comm, self._bands, self._rank, cfg.cols, cfg.tear_strain is not None
        )
        self._backend = backend
        self._step_count = 0
        self._gravity_enabled = cfg.gravity_enabled
        self._external_magnitude = cfg.external_magnitude
        #: Seconds this rank spent stepping its window and exchanging (with waiting for
        #: the others): the communication share of docs/performance.md.
        self.timings = {"step": 0.0, "exchange": 0.0}
        #: (window snapshot, step count): where a chunk that stopped early is replayed
        #: from; dropped by anything that changes what the steps compute.
        self._checkpoint: tuple | None = None
        say_how_it_ended(self)

    # --- what it is -------------------------------------------------------------------
    @property
    def config(self) -> Config:
        return self._config

    @property
    def backend(self) -> str:
        return self._window.engine.name

    @property
    def comm(self):
        return self._comm

    @property
    def rank(self) -> int:
        return self._rank

    @property
    def size(self) -> int:
        return len(self._bands)

    @property
    def band(self) -> cutting.Band:
        """This rank's rows and window."""
        return self._bands[self._rank]

    @property
    def bands(self) -> list[cutting.Band]:
        return list(self._bands)

    @property
    def steps_per_exchange(self) -> int:
        return self._k

    @property
    def threads(self) -> int | None:
        return self._window.engine.threads

    @property
    def shape(self) -> tuple[int, int]:
        return self._config.shape

    @property
    def step_count(self) -> int:
        return self._step_count

    @property
    def time(self) -> float:
        return self._step_count * self._config.dt

    @property
    def gravity_enabled(self) -> bool:
        return self._gravity_enabled

    @gravity_enabled.setter
    def gravity_enabled(self, value: bool) -> None:
        self._gravity_enabled = check_flag("gravity_enabled", value)
        self._checkpoint = None

    @property
    def external_magnitude(self) -> float:
        return self._external_magnitude

    @external_magnitude.setter
    def external_magnitude(self, value: float) -> None:
        self._external_magnitude = check_real("external_magnitude", value, 0.0, 1e9)
        self._checkpoint = None

    # --- whole-grid arrays, gathered -----------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """The whole grid's positions on every rank (a gather; see ``gather``)."""
        return self._whole("positions")

    @property
    def velocities(self) -> np.ndarray:
        return self._whole("velocities")

    @property
    def previous_positions(self) -> np.ndarray | None:
        return self.gather("previous_positions")

    @property
    def pinned(self) -> np.ndarray:
        return self._whole("pinned")

    @property
    def forces(self) -> np.ndarray:
        return self._whole("forces")

    @property
    def broken_springs(self) -> np.ndarray | None:
        return self.gather("broken_springs")

    def _whole(self, name: str) -> np.ndarray:
        whole = self.gather(name)
        assert whole is not None, f"{name} is always there"
        return whole

    def local(self, name: str) -> np.ndarray | None:
        """This rank's own rows of ``name`` (positions, velocities, previous_positions,
        pinned, forces, broken_springs): no communication."""
        w, owned = self._window, self.band.owned
        e = w.engine
        full: np.ndarray | None
        if name == "positions":
            full = e.positions()
        elif name == "velocities":
            full = e.velocities()
        elif name == "previous_positions":
            full = e.previous_positions()
        elif name == "pinned":
            full = w.pinned
        elif name == "forces":
            full = w.forces
        elif name == "broken_springs":
            full = e.broken_springs()
        else:
            raise ConfigError(
                "name",
                name,
                "positions, velocities, previous_positions, pinned, forces or broken_springs",
            )
        return None if full is None else np.ascontiguousarray(full[owned])

    def gather(self, name: str, root: int | None = None) -> np.ndarray | None:
        """The whole grid's ``name`` (see ``local``): on every rank, or on ``root`` only
        (None on the others)."""
        part = self.local(name)
        if part is None:
            return None
        wire = part.view(np.uint8) if part.dtype == np.bool_ else part
        per_row = int(np.prod(wire.shape[1:]))
        counts = [b.rows * per_row for b in self._bands]
        displs = np.concatenate([[0], np.cumsum(counts)[:-1]]).tolist()
        whole = None
        if root is None or self._rank == root:
            whole = np.empty((self._config.rows, *wire.shape[1:]), dtype=wire.dtype)
        spec = [whole, (counts, displs)] if whole is not None else None
        if root is None:
            self._comm.Allgatherv(wire, spec)
        else:
            self._comm.Gatherv(wire, spec, root=root)
        if whole is None:
            return None
        return whole.view(np.bool_) if part.dtype == np.bool_ else whole

    # --- changing it ------------------------------------------------------------------------
    def set_state(self, positions, velocities=None) -> None:
        """Replace positions (and velocities, default zero): whole-grid float32 arrays,
        the same on every rank."""
        pos = _state_array("positions", positions, self.shape)
        vel = (
            np.zeros_like(pos)
            if velocities is None
            else _state_array("velocities", velocities, self.shape)
        )
        rows = slice(self.band.window_first, self.band.window_stop)
        self._checkpoint = None
        self._window.engine.set_state(
            np.ascontiguousarray(pos[rows]), np.ascontiguousarray(vel[rows])
        )

    def set_pinned(self, pinned) -> None:
        """Replace the pin mask with a whole-grid bool (rows, cols) array."""
        mask = _pin_mask_array(pinned, self.shape)
        b = self.band
        self._checkpoint = None
        self._window.set_pinned(np.array(mask[b.window_first : b.window_stop], order="C"))

    def pin(self, row: int, col: int, pinned: bool = True) -> None:
        """Pin (or unpin) one point."""
        _check_point(self.shape, row, col)
        flag = check_flag("pinned", pinned)
        w = self._window
        self._checkpoint = None
        if w.holds(row):
            mask = w.pinned.copy()
            mask[w.local(row), col] = flag
            w.set_pinned(mask)

    def set_pin_mode(self, mode: str) -> None:
        """Pin by mode: 'corners', 'top' or 'none' (replaces the whole mask)."""
        if not isinstance(mode, str) or mode not in PIN_MODES:
            raise ConfigError("pin", mode, f"one of {', '.join(PIN_MODES)}")
        b = self.band
        self._checkpoint = None
        self._window.set_pinned(grid.pin_mask(*self.shape, mode, b.window_first, b.window_stop))

    def apply_force(self, row: int, col: int, fx: float, fy: float) -> None:
        """Add a force (N) on one point, kept by the ranks whose windows hold it."""
        _check_point(self.shape, row, col)
        add = _force_to_add(fx, fy)
        w = self._window
        owner = self._owner(row)
        now = w.forces[w.local(row), col].astype(np.float64) if self._rank == owner else None
        total = self._comm.bcast(None if now is None else now + add, root=owner)
        _check_total_force(total, fx, fy)
        self._set_force(row, col, np.asarray(total, dtype=np.float32))

    def clear_forces(self, row: int | None = None, col: int | None = None) -> None:
        """Remove the user force on one point, or on every point when none is named."""
        w = self._window
        self._checkpoint = None
        if row is None and col is None:
            w.set_forces(np.zeros_like(w.forces))
            return
        if row is None or col is None:
            raise ConfigError("row/col", (row, col), "both given, or neither")
        _check_point(self.shape, row, col)
        self._set_force(row, col, np.zeros(2, np.float32))

    def reset(self) -> None:
        """Back to the configured start: rest grid, no velocity, configured pins."""
        cfg, b, w = self._config, self.band, self._window
        self._checkpoint = None
        w.set_forces(np.zeros_like(w.forces))
        w.set_pinned(grid.pin_mask(cfg.rows, cfg.cols, cfg.pin, b.window_first, b.window_stop))
        positions = grid.rest_positions(cfg, b.window_first, b.window_stop)
        w.engine.set_state(positions, np.zeros_like(positions))
        if w.possible is not None:
            w.engine.set_broken_springs(np.zeros_like(w.possible))
        self._step_count = 0
        self._gravity_enabled = cfg.gravity_enabled
        self._external_magnitude = cfg.external_magnitude

    # --- running ----------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance n steps of dt on every rank.

        Ranks step K steps, then exchange halos. A window that stops early may have hit
        a real divergence, or one in its halo's rows that go wrong by design near a cut;
        the chunk is then replayed from the last checkpoint one step at a time with an
        exchange after each, when only rows the grid also has can diverge. A real one
        raises :class:`SimulationDiverged` on every rank, naming the same step, with the
        state kept from before it.
        """
        n = check_int("n", n, 0, MAX_STEPS_PER_CALL)
        gravity, external = self._gravity_enabled, self._external_magnitude
        w = self._window
        while n:
            if (
                self._checkpoint is None
                or self._step_count - self._checkpoint[1] >= CHECKPOINT_STEPS
            ):
                self._checkpoint = (w.snapshot(), self._step_count)
            m = min(self._k, n)
            if self._chunk(m, gravity, external):
                n -= m
                continue
            # Some window stopped early: back to the checkpoint, the same chunks again
            # (they passed), then this chunk one step at a time.
            snap, self._step_count, failed_at = *self._checkpoint, self._step_count
            w.restore(snap)
            while self._step_count < failed_at:
                ok = self._chunk(min(self._k, failed_at - self._step_count), gravity, external)
                assert ok, "a replayed chunk is the same computation as before"
            for _ in range(m):
                before = w.snapshot()
                if not self._chunk(1, gravity, external, undo=before):
                    self._checkpoint = (before, self._step_count)
                    raise SimulationDiverged(self._step_count, self._divergence_message())
            n -= m

    def _chunk(self, m: int, gravity: bool, external: float, undo=None) -> bool:
        """m steps on every window, then the halo exchange; False (nothing committed
        where ``undo`` is given, else this rank's steps kept) when any window stopped.
        A Ctrl-C waits for the chunk's end, when the step count matches the state."""
        with _DeferredSigint():
            return self._chunk_now(m, gravity, external, undo)

    def _chunk_now(self, m: int, gravity: bool, external: float, undo) -> bool:
        start = time.perf_counter()
        done = self._window.step(m, self._step_count, gravity, external)
        middle = time.perf_counter()
        every = self._comm.allreduce(done, op=self._MPI.MIN)
        if every == m:
            self._halo.exchange(self._window)
            self._step_count += m
        elif undo is not None and done:
            self._window.restore(undo)
        self.timings["step"] += middle - start
        self.timings["exchange"] += time.perf_counter() - middle
        return every == m

    # --- persistence ------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write the whole grid to one file in ``Simulation.save``'s format (gathered on
        rank 0, written atomically): ``Simulation.load`` and ``DistributedSimulation.load``
        on any number of ranks both read it."""
        _check_path(path)
        a = {name: self.gather(name, root=0) for name in parts.FIELDS}
        error = None
        if self._rank == 0:
            try:
                assert a["positions"] is not None and a["velocities"] is not None
                assert a["pinned"] is not None and a["forces"] is not None
                savefile.write_saved(
                    path,
                    savefile.Saved(
                        config=self._config,
                        positions=a["positions"],
                        velocities=a["velocities"],
                        pinned=a["pinned"],
                        forces=a["forces"],
                        step_count=self._step_count,
                        gravity_enabled=self._gravity_enabled,
                        external_magnitude=self._external_magnitude,
                        previous_positions=a["previous_positions"],
                        broken_springs=a["broken_springs"],
                    ),
                )
            except OSError as exc:
                error = str(exc)
        self._raise_any(OSError, error, "rank 0 could not save")

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        backend: str = "cpu",
        comm=None,
        threads: int | None = None,
        steps_per_exchange: int | None = None,
        bands: Sequence[int] | None = None,
    ) -> DistributedSimulation:
        """Restore a file written by ``save`` (or by ``Simulation.save``) on this
        communicator's ranks; rank 0 reads it and sends each rank its window."""
        MPI = mpi()
        comm = MPI.COMM_WORLD if comm is None else comm
        state, error = None, None
        if comm.Get_rank() == 0:
            try:
                state = savefile.read(path)
            except (OSError, StateError, ConfigError) as exc:
                error = (isinstance(exc, OSError), str(exc))
        error = comm.bcast(error, root=0)
        if error is not None:  # the same error on every rank
            raise (OSError if error[0] else StateError)(error[1])
        cfg: Config = comm.bcast(state.config if state else None, root=0)
        sim = cls(cfg, backend, comm, threads, steps_per_exchange, bands)
        sim._restore(state)
        return sim

    def _restore(self, state: savefile.Saved | None) -> None:
        """Rank 0 holds ``state``; every rank takes its window of it."""
        comm = self._comm
        self._checkpoint = None
        mine: dict[str, Any] | None = None
        for rank, other in enumerate(self._bands):
            rows = slice(other.window_first, other.window_stop)
            part: dict[str, Any] | None = None
            if self._rank == 0:
                assert state is not None
                part = {
                    name: None if getattr(state, name) is None else getattr(state, name)[rows]
                    for name in parts.FIELDS
                }
                part["scalars"] = (
                    state.step_count,
                    state.gravity_enabled,
                    state.external_magnitude,
                )
            if rank == 0:
                if self._rank == 0:
                    mine = part
            elif self._rank == 0:
                comm.send(part, dest=rank, tag=3)
            elif self._rank == rank:
                mine = comm.recv(source=0, tag=3)
        assert mine is not None
        self._take_window(mine, *mine["scalars"])

    def _take_window(
        self, mine: dict[str, Any], steps: int, gravity: bool, external: float
    ) -> None:
        """This rank's window of a saved state (its rows of every field)."""
        assert len(mine["positions"]) == self.band.window_rows
        w = self._window
        self._checkpoint = None
        if mine["previous_positions"] is None:
            w.engine.set_state(mine["positions"], mine["velocities"])
        else:
            w.engine.set_positions_pair(mine["previous_positions"], mine["positions"])
        w.set_pinned(np.ascontiguousarray(mine["pinned"]))
        w.set_forces(np.ascontiguousarray(mine["forces"], dtype=np.float32))
        if mine["broken_springs"] is not None:
            if w.possible is None:
                raise StateError("the save holds broken springs, its config no tearing")
            w.set_broken_springs(mine["broken_springs"])
        self._step_count = int(steps)
        self._gravity_enabled = bool(gravity)
        self._external_magnitude = float(external)

    # --- persistence in parts -----------------------------------------------------------------
    def save_parts(self, directory: str | os.PathLike) -> None:
        """Write the grid as one file per rank of its own rows, plus ``manifest.json``
        (``docs/distributed.md``): nothing is gathered, so any size saves. The previous
        save in ``directory`` stays loadable until this one is complete."""
        if not isinstance(directory, (str, os.PathLike)):
            raise ConfigError("directory", directory, "a folder path (str or os.PathLike)")
        folder = Path(directory)
        generation = None
        error = None
        if self._rank == 0:
            try:
                folder.mkdir(parents=True, exist_ok=True)
                generation = parts.next_generation(folder)
            except OSError as exc:
                error = str(exc)
        generation, error = self._comm.bcast((generation, error), root=0)
        if error is None:
            try:
                parts.write_part(
                    folder, generation, self._rank, {n: self.local(n) for n in parts.FIELDS}
                )
            except OSError as exc:
                error = f"rank {self._rank}: {exc}"
        self._raise_any(OSError, error, "could not save the parts; the previous save is whole")
        if self._rank == 0:
            try:
                parts.write_manifest(
                    folder,
                    {
                        "format": parts.PARTS_FORMAT,
                        "generation": generation,
                        "config": self._config.to_dict(),
                        "step_count": self._step_count,
                        "gravity_enabled": self._gravity_enabled,
                        "external_magnitude": self._external_magnitude,
                        "parts": [[b.first, b.stop] for b in self._bands],
                    },
                )
                parts.remove_other_generations(folder, generation)
            except OSError as exc:
                error = str(exc)
        self._raise_any(OSError, self._comm.bcast(error, root=0), "could not write the manifest")

    @classmethod
    def load_parts(
        cls,
        directory: str | os.PathLike,
        backend: str = "cpu",
        comm=None,
        threads: int | None = None,
        steps_per_exchange: int | None = None,
        bands: Sequence[int] | None = None,
    ) -> DistributedSimulation:
        """Restore a ``save_parts`` folder on this communicator's ranks, cut any way:
        each rank reads the parts its window overlaps."""
        MPI = mpi()
        comm = MPI.COMM_WORLD if comm is None else comm
        folder = Path(directory)
        found, error = None, None
        if comm.Get_rank() == 0:
            try:
                found = parts.read_manifest(folder)
            except (OSError, StateError, ConfigError, KeyError, TypeError) as exc:
                error = f"{folder}: {exc}"
        found, error = comm.bcast((found, error), root=0)
        if error is not None:
            raise StateError(error)
        manifest, cfg = found
        sim = cls(cfg, backend, comm, threads, steps_per_exchange, bands)
        mine, error = None, None
        try:
            mine = parts.read_rows(
                folder, manifest, cfg, sim.band.window_first, sim.band.window_stop
            )
        except (OSError, StateError, ValueError) as exc:
            error = f"rank {sim.rank}: {exc}"
        sim._raise_any(StateError, error, "could not load the parts")
        assert mine is not None
        sim._take_window(
            mine,
            manifest["step_count"],
            manifest["gravity_enabled"],
            manifest["external_magnitude"],
        )
        return sim

    def _raise_any(self, kind: type[Exception], error: str | None, what: str) -> None:
        """Raises on every rank when any rank had ``error`` (the first one named)."""
        errors = [e for e in self._comm.allgather(error) if e is not None]
        if errors:
            raise kind(f"{what}: {errors[0]}")

    # --- internals --------------------------------------------------------------------------
    def _owner(self, row: int) -> int:
        return next(b.rank for b in self._bands if b.first <= row < b.stop)

    def _set_force(self, row: int, col: int, value: np.ndarray) -> None:
        w = self._window
        self._checkpoint = None
        if w.holds(row):
            forces = w.forces.copy()
            forces[w.local(row), col] = value
            w.set_forces(forces)

    def _divergence_message(self) -> str:
        return (
            f"step {self._step_count} (counted from 0) produced a non-finite position or "
            f"velocity on the grid cut over {self.size} ranks; the state is kept as it was "
            f"after {self._step_count} steps. {stability.divergence_advice(self._config)}."
        )

    def __repr__(self) -> str:
        c, b = self._config, self.band
        return (
            f"DistributedSimulation({c.rows}x{c.cols}, backend={self.backend!r}, "
            f"rank {self._rank} of {self.size}: rows [{b.first}, {b.stop}), "
            f"steps_per_exchange={self._k}, step_count={self._step_count})"
        )


def _node_rank(comm, MPI) -> tuple[int, int]:
    """(this rank's number on its node, ranks on the node)."""
    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    try:
        return node.Get_rank(), node.Get_size()
    finally:
        node.Free()


def _use_card_of_rank(comm, MPI) -> None:
    """One card per rank of a node, round robin (ranks share cards where there are fewer
    cards than ranks); a missing CuPy is left to the backend's own clear error."""
    try:
        import cupy  # type: ignore[import-not-found]  # optional: the cuda extra
    except ImportError:
        return
    count = cupy.cuda.runtime.getDeviceCount()
    if count:
        cupy.cuda.Device(_node_rank(comm, MPI)[0] % count).use()


def _threads(comm, MPI) -> int:
    """This rank's share of the cores it may run on: all of them where mpirun bound it
    to some, else the node's cores over the ranks on the node."""
    on_node = _node_rank(comm, MPI)[1]
    allowed = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    total = os.cpu_count() or 1
    return max(1, min(allowed or 1, total // on_node))
