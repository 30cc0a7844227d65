"""The distributed tests under ``mpirun -n 2`` and ``-n 3`` (more ranks than cores:
oversubscribed), and a job whose rank dies: it must end, failing, and leave the last
save loadable. Needs an MPI launcher (Debian: openmpi-bin) and mpi4py."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import softbody

pytest.importorskip("mpi4py", reason="mpi4py is not installed (softbody[mpi])")
MPIRUN = shutil.which("mpirun")
pytestmark = pytest.mark.skipif(
    MPIRUN is None, reason="no mpirun (Debian: apt install openmpi-bin)"
)
HERE = Path(__file__).parent


def mpirun_command(ranks: int, *args: str) -> tuple[list[str], dict]:
    env = dict(os.environ)
    # Open MPI refuses root unless told (CI runs as root), and may not share memory
    # between processes with CMA inside a container.
    env.update(
        OMPI_ALLOW_RUN_AS_ROOT="1",
        OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
        OMPI_MCA_btl_vader_single_copy_mechanism="none",
        OMPI_MCA_rmaps_base_oversubscribe="1",
    )
    cmd = [MPIRUN, "-n", str(ranks), "--bind-to", "none", sys.executable, "-m", "mpi4py", *args]
    return cmd, env


def mpirun(ranks: int, *args: str, timeout: float) -> subprocess.CompletedProcess:
    cmd, env = mpirun_command(ranks, *args)
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)


def assert_last_save_loads(path: Path) -> None:
    saved = softbody.Simulation.load(path)
    assert saved.step_count == 60
    ref = softbody.Simulation(softbody.Config(rows=30, cols=12, external_magnitude=0.1))
    ref.step(60)
    assert np.array_equal(saved.positions.view(np.uint32), ref.positions.view(np.uint32))
    leftovers = [p.name for p in path.parent.iterdir() if p.name != path.name]
    assert not leftovers, leftovers


@pytest.mark.parametrize("ranks", [2, 3])
def test_the_distributed_tests_pass_under_mpirun(ranks):
    run = mpirun(
        ranks,
        "-m",
        "pytest",
        "-q",
        "-p",
        "no:cacheprovider",
        str(HERE / "test_distributed.py"),
        timeout=900,
    )
    out = run.stdout + run.stderr
    assert run.returncode == 0, out[-6000:]
    assert out.count(" passed") >= ranks and " skipped" not in out, out[-3000:]


def test_a_killed_rank_ends_the_job_and_the_last_save_loads(tmp_path):
    path = tmp_path / "run.npz"
    run = mpirun(3, str(HERE / "mpi" / "killed_rank.py"), str(path), "kill", timeout=300)
    assert run.returncode != 0, run.stdout + run.stderr
    assert "rank 1" in run.stderr and "signal 9" in run.stderr, run.stderr[-3000:]
    assert_last_save_loads(path)


def test_ctrl_c_to_mpirun_ends_every_rank_and_the_last_save_loads(tmp_path):
    path = tmp_path / "run.npz"
    cmd, env = mpirun_command(2, str(HERE / "mpi" / "killed_rank.py"), str(path), "wait")
    job = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert job.stdout is not None
        for line in job.stdout:  # both ranks saved their third time and step on
            if line.startswith("saved"):
                break
        time.sleep(1.0)
        job.send_signal(signal.SIGINT)
        out, err = job.communicate(timeout=120)
    finally:
        job.kill()
    assert job.returncode != 0, err[-3000:]
    assert "was ended by SIGTERM" in err, err[-3000:]
    assert_last_save_loads(path)


def test_ctrl_c_in_one_process_stops_between_chunks_with_the_state_it_counts():
    run = subprocess.run(
        [sys.executable, str(HERE / "mpi" / "interrupted.py")],
        env={**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    words = run.stdout.split()
    assert words[:2] == ["interrupted", "at"] and int(words[2]) > 0, run.stdout
    assert words[3] == "same", run.stdout
