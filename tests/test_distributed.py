"""DistributedSimulation against one-process Simulations of the same config, bit for bit.

Run under MPI (tests/test_mpi_jobs.py starts ``mpirun -n 2`` and ``-n 3`` of this file);
every rank runs every test, and each rank also steps its own one-process reference.
Every check is agreed on by all ranks (``agree``), so a failure fails on every rank
together instead of leaving the others waiting in a collective call."""

from __future__ import annotations

import os

import numpy as np
import pytest
import softbody
from softbody.contract import MAX_FORCE
from softbody.distributed import DistributedSimulation
from softbody.distributed import simulation as dist_module

MPI = pytest.importorskip("mpi4py.MPI", reason="mpi4py is not installed (softbody[mpi])")
COMM = MPI.COMM_WORLD
pytestmark = pytest.mark.skipif(
    COMM.Get_size() < 2, reason="needs MPI ranks: run by tests/test_mpi_jobs.py under mpirun"
)
#: The ranks' backend (tests/host_emulation/run_parity.sh runs these on "cuda" too); the
#: references are CPU Simulations, or cuda-fast ones for cuda-fast (not bit-exact to cpu).
BACKEND = os.environ.get("SOFTBODY_DIST_BACKEND", "cpu")
THREADS = 1 if BACKEND == "cpu" else None


def dist_sim(cfg, **options) -> DistributedSimulation:
    return DistributedSimulation(cfg, backend=BACKEND, comm=COMM, threads=THREADS, **options)


def ref_sim(cfg) -> softbody.Simulation:
    backend = "cuda-fast" if BACKEND == "cuda-fast" else "cpu"
    return softbody.Simulation(cfg, backend=backend, threads=1 if backend == "cpu" else None)


def agree(ok: bool, what: str) -> None:
    """Asserts ``ok`` on every rank at once (the minimum over the ranks)."""
    assert COMM.allreduce(bool(ok), op=MPI.LAND), what


