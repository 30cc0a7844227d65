"""An MPI job whose rank 1 is killed (SIGKILL) mid-run, after some saves: run by
tests/test_mpi_jobs.py. Usage: killed_rank.py SAVE_PATH"""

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
sim.step(7)
if sim.rank == 1:
    os.kill(os.getpid(), signal.SIGKILL)  # dies without a word, mid-run
sim.step(10_000)  # the others wait on rank 1 until mpirun ends the job
sim.save(path)  # never reached
