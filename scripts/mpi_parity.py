"""Bit parity of a DistributedSimulation with one-process Simulations, under mpirun, on
any backend (on a GPU host all ranks may share one card). Rank 0 steps the references
and appends one JSON record per case to --out; exits 1 on any difference.

  mpirun -n 4 python3 -m mpi4py scripts/mpi_parity.py --backend cuda --out parity.jsonl"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import softbody
from mpi4py import MPI

CASES = {
    "random-force": dict(rows=515, cols=256, external_magnitude=0.05, seed=9),
    "large": dict(rows=4099, cols=4096, external_magnitude=0.01, seed=4),
    "tearing-shear-bend": dict(
        rows=203, cols=64, tear_strain=0.05, shear_coeff=4.0, bend_coeff=1.0, external_magnitude=0.3
    ),
}


def calls(sim, bands) -> None:
    sim.step(40)
    sim.apply_force(bands[min(1, len(bands) - 1)].first, 5, 0.2, -0.1)  # on a band border
    sim.step(33)
    sim.gravity_enabled = False
    sim.pin(max(0, bands[-1].first - 1), 3)
    sim.step(27)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="cpu")
    ap.add_argument("--references", default="cpu", help="comma-separated one-process backends")
    ap.add_argument("--cases", default="random-force,tearing-shear-bend", help=", ".join(CASES))
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    comm = MPI.COMM_WORLD
    failed = False
    for label in a.cases.split(","):
        fields = CASES[label]
        cfg = softbody.Config(**fields)
        dist = softbody.DistributedSimulation(cfg, backend=a.backend, comm=comm, threads=1)
        calls(dist, dist.bands)
        got = {n: dist.gather(n, root=0) for n in ("positions", "velocities", "broken_springs")}
        if comm.Get_rank():
            continue
        for ref_backend in a.references.split(","):
            ref = softbody.Simulation(cfg, backend=ref_backend, threads=None)
            calls(ref, dist.bands)
            same = {
                n: (got[n] is None and getattr(ref, n) is None)
                or np.array_equal(
                    np.asarray(got[n]).view(np.uint8), np.asarray(getattr(ref, n)).view(np.uint8)
                )
                for n in got
            }
            ok = all(same.values())
            failed |= not ok
            record = {
                "case": label,
                "config": {k: v for k, v in fields.items()},
                "backend": a.backend,
                "reference": ref_backend,
                "ranks": comm.Get_size(),
                "steps_per_exchange": dist.steps_per_exchange,
                "step_count": dist.step_count,
                "bit_identical": ok,
                "which": same,
                "device": ref.device_name,
            }
            with open(a.out, "a") as f:
                f.write(json.dumps(record) + "\n")
            print(
                f"PARITY {'ok  ' if ok else 'FAIL'} {a.backend:>9} on {comm.Get_size()} ranks "
                f"vs one-process {ref_backend:>9}: {label} ({cfg.rows}x{cfg.cols}, "
                f"{dist.step_count} steps)",
                flush=True,
            )
    failed = comm.bcast(failed, root=0)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
