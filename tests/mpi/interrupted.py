"""A one-process DistributedSimulation (no mpirun) interrupted by SIGINT mid-step: the
step count must match the state. Prints "interrupted at N same|different". Run by
tests/test_mpi_jobs.py."""

import os
import signal
import threading

import numpy as np
import softbody
from softbody.distributed import DistributedSimulation

cfg = softbody.Config(rows=300, cols=300, external_magnitude=0.05)
sim = DistributedSimulation(cfg, threads=1)
stop = threading.Event()


def ctrl_c() -> None:
    """Ctrl-C after 0.5 s, again every 0.5 s until it is taken (one sent while the
    process is busy starting, on a loaded machine, must not leave it stepping on)."""
    while not stop.wait(0.5):
        os.kill(os.getpid(), signal.SIGINT)


threading.Thread(target=ctrl_c, daemon=True).start()
try:
    sim.step(10**7)
except KeyboardInterrupt:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # no second one during the check
    stop.set()
    ref = softbody.Simulation(cfg, threads=1)
    ref.step(sim.step_count)
    same = np.array_equal(sim.positions.view(np.uint32), ref.positions.view(np.uint32))
    print(f"interrupted at {sim.step_count} {'same' if same else 'different'}")