def same_bits(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def agree_same(dist: DistributedSimulation, ref: softbody.Simulation, when: str) -> None:
    for name in ("positions", "velocities", "previous_positions", "pinned", "forces"):
        agree(same_bits(getattr(dist, name), getattr(ref, name)), f"{name} differ {when}")
    agree(same_bits(dist.broken_springs, ref.broken_springs), f"torn springs differ {when}")
    agree(dist.step_count == ref.step_count, f"step counts differ {when}")


CONFIGS = {
    "specification": dict(),
    "random force": dict(external_magnitude=0.05, seed=2**63 + 11),
    "shear and bend": dict(shear_coeff=6.0, bend_coeff=2.0, external_magnitude=0.02),
    "tearing": dict(tear_strain=0.04, pin="top", external_magnitude=0.4, seed=3),
    "wind and obstacles": dict(
        wind_velocity=(1.5, 0.0), wind_drag=0.002, floor=-20.0, circles=((10.0, -12.0, 4.0),)
    ),
}


@pytest.mark.parametrize("k", [None, 1, 2, 5])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_bit_identical_to_one_process_after_a_call_sequence(name, k):
    cfg = softbody.Config(rows=41, cols=19, **CONFIGS[name])
    dist = dist_sim(cfg, steps_per_exchange=k)
    ref = ref_sim(cfg)
    agree_same(dist, ref, "at the start")
    calls = [
        lambda s: s.step(23),
        lambda s: s.apply_force(dist.bands[1].first, 4, 0.2, -0.3),  # on a band border
        lambda s: s.apply_force(dist.bands[-1].first - 1, 7, -0.1, 0.1),  # the row above a cut
        lambda s: s.step(17),
        lambda s: s.pin(dist.bands[1].first, 9),
        lambda s: setattr(s, "gravity_enabled", False),
        lambda s: s.step(9),
        lambda s: s.clear_forces(dist.bands[1].first, 4),
        lambda s: setattr(s, "external_magnitude", 0.03),
        lambda s: s.step(31),
        lambda s: s.set_pin_mode("top"),
        lambda s: s.step(1),
    ]
    for i, call in enumerate(calls):
        call(dist)
        call(ref)
        if i in (0, 3, 9, 11):
            agree_same(dist, ref, f"after call {i}")


@pytest.mark.parametrize("bands", [[1, 40], [30, 11], "uneven"])
def test_any_band_cut_gives_the_same_bits(bands):
    cfg = softbody.Config(rows=41, cols=13, external_magnitude=0.05)
    size = COMM.Get_size()
    if bands == "uneven":
        bands = [1] * (size - 1) + [41 - (size - 1)]
    elif len(bands) != size:
        bands = [bands[0]] + [1] * (size - 2) + [41 - bands[0] - (size - 2)]
    dist = dist_sim(cfg, bands=bands)
    ref = ref_sim(cfg)
    dist.step(40)
    ref.step(40)
    agree_same(dist, ref, f"with bands {bands}")


def test_a_state_set_with_velocities_continues_exactly():
    cfg = softbody.Config(rows=30, cols=11)
    rng = np.random.default_rng(5)
    ref = ref_sim(cfg)
    pos = (ref.positions + rng.normal(0, 0.05, ref.positions.shape)).astype(np.float32)
    vel = rng.normal(0, 0.3, pos.shape).astype(np.float32)
    dist = dist_sim(cfg, steps_per_exchange=3)
    dist.set_state(pos, vel)
    ref.set_state(pos, vel)
    agree_same(dist, ref, "after set_state")
    dist.step(13)
    ref.step(13)
    agree_same(dist, ref, "after stepping from velocities")
    dist.reset()
    ref.reset()
    dist.step(5)
    ref.step(5)
    agree_same(dist, ref, "after reset")


def test_divergence_is_named_at_the_same_step_on_every_rank():
    cfg = softbody.Config(rows=33, cols=9, spring_coeff=60.0, dt=0.025)
    ref = ref_sim(cfg)
    with pytest.raises(softbody.SimulationDiverged) as expected:
        ref.step(2000)
    dist = dist_sim(cfg, steps_per_exchange=4)
    with pytest.raises(softbody.SimulationDiverged) as got:
        dist.step(2000)
    agree(
        got.value.step == expected.value.step,
        f"diverged at {got.value.step}, not {expected.value.step}",
    )
    steps = COMM.allgather(got.value.step)
    agree(len(set(steps)) == 1, f"ranks disagree on the step: {steps}")
    agree_same(dist, ref, "after the divergence")


def test_a_window_that_stops_early_in_its_halo_is_replayed_not_reported(monkeypatch):
    """Rows near a cut go wrong by design within K steps; a stop there (made here by one
    rank's window reporting one step fewer once) must be replayed, not reported."""
    cfg = softbody.Config(rows=40, cols=10, external_magnitude=0.02)
    dist = dist_sim(cfg, steps_per_exchange=4)
    ref = ref_sim(cfg)
    real = dist._window.step
    calls = {"n": 0}

    def flaky(n, first, gravity, external):
        calls["n"] += 1
        if COMM.Get_rank() == 1 and calls["n"] == 7:
            return real(n - 1, first, gravity, external)  # as if a halo row diverged
        return real(n, first, gravity, external)

    monkeypatch.setattr(dist._window, "step", flaky)
    monkeypatch.setattr(dist_module, "CHECKPOINT_STEPS", 8)
    dist.step(50)
    ref.step(50)
    agree_same(dist, ref, "after a replayed chunk")


def test_save_loads_in_one_process_and_on_other_cuts(tmp_path_factory):
    cfg = softbody.Config(rows=29, cols=12, tear_strain=0.05, external_magnitude=0.3)
    root = COMM.bcast(str(tmp_path_factory.mktemp("save")) if COMM.Get_rank() == 0 else None)
    path = f"{root}/grid.npz"
    dist = dist_sim(cfg)
    dist.apply_force(10, 3, 0.5, 0.0)
    dist.step(37)
    dist.save(path)
    ref = softbody.Simulation.load(path)
    agree_same(dist, ref, "loaded in one process")
    again = DistributedSimulation.load(
        path,
        comm=COMM,
        threads=1,
        bands=[2] * (COMM.Get_size() - 1) + [29 - 2 * (COMM.Get_size() - 1)],
    )
    again.step(11)
    ref.step(11)
    agree_same(again, ref, "loaded on another cut and stepped")


def test_bad_arguments_name_the_field():
    cfg = softbody.Config(rows=4, cols=4)
    with pytest.raises(softbody.ConfigError, match="bands"):
        DistributedSimulation(cfg, comm=COMM, bands=[4] + [0] * (COMM.Get_size() - 1))
    with pytest.raises(softbody.ConfigError, match="steps_per_exchange"):
        DistributedSimulation(softbody.Config(rows=40, cols=4), comm=COMM, steps_per_exchange=99)
    with pytest.raises(softbody.ConfigError, match="rows"):
        DistributedSimulation(softbody.Config(rows=1, cols=4), comm=COMM)
    dist = DistributedSimulation(softbody.Config(rows=12, cols=4), comm=COMM, threads=1)
    with pytest.raises(softbody.ConfigError, match="row"):
        dist.apply_force(12, 0, 1.0, 0.0)
    with pytest.raises(softbody.ConfigError, match="fx/fy"):
        for _ in range(3):
            dist.apply_force(5, 1, 0.6 * MAX_FORCE, 0.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_call_sequences_stay_bit_identical(seed, tmp_path_factory):
    """Random calls (the same on every rank), checked after each: any call sequence."""
    rng = np.random.default_rng(seed)
    rows, cols = int(rng.integers(8, 40)), int(rng.integers(3, 20))
    extra = [dict(), dict(tear_strain=0.05, external_magnitude=0.3), dict(bend_coeff=1.0)][seed]
    cfg = softbody.Config(rows=rows, cols=cols, pin=("corners", "top", "none")[seed], **extra)
    size = COMM.Get_size()
    if rows < 2 * size:
        rows = 2 * size
        cfg = cfg.replace(rows=rows)
    dist = dist_sim(cfg, steps_per_exchange=int(rng.integers(1, 4)))
    ref = ref_sim(cfg)
    root = COMM.bcast(str(tmp_path_factory.mktemp("fuzz")) if COMM.Get_rank() == 0 else None)
    cuts = [b.first for b in dist.bands]
    for i in range(40):
        what = int(rng.integers(0, 8))
        near_cut = rng.random() < 0.5
        row = (
            int(rng.choice(cuts)) - int(rng.integers(0, 2))
            if near_cut
            else int(rng.integers(0, rows))
        )
        row, col = min(max(row, 0), rows - 1), int(rng.integers(0, cols))
        calls: list[tuple[str, tuple]] = []  # (method or attribute, arguments)
        if what <= 2:
            calls = [("step", (int(rng.integers(1, 30)),))]
        elif what == 3:
            calls = [
                ("apply_force", (row, col, float(rng.normal(0, 0.2)), float(rng.normal(0, 0.2))))
            ]
        elif what == 4:
            calls = [("pin", (row, col, bool(rng.random() < 0.7)))]
        elif what == 5:
            calls = [("clear_forces", () if rng.random() < 0.3 else (row, col))]
        elif what == 6:
            calls = [
                ("=gravity_enabled", (bool(rng.random() < 0.5),)),
                ("=external_magnitude", (float(rng.choice([0.0, 0.02, 0.1])),)),
            ]
        else:
            path = f"{root}/state-{i}.npz"
            dist.save(path)
            dist = DistributedSimulation.load(path, backend=BACKEND, comm=COMM, threads=THREADS)
        for name, args in calls:
            for sim in (dist, ref):
                if name.startswith("="):
                    setattr(sim, name[1:], *args)
                else:
                    getattr(sim, name)(*args)
        agree_same(dist, ref, f"after call {i} (kind {what})")


def test_a_save_in_parts_loads_on_any_cut_and_one_cut_short_keeps_the_last(
    tmp_path_factory, monkeypatch
):
    cfg = softbody.Config(rows=31, cols=9, tear_strain=0.05, external_magnitude=0.3)
    root = COMM.bcast(str(tmp_path_factory.mktemp("parts")) if COMM.Get_rank() == 0 else None)
    folder = f"{root}/run"
    dist = dist_sim(cfg)
    ref = ref_sim(cfg)
    for sim in (dist, ref):
        sim.apply_force(dist.bands[1].first, 2, 0.4, 0.0)
        sim.step(29)
    dist.save_parts(folder)
    saved_at = ref.step_count
    # Every rank alone reads the whole grid back from the parts (another cut: one band).
    alone = DistributedSimulation.load_parts(
        folder, backend=BACKEND, comm=MPI.COMM_SELF, threads=THREADS
    )
    agree_same(alone, ref, "loaded in parts by one process")
    # A save that fails before its manifest is written leaves the previous save whole.
    dist.step(5)
    from softbody.distributed import parts

    def refuse(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(parts, "write_manifest", refuse)
    with pytest.raises(OSError, match="manifest"):
        dist.save_parts(folder)
    monkeypatch.undo()
    size = COMM.Get_size()
    again = DistributedSimulation.load_parts(
        folder,
        backend=BACKEND,
        comm=COMM,
        threads=THREADS,
        bands=[3] * (size - 1) + [31 - 3 * (size - 1)],
    )
    agree(again.step_count == saved_at, f"loaded step {again.step_count}, saved {saved_at}")
    again.step(11)
    ref.step(11)
    agree_same(again, ref, "loaded in parts on another cut and stepped")
    again.save_parts(folder)  # a good save then removes every earlier part
    names = COMM.bcast(sorted(os.listdir(folder)) if COMM.Get_rank() == 0 else None)
    agree(len(names) == size + 1 and "manifest.json" in names, f"left in the folder: {names}")
