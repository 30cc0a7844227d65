"""The benchmark harness: well-formed records, the NumPy baseline, plots, report, CLI.

Tiny grids and few steps throughout; nothing here asserts how fast anything is.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest
import softbody
from softbody.bench import foreign, graphics, hardware, measure, report, sweeps
from softbody.bench import results as R
from softbody.bench.baseline_numpy import NumpyCloth
from softbody.errors import BackendUnavailableError

FAST = {"repeats": 2, "min_repeat_s": 0.002, "warmup_s": 0.0, "progress": False}
FAST_ARGV = ["--repeats", "2", "--min-repeat-s", "0.002", "--warmup-s", "0"]
RECORD_FIELDS = {
    "backend",
    "rows",
    "cols",
    "points",
    "threads",
    "steps",
    "repeats",
    "warmup_steps",
    "times_s",
    "median_s",
    "min_s",
    "max_s",
    "q1_s",
    "q3_s",
    "step_s",
    "point_steps_per_s",
    "point_steps_per_s_min",
    "point_steps_per_s_max",
    "effective_gbps",
    "resets",
}


@pytest.fixture(scope="module")
def machine() -> dict:
    return hardware.describe_machine()


@pytest.fixture(scope="module")
def cpu_doc(machine) -> dict:
    return sweeps.cpu_sweep(
        [(8, 8), (6, 10)], [1, 2], copy_bytes=1 << 20, machine=machine, label="test", **FAST
    )


@pytest.fixture(scope="module")
def baseline_doc(machine) -> dict:
    return sweeps.baseline_sweep([(8, 8), (6, 10)], machine=machine, label="test", **FAST)


@pytest.fixture(scope="module")
def graphics_doc(machine) -> dict:
    return sweeps.graphics_sweep(
        [(8, 8)],
        backends=["cpu"],
        substeps=[1, 3],
        modes=["physics", "readback"],
        machine=machine,
        label="test",
        **FAST,
    )


def check_record(rec: dict) -> None:
    missing = RECORD_FIELDS - set(rec)
    assert not missing, missing
    assert rec["points"] == rec["rows"] * rec["cols"]
    assert len(rec["times_s"]) == rec["repeats"] >= 1
    assert rec["min_s"] <= rec["q1_s"] <= rec["median_s"] <= rec["q3_s"] <= rec["max_s"]
    assert rec["point_steps_per_s"] == pytest.approx(rec["points"] * rec["steps"] / rec["median_s"])
    assert rec["point_steps_per_s_min"] <= rec["point_steps_per_s"] <= rec["point_steps_per_s_max"]
    assert rec["effective_gbps"] == pytest.approx(rec["point_steps_per_s"] * 24 / 1e9)
    assert rec["step_s"] == pytest.approx(rec["median_s"] / rec["steps"])


def check_document(doc: dict, kind: str) -> None:
    assert doc["schema"] == R.SCHEMA
    assert doc["kind"] == kind
    assert doc["label"] == "test"
    assert doc["timestamp"].endswith("+00:00")
    cpu = doc["hardware"]["cpu"]
    assert cpu["model"] and cpu["logical_cpus"] >= 1 and cpu["available_cpus"] >= 1
    assert "memory_bytes" in cpu and "gpu" in doc["hardware"]
    for key in ("python", "numpy", "softbody", "rustc", "cupy", "backends"):
        assert key in doc["software"]
    params = doc["parameters"]
    assert params["config"] == softbody.Config().to_dict()
    assert params["repeats"] == FAST["repeats"] and params["bytes_per_point_step"] == 24
    assert doc["records"]
    for rec in doc["records"]:
        check_record(rec)
    json.dumps(doc)  # serialisable as it stands


# --- parsing and timing --------------------------------------------------------------
def test_parse_sizes_and_threads():
    assert sweeps.parse_sizes("64..256,3x5, 7") == [
        (64, 64),
        (128, 128),
        (256, 256),
        (3, 5),
        (7, 7),
    ]
    assert sweeps.parse_threads("1,1x,2x,4x", 16) == [1, 16, 32, 64]
    assert sweeps.parse_threads("cores,2,2", 2) == [2]
    with pytest.raises(ValueError):
        sweeps.parse_sizes("")
    with pytest.raises(ValueError):
        sweeps.parse_threads("0", 4)


def test_measure_calibrates_and_counts():
    done = []
    timing = measure.measure(done.append, repeats=3, min_repeat_s=0.0005, warmup_s=0.0)
    assert len(timing.times_s) == 3 and timing.units >= 1
    assert sum(done) == timing.warmup_units + 3 * timing.units
    fixed = measure.measure(lambda n: None, units=7, repeats=2, min_repeat_s=1.0, warmup_s=0.0)
    assert fixed.units == 7


def test_measure_resets_after_divergence():
    calls = {"n": 0, "resets": 0}

    def run(n):
        calls["n"] += 1
        if calls["n"] == 3:
            raise softbody.SimulationDiverged(0, "boom")

    def reset():
        calls["resets"] += 1

    timing = measure.measure(run, units=1, repeats=3, warmup_s=0.0, reset=reset)
    assert timing.resets == calls["resets"] == 1 and len(timing.times_s) == 3


# --- sweeps --------------------------------------------------------------------------
def test_cpu_sweep_records(cpu_doc):
    check_document(cpu_doc, "cpu")
    assert {(r["rows"], r["cols"], r["threads"]) for r in cpu_doc["records"]} == {
        (8, 8, 1),
        (8, 8, 2),
        (6, 10, 1),
        (6, 10, 2),
    }
    assert all(r["backend"] == "cpu" for r in cpu_doc["records"])
    assert cpu_doc["parameters"]["threads"] == [1, 2]
    copy = cpu_doc["bandwidth"]["host_copy"]
    assert copy["gbps"] > 0 and copy["single_thread"]["bytes"] == 1 << 20


def test_cpu_sweep_default_threads_are_core_multiples(machine):
    doc = sweeps.cpu_sweep([(4, 4)], cores=3, bandwidth=False, machine=machine, **FAST)
    assert [r["threads"] for r in doc["records"]] == [1, 3, 6, 12]


def test_a_failing_point_is_skipped_with_its_reason(monkeypatch, machine):
    real = sweeps.time_simulation

    def fail_big(sim, opts):
        if sim.shape == (6, 10):
            raise MemoryError("out of memory (test)")
        return real(sim, opts)

    monkeypatch.setattr(sweeps, "time_simulation", fail_big)
    doc = sweeps.baseline_sweep([(8, 8), (6, 10)], machine=machine, **FAST)
    assert [(r["rows"], r["cols"]) for r in doc["records"]] == [(8, 8)]
    assert doc["skipped"] == [{"what": "numpy 6x10", "reason": "MemoryError: out of memory (test)"}]


def test_baseline_sweep_records(baseline_doc):
    check_document(baseline_doc, "baseline")
    assert all(r["backend"] == "numpy" and r["threads"] == 1 for r in baseline_doc["records"])


def test_gpu_sweep_without_cuda_says_why(machine):
    if "cuda" in softbody.available_backends():
        pytest.skip("a CUDA backend is present (see test_gpu_sweep_records)")
    with pytest.raises(BackendUnavailableError, match="cuda"):
        sweeps.gpu_sweep([(8, 8)], machine=machine, **FAST)


@pytest.mark.gpu
def test_gpu_sweep_records(machine):
    if "cuda" not in softbody.available_backends():
        pytest.skip("no CUDA backend here")
    doc = sweeps.gpu_sweep(
        [(8, 8), (32, 32)], copy_bytes=1 << 20, machine=machine, label="test", **FAST
    )
    check_document(doc, "gpu")
    assert doc["bandwidth"]["device_copy"]["gbps"] > 0


def test_graphics_sweep_records(graphics_doc):
    check_document(graphics_doc, "graphics")
    got = {(r["mode"], r["substeps"]) for r in graphics_doc["records"]}
    assert got == {("physics", 1), ("physics", 3), ("readback", 1), ("readback", 3)}
    for rec in graphics_doc["records"]:
        assert rec["steps"] == rec["frames"] * rec["substeps"]
        assert rec["fps"] == pytest.approx(rec["frames"] / rec["median_s"])


class FakeRenderer:
    """Stands in for the viewer's offscreen renderer: reads the positions it would draw."""

    made: list[FakeRenderer] = []

    def __init__(self, sim, width, height):
        self.sim, self.frames, self.closed = sim, 0, False
        FakeRenderer.made.append(self)

    def render(self):
        assert self.sim.positions.shape == (*self.sim.shape, 2)
        self.frames += 1

    def close(self):
        self.closed = True


