"""An MPI job that is ended mid-run, after some saves: run by tests/test_mpi_jobs.py.
Usage: killed_rank.py SAVE_PATH kill|wait (kill: rank 1 kills itself with SIGKILL; wait:
every rank steps on until the test sends Ctrl-C to mpirun)."""

import os
import signal
import sys

import softbody
from mpi4py import MPI
from softbody.distributed import DistributedSimulation

SAVE_EVERY, SAVES = 20, 3

path = sys.argv[1]
cfg = softbody.Config(rows=30, cols=12, external_magnitude=0.1)
sim = DistributedSimulation(cfg, comm=MPI.COMM_WORLD, threads=1)
for _ in range(SAVES):
    sim.step(SAVE_EVERY)
    sim.save(path)
print("saved", flush=True)
sim.step(7)
if sys.argv[2] == "kill" and sim.rank == 1:
    os.kill(os.getpid(), signal.SIGKILL)  # dies without a word, mid-run
while True:  # kill: the others wait on rank 1 until mpirun ends the job; wait: Ctrl-C
    sim.step(1000)
