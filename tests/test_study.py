"""Parameter studies: the table, its values against separate Simulations, resuming after
a kill, a Dask cluster that loses a worker, the command line, a closed form."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import softbody
from softbody import stability
from softbody.cli import main
from softbody.study import files, grid, sample_steps, sweep
from softbody.study import runner as sweep_module

BASE = softbody.Config(rows=8, cols=8, external_magnitude=0.002)
# Stable, diverging late and diverging at once (8x8, corners pinned).
AXES = {"dt": [0.01, 0.02], "spring_coeff": [10.0, 60.0, 400.0], "seed": [0, 3]}


@pytest.fixture(scope="module")
def reference_table() -> pd.DataFrame:
    return sweep(AXES, BASE, steps=300, every=50, chunk_size=5)


def test_grid_is_the_cartesian_product_last_axis_fastest():
    assert grid(a=[1, 2], b=["x", "y", "z"]) == [
        {"a": a, "b": b} for a in (1, 2) for b in ("x", "y", "z")
    ]
    assert sample_steps(300, 50) == [50, 100, 150, 200, 250, 300]
    assert sample_steps(10, 4) == [4, 8]


def test_a_study_names_an_unknown_backend():
    with pytest.raises(softbody.ConfigError, match="backend"):
        sweep({"spring_coeff": [1.0]}, BASE, steps=10, backend="metal")


def test_an_interrupted_study_resumes_without_losing_or_repeating_a_row(
    tmp_path, monkeypatch, reference_table
):
    real = sweep_module.run_chunk
    ran: list[int] = []

    def failing(task, threads=None, backend="cpu"):
        if len(ran) == 2:
            raise RuntimeError("killed")
        ran.append(task["first"])
        return real(task, threads, backend)

    monkeypatch.setattr(sweep_module, "run_chunk", failing)
    with pytest.raises(RuntimeError, match="killed"):
        sweep(AXES, BASE, steps=300, every=50, chunk_size=5, store=tmp_path)
    (study_dir,) = tmp_path.iterdir()
    assert sorted(p.name for p in study_dir.glob("chunk-*")) == [
        "chunk-000000.parquet",
        "chunk-000001.parquet",
    ]
    ran.clear()
    monkeypatch.setattr(
        sweep_module, "run_chunk", lambda t, n, b: ran.append(t["first"]) or real(t, n, b)
    )
    resumed = sweep(AXES, BASE, steps=300, every=50, chunk_size=5, store=tmp_path)
    assert ran == [10]  # only the chunk that never finished
    pd.testing.assert_frame_equal(resumed, reference_table)
    ran.clear()  # all chunks stored now, the last one's members all diverged: no NaN lost
    pd.testing.assert_frame_equal(
        sweep(AXES, BASE, steps=300, every=50, chunk_size=5, store=tmp_path), reference_table
    )
    assert ran == []
    # A different study gets its own directory: nothing of this one is reused.
    sweep(AXES, BASE, steps=200, every=50, chunk_size=5, store=tmp_path)
    assert len(list(tmp_path.iterdir())) == 2


CLI_STUDY = [
    "sweep",
    "--vary", "spring_coeff=lin:5:40:8",
    "--vary", "seed=0,1,2",
    "--set", "rows=16", "--set", "cols=16", "--set", "external_magnitude=0.002",
    "--steps", "3000", "--every", "1000", "--chunk-size", "1", "--quiet",
]  # fmt: skip


def test_a_study_killed_mid_way_resumes_to_the_uninterrupted_table(tmp_path):
    out = tmp_path / "study.parquet"
    args = [sys.executable, "-m", "softbody", *CLI_STUDY, "--out", str(out)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    chunks = tmp_path / "study.parquet.chunks"
    deadline = time.monotonic() + 120
    while len(list(chunks.glob("*/chunk-*.parquet"))) < 3 and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    saved = len(list(chunks.glob("*/chunk-*.parquet")))
    assert 3 <= saved < 24 and not out.exists(), "the kill came too late to test anything"
    assert main([*CLI_STUDY, "--out", str(out)]) == 0
    assert len(list(chunks.glob("*/chunk-*.parquet"))) == 24
    whole = tmp_path / "whole.parquet"
    assert main([*CLI_STUDY, "--no-store", "--out", str(whole)]) == 0
    pd.testing.assert_frame_equal(files.load(out), files.load(whole))


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_the_command_writes_what_sweep_returns(tmp_path, suffix, capsys):
    out = tmp_path / f"s{suffix}"
    argv = ["sweep", "--vary", "dt=0.01,0.02", "--vary", "spring_coeff=log:10:400:3"]
    argv += ["--set", "rows=8", "--set", "cols=8", "--set", "external_magnitude=0.002"]
    argv += ["--steps", "300", "--every", "50", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    assert "6 members" in capsys.readouterr().out
    axes = {"dt": [0.01, 0.02], "spring_coeff": [10.0, float(np.geomspace(10, 400, 3)[1]), 400.0]}
    want = sweep(axes, BASE, steps=300, every=50)
    want.attrs = {}
    pd.testing.assert_frame_equal(files.load(out), want)
    assert main(["sweep", "--vary", "dt=-1", "--out", str(out)]) == 2
    assert main(["sweep", "--vary", "dt=0.01", "--out", str(tmp_path / "s.txt")]) == 2


def test_command_line_values():
    from softbody.study.cli import _values

    assert _values("0.01,2,1e-3") == [0.01, 2, 0.001]
    assert _values("top,corners") == ["top", "corners"]
    assert _values("[1,0],[2.5,0]") == [[1, 0], [2.5, 0]]
    assert _values("log:1:100:3") == pytest.approx([1.0, 10.0, 100.0])
    assert _values("lin:0:1:3") == [0.0, 0.5, 1.0]


def test_hanging_chain_sags_by_the_weight_each_spring_carries():
    rows = 10
    base = softbody.Config(rows=rows, cols=1, pin="top")
    coeffs = [2.0, 10.0, 50.0]
    t = sweep({"spring_coeff": coeffs}, base, steps=20_000, records=["sag"])
    # Spring i carries the weight of the rows - 1 - i points below it.
    closed = base.mass * base.gravity * rows * (rows - 1) / 2 / np.array(coeffs)
    # float32 comes to rest where each point's net force moves it less than half an ulp
    # in a step, m a dt^2 / 2 < m ulp(y) / 2: these residues add up spring by spring to a
    # relative error of at most ulp(y) / (g dt^2), whatever k and n.
    ulp = np.spacing(np.float32(t["sag"].max() + rows - 1))
    np.testing.assert_allclose(t["sag"], closed, rtol=ulp / (base.gravity * base.dt**2))


def test_the_stability_rule_separates_what_diverges():
    axes = {"dt": [0.005, 0.01, 0.02], "spring_coeff": [1.0, 5.0, 20.0, 100.0, 500.0]}
    t = sweep(axes, softbody.Config(rows=12, cols=12), steps=2000, records=["diverged_step"])
    for row in t.itertuples():
        cfg = softbody.Config(dt=row.dt, spring_coeff=row.spring_coeff)
        s, d = stability.spring_term(cfg), stability.damping_term(cfg)
        if s + d < stability.STABILITY_LIMIT:  # below the stretched bound: stable
            assert pd.isna(row.diverged_step), row
        if s / 2 + d >= stability.STABILITY_LIMIT:  # past the relaxed one: diverges
            assert not pd.isna(row.diverged_step), row


@pytest.mark.slow
def test_a_dask_cluster_that_loses_a_worker_gives_the_local_table(tmp_path, reference_table):
    distributed = pytest.importorskip("distributed")
    marker = str(tmp_path / "killed")

    class KillOnce(distributed.WorkerPlugin):
        """Kills the worker that starts its second task, once in the whole cluster."""

        def setup(self, worker):
            self.started = 0

        def transition(self, key, start, finish, **kwargs):
            if finish == "executing":
                self.started += 1
                if self.started == 2:
                    try:
                        os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
                    except FileExistsError:
                        return
                    os._exit(1)

    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        client.register_plugin(KillOnce())
        table = sweep(AXES, BASE, steps=300, every=50, chunk_size=2, client=client)
        assert os.path.exists(marker)  # a worker did die mid-study
        by_address = sweep(
            AXES, BASE, steps=300, every=50, chunk_size=2, client=cluster.scheduler_address
        )
    pd.testing.assert_frame_equal(table, reference_table)
    pd.testing.assert_frame_equal(by_address, reference_table)