def test_graphics_sweep_draws_through_the_offscreen_renderer(monkeypatch, machine):
    monkeypatch.setattr(graphics, "find_offscreen_renderer", lambda: (FakeRenderer, None))
    FakeRenderer.made.clear()
    doc = sweeps.graphics_sweep(
        [(6, 6)], backends=["cpu"], substeps=[2], modes=["draw"], machine=machine, **FAST
    )
    (rec,) = doc["records"]
    assert rec["mode"] == "draw" and rec["substeps"] == 2
    (renderer,) = FakeRenderer.made
    assert renderer.closed and renderer.frames >= rec["frames"] * rec["repeats"]


def test_graphics_sweep_without_viewer_records_why(monkeypatch, machine):
    monkeypatch.setattr(graphics, "find_offscreen_renderer", lambda: (None, "no OpenGL here"))
    doc = sweeps.graphics_sweep(
        [(6, 6)], backends=["cpu", "nonesuch"], substeps=[1], machine=machine, **FAST
    )
    assert {r["mode"] for r in doc["records"]} == {"physics", "readback"}
    reasons = {s["what"]: s["reason"] for s in doc["skipped"]}
    assert reasons["mode draw"] == "no OpenGL here"
    assert "backend nonesuch" in reasons


@pytest.mark.viewer
def test_graphics_sweep_draws_with_the_viewer(tmp_path):
    """The real offscreen path, in a fresh process (Qt state is per process)."""
    argv = [
        sys.executable,
        "-m",
        "softbody.bench",
        "graphics",
        "--sizes",
        "6,8x5",
        "--backends",
        "cpu",
        "--substeps",
        "2",
        "--modes",
        "physics,draw",
        "--viewport",
        "64,64",
        "--label",
        "draw",
        "--out",
        str(tmp_path),
        "--quiet",
        *FAST_ARGV,
    ]
    run = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    doc = R.read(tmp_path / "graphics-draw.json")
    why = {s["what"]: s["reason"] for s in doc["skipped"]}
    if "mode draw" in why:
        pytest.skip(why["mode draw"])
    assert "Error while drawing" not in run.stdout + run.stderr
    drawn = [r for r in doc["records"] if r["mode"] == "draw"]
    assert len(drawn) == 2 and all(r["gl_renderer"] for r in drawn)


