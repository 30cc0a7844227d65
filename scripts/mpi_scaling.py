"""Times one DistributedSimulation configuration under mpirun and appends a JSON record
(rank 0) to --out: point-steps/s (median, min, max of the repeats) and the share of
time spent in the halo exchange and waiting for the other ranks.

  mpirun -n 8 --bind-to core --map-by slot:PE=2 python3 -m mpi4py scripts/mpi_scaling.py \\
      --rows 16384 --cols 16384 --threads 2 --steps 32 --out mpi.jsonl

--single times a one-process Simulation instead (no MPI: the baseline)."""

from __future__ import annotations

import argparse
import json
import statistics
import time

import softbody
from softbody.machine import cpu_model


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, required=True)
    ap.add_argument("--cols", type=int, required=True)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--backend", default="cpu")
    ap.add_argument("--steps", type=int, default=32, help="steps per timed repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--series", default="", help="a label for the record")
    ap.add_argument("--single", action="store_true", help="one-process Simulation")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    cfg = softbody.Config(rows=a.rows, cols=a.cols, external_magnitude=0.01)
    threads = a.threads if a.backend == "cpu" else None
    if a.single:
        sim = softbody.Simulation(cfg, backend=a.backend, threads=threads)
        ranks, rank, barrier = 1, 0, lambda: None
    else:
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
        sim = softbody.DistributedSimulation(cfg, backend=a.backend, comm=comm, threads=threads)
        ranks, rank, barrier = comm.Get_size(), comm.Get_rank(), comm.Barrier
    sim.step(a.steps)  # warm-up (and the first checkpoint)
    if not a.single:
        sim.timings.update(step=0.0, exchange=0.0)
    times = []
    for _ in range(a.repeats):
        barrier()
        start = time.perf_counter()
        sim.step(a.steps)
        barrier()
        times.append(time.perf_counter() - start)
    share = None
    if not a.single:
        t = sim.timings
        mine = t["exchange"] / max(1e-12, t["step"] + t["exchange"])
        shares = comm.gather(mine, root=0)
        share = None if shares is None else {"max": max(shares), "mean": sum(shares) / len(shares)}
    if rank:
        return
    rate = [cfg.points * a.steps / s for s in times]
    record = {
        "series": a.series,
        "kind": "Simulation" if a.single else "DistributedSimulation",
        "backend": a.backend,
        "ranks": ranks,
        "threads_per_rank": threads,
        "rows": a.rows,
        "cols": a.cols,
        "steps": a.steps,
        "steps_per_exchange": None if a.single else sim.steps_per_exchange,
        "seconds": times,
        "point_steps_per_s": {
            "median": statistics.median(rate),
            "min": min(rate),
            "max": max(rate),
        },
        "exchange_share": share,
        "cpu": cpu_model(),
        "device": getattr(sim, "device_name", None) if a.single else None,
    }
    with open(a.out, "a") as f:
        f.write(json.dumps(record) + "\n")
    print(
        f"{a.series:>8} {record['kind']:>21} {a.backend:>5} ranks {ranks:>2} x {threads} threads "
        f"{a.rows}x{a.cols}: {statistics.median(rate) / 1e9:7.3f} G point-steps/s "
        f"(min {min(rate) / 1e9:.3f}, max {max(rate) / 1e9:.3f})"
        + ("" if share is None else f", exchange+wait {100 * share['max']:.1f}% (max rank)"),
        flush=True,
    )


if __name__ == "__main__":
    main()