# --- the NumPy baseline ---------------------------------------------------------------
BASELINE_CASES = [
    softbody.Config(rows=9, cols=7),
    softbody.Config(rows=6, cols=11, external_magnitude=0.05, seed=12345),
    softbody.Config(rows=5, cols=4, pin="top", gravity_enabled=False, spring_coeff=25.0),
    softbody.Config(rows=1, cols=6, pin="none"),
    softbody.Config(rows=7, cols=1),
]


@pytest.mark.parametrize("cfg", BASELINE_CASES, ids=lambda c: f"{c.rows}x{c.cols}")
def test_baseline_agrees_with_the_cpu_engine(cfg):
    sim = softbody.Simulation(cfg, backend="cpu", threads=2)
    base = NumpyCloth(cfg)
    for target in (sim, base):
        target.apply_force(cfg.rows // 2, cfg.cols // 2, 0.02, -0.01)
    for steps in (1, 4, 20):
        sim.step(steps)
        base.step(steps)
        assert base.step_count == sim.step_count
        np.testing.assert_allclose(base.positions, sim.positions, rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(base.velocities, sim.velocities, rtol=1e-5, atol=1e-4)


def test_baseline_starts_from_a_given_state():
    cfg = softbody.Config(rows=5, cols=6)
    rng = np.random.default_rng(3)
    pos = softbody.Simulation(cfg).positions + rng.normal(0, 0.05, (5, 6, 2)).astype(np.float32)
    vel = rng.normal(0, 0.1, (5, 6, 2)).astype(np.float32)
    sim = softbody.Simulation(cfg)
    sim.set_state(pos, vel)
    base = NumpyCloth(cfg, pos, vel)
    np.testing.assert_array_equal(base.velocities, vel)
    sim.step(10)
    base.step(10)
    np.testing.assert_allclose(base.positions, sim.positions, rtol=1e-6, atol=1e-5)


def test_baseline_reports_divergence():
    cfg = softbody.Config(rows=4, cols=4, spring_coeff=1e9, mass=1e-9, dt=1.0)
    base = NumpyCloth(cfg)
    with np.errstate(all="ignore"), pytest.raises(softbody.SimulationDiverged):
        base.step(1000)
    assert np.all(np.isfinite(base.positions))


# --- results, foreign files, plots, report ---------------------------------------------
def test_results_round_trip(tmp_path, cpu_doc):
    json_path, csv_path = R.write(cpu_doc, tmp_path)
    assert json_path.name == "cpu-test.json"
    assert R.read(json_path) == json.loads(json.dumps(cpu_doc))
    lines = csv_path.read_text().splitlines()
    assert lines[0].split(",")[:3] == ["label", "kind", "backend"]
    assert len(lines) == 1 + len(cpu_doc["records"])
    assert R.load_all([tmp_path])[0]["records"] == json.loads(json.dumps(cpu_doc["records"]))


def write_criterion(root, rows, threads, ns, steps=10):
    d = root / "step" / f"{rows}x{rows}" / f"{threads}threads" / "new"
    d.mkdir(parents=True)
    bench = {
        "full_id": f"step/{rows}x{rows}/{threads}threads",
        "throughput": {"Elements": rows * rows * steps},
    }
    est = {
        "median": {
            "point_estimate": ns,
            "confidence_interval": {"lower_bound": ns * 0.9, "upper_bound": ns * 1.1},
        }
    }
    (d / "benchmark.json").write_text(json.dumps(bench))
    (d / "estimates.json").write_text(json.dumps(est))


def test_criterion_summary(tmp_path, machine):
    root = tmp_path / "criterion"
    write_criterion(root, 64, 2, 1e5)
    write_criterion(root, 256, 1, 2e6)
    doc = foreign.criterion_document(root, machine=machine, label="test")
    assert doc["kind"] == "criterion"
    rec = {r["rows"]: r for r in doc["records"]}[64]
    assert rec["threads"] == 2 and rec["steps"] == 10
    assert rec["point_steps_per_s"] == pytest.approx(64 * 64 * 10 / 1e-4)
    with pytest.raises(FileNotFoundError):
        foreign.criterion_document(tmp_path / "none", machine=machine)


def test_foreign_gpu_json_is_converted(tmp_path):
    raw = {
        "label": "test",
        "gpu": {"name": "Fake GPU"},
        "results": [
            {"rows": 64, "cols": 64, "ms_per_step": 0.01},
            {"rows": 128, "cols": 128, "point_steps_per_s": 3e9},
        ],
    }
    path = tmp_path / "gpu_bench.json"
    path.write_text(json.dumps(raw))
    (doc,) = R.load_all([path])
    assert doc["kind"] == "gpu" and doc["label"] == "test"
    rates = [r["point_steps_per_s"] for r in doc["records"]]
    assert rates == pytest.approx([64 * 64 / 1e-5, 3e9])


def fake_gpu_doc(cpu_doc: dict) -> dict:
    doc = json.loads(json.dumps(cpu_doc))
    doc["kind"] = "gpu"
    doc["hardware"]["gpu"] = {"name": "Fake GPU 80GB", "driver": "1.0"}
    doc["bandwidth"] = {"device_copy": {"gbps": 1000.0}}
    for rec in doc["records"]:
        rec["backend"], rec["threads"], rec["engine_mode"] = "cuda", None, "parity"
        for key in ("point_steps_per_s", "point_steps_per_s_min", "point_steps_per_s_max"):
            rec[key] *= 10
    return doc


def gpu_bench_json(card: str = "Fake GPU 80GB") -> dict:
    """What benches/gpu_bench.py writes, cut down to the fields the converter reads."""

    def stat(x):
        return {"median": x, "min": 0.9 * x, "max": 1.1 * x, "iqr": 0.1 * x, "n": 5}

    results = [
        {
            "mode": mode,
            "steps_per_pass": k,
            "rows": n,
            "cols": n,
            "steps_per_call": 96,
            "seconds_per_call_event": stat(n * n * 96 / rate),
            "us_per_step_event": n * n / rate * 1e6,
            "point_steps_per_s": stat(rate),
            "min_bytes_per_point_step": 24 if k == 1 else 33 / k,
        }
        for n in (8, 64)
        for mode, k, rate in (("parity", 1, 1e9 * n), ("fast", 4, 3e9 * n))
    ]
    return {
        "date": "2025-01-01T00:00:00+00:00",
        "hardware": {"card": card, "driver": "1.0"},
        "copy_bandwidth": {"bytes": 1 << 30, "GBps": stat(2000.0)},
        "results": results,
        "failures": [],
    }


def test_gpu_bench_json_is_converted_and_labelled(tmp_path, cpu_doc):
    R.write(fake_gpu_doc(cpu_doc), tmp_path)
    (tmp_path / "gpu_bench_Fake.json").write_text(json.dumps(gpu_bench_json()))
    (tmp_path / "gpu_bench_Other.json").write_text(json.dumps(gpu_bench_json("Other GPU")))
    docs = {(d["kind"], d["label"]): d for d in R.load_all([tmp_path])}
    bench = docs["gpu_bench", "test"]  # adopted from the sweep run on the same GPU
    assert ("gpu_bench", "other-gpu") in docs
    assert R.device_copy_gbps(bench) == 2000.0
    best = R.best_per_size(bench["records"])
    assert [r["backend"] for r in best] == ["cuda fast x4", "cuda fast x4"]
    assert best[1]["point_steps_per_s"] == pytest.approx(3e9 * 64)
    assert best[1]["step_s"] == pytest.approx(64 * 64 / (3e9 * 64))


@pytest.fixture
def all_docs(cpu_doc, baseline_doc, graphics_doc, tmp_path, machine):
    results = tmp_path / "results"
    root = tmp_path / "criterion"
    write_criterion(root, 8, 2, 1e4)
    crit = foreign.criterion_document(root, machine=machine, label="test")
    for doc in (cpu_doc, fake_gpu_doc(cpu_doc), baseline_doc, graphics_doc, crit):
        R.write(doc, results)
    (results / "gpu_bench_Fake.json").write_text(json.dumps(gpu_bench_json()))
    return R.load_all([results])


def test_plots_are_written(tmp_path, all_docs):
    pytest.importorskip("matplotlib")
    from softbody.bench.plot import plot_all

    paths = plot_all(all_docs, tmp_path / "figures")
    assert sorted(p.name for p in paths) == [
        "cpu-test.png",
        "engines-test.png",
        "graphics-test.png",
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_fills_marked_blocks(tmp_path, all_docs):
    doc = tmp_path / "perf.md"
    names = list(report.BLOCKS)
    body = "# Title\nkept line\n" + "".join(
        f"<!-- bench:{n} -->\nold\n<!-- /bench:{n} -->\n" for n in names
    )
    doc.write_text(body + "<!-- bench:unknown -->\nleft alone\n<!-- /bench:unknown -->\n")
    assert sorted(report.update_document(all_docs, doc)) == sorted(names)
    text = doc.read_text()
    assert "kept line" in text and "left alone" in text and "\nold\n" not in text
    assert "| 8² |" in text and "figures/cpu-test.png" in text and "graphics-test.png" in text
    assert "the GPU is faster than the best CPU run" in text
    assert "| CUDA bit-exact | CUDA fast |" in text
    assert report.update_document(all_docs, doc) and doc.read_text() == text  # idempotent


# --- the command line ----------------------------------------------------------------------
def test_cli_bench_commands(tmp_path, capsys):
    from softbody.bench.cli import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    fast = [
        *FAST_ARGV,
        "--quiet",
        "--label",
        "cli",
        "--out",
        str(tmp_path),
    ]
    for argv in (
        ["bench", "cpu", "--sizes", "6,4x9", "--threads", "1,cores", "--no-bandwidth", *fast],
        ["bench", "baseline", "--sizes", "6", "--set", "external_magnitude=0.01", *fast],
        ["bench", "graphics", "--sizes", "6", "--substeps", "2", "--modes", "physics", *fast],
    ):
        args = parser.parse_args(argv)
        assert args.func(args) == 0
    base = R.read(tmp_path / "baseline-cli.json")
    assert base["parameters"]["config"]["external_magnitude"] == 0.01
    cpu = R.read(tmp_path / "cpu-cli.json")
    assert {(r["rows"], r["cols"]) for r in cpu["records"]} == {(6, 6), (4, 9)}
    args = parser.parse_args(["bench", "gpu", "--sizes", "8", *fast])
    assert args.func(args) == 0  # runs, or says why it cannot
    pytest.importorskip("matplotlib")
    args = parser.parse_args(["bench", "plot", str(tmp_path), "--out", str(tmp_path / "f")])
    assert args.func(args) == 0
    assert (tmp_path / "f" / "cpu-cli.png").exists()


EGL_PROBE = """
import json, numpy as np, softbody
from softbody.bench import graphics
factory, reason = graphics._egl_renderer()
if factory is None:
    print(json.dumps({"skip": reason}))
else:
    sim = softbody.Simulation(softbody.Config(rows=8, cols=8))
    r = factory(sim, width=200, height=160)
    frame = r.render()
    r.close()
    spring = frame[..., 2] > 200  # the plain line colour is light blue
    cols = np.flatnonzero(spring.any(axis=0))
    print(json.dumps({"shape": list(frame.shape), "spring": float(spring.mean()),
                      "background": float((frame[..., 2] < 40).mean()),
                      "left": int(cols.min()), "right": int(cols.max())}))
"""


def test_egl_renderer_draws_springs_where_the_cloth_is():
    pytest.importorskip("moderngl")
    # In a child process: an EGL context in this one would upset Qt's GLX contexts of
    # the viewer tests that follow (libglvnd keeps per-process state).
    out = subprocess.run(
        [sys.executable, "-c", EGL_PROBE], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    if "skip" in got:
        pytest.skip(f"no EGL here: {got['skip']}")
    assert got["shape"] == [160, 200, 4]
    assert got["spring"] > 0.02 and got["background"] > 0.3
    # The cloth spans the fitted frame: lines reach both the left and right edges' columns.
    assert got["left"] < 30 and got["right"] > 170
