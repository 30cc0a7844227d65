"""The benchmark harness: well-formed records, the NumPy baseline, plots, report, CLI.

Tiny grids and few steps throughout; nothing here asserts how fast anything is. The GPU
sweep's code runs here too, on the CPU engine, with CuPy's events faked.
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest
import softbody
from softbody.bench import criterion, facts, gpu, graphics, hardware, measure, report, sweeps
from softbody.bench import results as R
from softbody.bench.baseline_numpy import NumpyCloth, uniform
from softbody.cli import main as softbody_main
from softbody.errors import BackendUnavailableError, ConfigError, SoftbodyError

FAST = {"repeats": 2, "min_repeat_s": 0.002, "warmup_s": 0.0, "progress": False}
FAST_ARGV = ["--repeats", "2", "--min-repeat-s", "0.002", "--warmup-s", "0", "--quiet"]
RECORD_FIELDS = {
    "backend",
    "rows",
    "cols",
    "points",
    "threads",
    "steps_per_pass",
    "steps",
    "repeats",
    "warmup_steps",
    "clock",
    "times_s",
    "median_s",
    "min_s",
    "max_s",
    "q1_s",
    "q3_s",
    "spread",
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


@pytest.fixture(scope="module")
def terms_doc(machine) -> dict:
    return sweeps.terms_sweep([(8, 8)], backends=["cpu"], machine=machine, label="test", **FAST)


def check_record(rec: dict) -> None:
    missing = RECORD_FIELDS - set(rec)
    assert not missing, missing
    assert rec["points"] == rec["rows"] * rec["cols"]
    assert len(rec["times_s"]) == rec["repeats"] >= 1
    assert rec["min_s"] <= rec["q1_s"] <= rec["median_s"] <= rec["q3_s"] <= rec["max_s"]
    assert rec["spread"] == pytest.approx((rec["max_s"] - rec["min_s"]) / rec["median_s"])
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
    assert cpu["model"] == softbody.machine.cpu_model()  # the one CPU-model reader
    assert cpu["logical_cpus"] >= 1 and cpu["available_cpus"] >= 1
    assert "memory_bytes" in cpu and "gpu" in doc["hardware"]
    for key in ("python", "numpy", "softbody", "engine", "cupy", "backends", "git"):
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
    assert sweeps.parse_sizes("3..12") == [(3, 3), (6, 6), (12, 12)]
    assert sweeps.parse_threads("1,1x,2x,4x", 16) == [1, 16, 32, 64]
    assert sweeps.parse_threads("cores,2,2", 2) == [2]
    for bad in ("", "0", "8..4", "ax3"):
        with pytest.raises(ConfigError):
            sweeps.parse_sizes(bad)
    for bad in ("0", "x", "two"):
        with pytest.raises(ConfigError):
            sweeps.parse_threads(bad, 4)


def test_summarise_is_the_one_statistics_summary():
    st = measure.summarise([4.0, 1.0, 3.0, 2.0, 5.0])
    assert st == {
        "median_s": 3.0,
        "q1_s": 2.0,
        "q3_s": 4.0,
        "min_s": 1.0,
        "max_s": 5.0,
        "spread": pytest.approx(4 / 3),
    }
    assert measure.summarise([2.0], unit="us")["median_us"] == 2.0


def test_measure_calibrates_and_counts():
    done = []
    timing = measure.measure(done.append, repeats=3, min_repeat_s=0.0005, warmup_s=0.0)
    assert len(timing.host_s) == 3 and timing.units >= 1 and timing.event_s is None
    assert sum(done) == timing.warmup_units + 3 * timing.units
    warm = measure.WARMUP_CALLS
    assert done[-warm - 3 : -3] == [timing.units] * warm  # warm at the timed length
    fixed = measure.measure(lambda n: None, units=7, repeats=2, min_repeat_s=1.0, warmup_s=0.0)
    assert fixed.units == 7
    with pytest.raises(ConfigError):
        measure.measure(lambda n: None, units=1, repeats=0)


def test_measure_resets_after_divergence():
    calls = {"n": 0, "resets": 0}

    def run(n):
        calls["n"] += 1
        if calls["n"] == 3:
            raise softbody.SimulationDiverged(0, "boom")

    def reset():
        calls["resets"] += 1

    timing = measure.measure(run, units=1, repeats=3, warmup_s=0.0, reset=reset)
    assert timing.resets == calls["resets"] == 1 and len(timing.host_s) == 3


# --- sweeps --------------------------------------------------------------------------
def test_cpu_sweep_records(cpu_doc):
    check_document(cpu_doc, "cpu")
    assert {(r["rows"], r["cols"], r["threads"]) for r in cpu_doc["records"]} == {
        (8, 8, 1),
        (8, 8, 2),
        (6, 10, 1),
        (6, 10, 2),
    }
    assert all(r["backend"] == "cpu" and r["clock"] == "host" for r in cpu_doc["records"])
    assert all(r["steps_per_pass_asked"] is None for r in cpu_doc["records"])
    assert cpu_doc["parameters"]["threads"] == [1, 2]
    copy = cpu_doc["bandwidth"]["host_copy"]
    assert copy["gbps"] > 0 and copy["single_thread"]["bytes"] == 1 << 20
    assert copy["single_thread"]["gbps"] == pytest.approx(
        2 * (1 << 20) / copy["single_thread"]["min_s"] / 1e9
    )
    assert {r["copy_gbps"] for r in cpu_doc["records"]} == {copy["gbps"]}


def test_cpu_sweep_default_threads_are_core_multiples(machine):
    doc = sweeps.cpu_sweep([(4, 4)], cores=3, bandwidth=False, machine=machine, **FAST)
    assert [r["threads"] for r in doc["records"]] == [1, 3, 6, 12]


def test_cpu_sweep_times_every_steps_per_pass(machine):
    depths = [None, *softbody.steps_per_pass_options("cpu")]
    doc = sweeps.cpu_sweep(
        [(4, 4)], [1], steps_per_pass=depths, bandwidth=False, machine=machine, **FAST
    )
    assert [r["steps_per_pass_asked"] for r in doc["records"]] == depths
    for rec, asked in zip(doc["records"], depths, strict=True):
        assert rec["steps_per_pass"] == (asked or rec["steps_per_pass"]) >= 1


def test_a_failing_point_is_skipped_with_its_reason(monkeypatch, machine):
    class FailBig(NumpyCloth):
        def __init__(self, config):
            if config.shape == (6, 10):
                raise MemoryError("out of memory (test)")
            super().__init__(config)

    monkeypatch.setattr(sweeps, "NumpyCloth", FailBig)
    doc = sweeps.baseline_sweep([(8, 8), (6, 10)], machine=machine, **FAST)
    assert [(r["rows"], r["cols"]) for r in doc["records"]] == [(8, 8)]
    assert doc["skipped"] == [{"what": "numpy 6x10", "reason": "MemoryError: out of memory (test)"}]


def test_baseline_sweep_records(baseline_doc):
    check_document(baseline_doc, "baseline")
    assert all(r["backend"] == "numpy" and r["threads"] == 1 for r in baseline_doc["records"])


def test_terms_sweep_switches_each_term_on(terms_doc):
    check_document(terms_doc, "terms")
    assert [r["terms"] for r in terms_doc["records"]] == list(sweeps.TERMS)
    settings = sweeps.term_settings(softbody.Config(rows=8, cols=8))
    assert settings["none"] == {} and set(settings) == set(sweeps.TERMS)
    for name, fields in settings.items():
        cfg = softbody.Config(rows=8, cols=8, **fields)
        assert cfg.has_extras == (name != "none"), name
        sim = softbody.Simulation(cfg)
        sim.step(200)
        assert np.isfinite(sim.positions).all(), name  # stable as timed
    union = {k for name, f in settings.items() if name != "all" for k in f}
    assert set(settings["all"]) == union
    assert settings["floor"]["floor"] < 0 and len(settings["circles"]["circles"]) == 4


def test_terms_sweep_refuses_unknown_terms(machine):
    with pytest.raises(ConfigError, match="terms"):
        sweeps.terms_sweep([(4, 4)], terms=["none", "gravity"], machine=machine, **FAST)


def test_gpu_sweep_without_cuda_says_why(machine):
    if "cuda" in softbody.available_backends():
        pytest.skip("a CUDA backend is present (see test_gpu_sweep_on_the_gpu)")
    with pytest.raises(BackendUnavailableError, match="cuda"):
        gpu.gpu_sweep([(8, 8)], machine=machine, **FAST)


class FakeEvent:
    """A CUDA event whose elapsed time is half the host's: the two clocks tell apart."""

    def record(self, stream=None):
        assert stream is FakeStream.made[-1], "events must go on the simulation's stream"
        self.t = time.perf_counter()

    def synchronize(self):
        pass


class FakeStream:
    made: list = []

    def __init__(self, non_blocking=False):
        FakeStream.made.append(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.fixture
def fake_cupy(monkeypatch):
    """CuPy's event and copy API over NumPy, and a Simulation that has a stream."""
    cuda = types.SimpleNamespace(
        Event=FakeEvent,
        Stream=FakeStream,
        get_elapsed_time=lambda a, b: (b.t - a.t) * 1e3 / 2,  # ms, as CuPy's
    )
    fake = types.SimpleNamespace(
        __version__="fake",
        cuda=cuda,
        ones=np.ones,
        copyto=np.copyto,
        empty_like=np.empty_like,
        float64=np.float64,
        get_default_memory_pool=lambda: types.SimpleNamespace(free_all_blocks=lambda: None),
    )
    monkeypatch.setitem(sys.modules, "cupy", fake)

    class StreamSim(softbody.Simulation):
        stream = None  # a plain attribute in place of the property, set per simulation

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.stream = FakeStream()

    monkeypatch.setattr(gpu, "Simulation", StreamSim)
    monkeypatch.setattr(gpu, "CALL_STEPS", 20)
    return fake


def test_gpu_sweep_times_every_variant_with_events(fake_cupy, machine):
    """The GPU sweep's own code, on the CPU engine (steps_per_pass options of "cpu")."""
    doc = gpu.gpu_sweep(
        [(8, 8), (6, 10)],
        backends=["cpu"],
        copy_bytes=1 << 20,
        machine=machine,
        label="test",
        **FAST,
    )
    check_document(doc, "gpu")
    variants = [None, *softbody.steps_per_pass_options("cpu")]
    assert doc["parameters"]["steps_per_pass"] == {"cpu": variants}
    assert [r["steps_per_pass_asked"] for r in doc["records"]] == variants * 2
    copy = doc["bandwidth"]["device_copy"]
    assert copy["bytes"] == 1 << 20 and copy["gbps"] > 0
    for rec in doc["records"]:
        assert rec["clock"] == "cuda-events" and rec["copy_gbps"] == copy["gbps"]
        assert rec["steps_per_pass"] >= 1 and len(rec["host_times_s"]) == rec["repeats"]
        assert rec["median_s"] < rec["host_median_s"]  # the rate is the events' (half the host's)
    assert [(c["rows"], len(c["us_per_step"])) for c in doc["calls"]] == [(64, 5), (256, 5)]
    for c in doc["calls"]:
        assert c["steps_per_call"] == 20 and c["max_us"] == max(c["us_per_step"])
        assert all(e < h for e, h in zip(c["event_us_per_step"], c["us_per_step"], strict=True))


@pytest.mark.gpu
def test_gpu_sweep_on_the_gpu(machine):
    if "cuda" not in softbody.available_backends():
        pytest.skip("no CUDA backend here")
    doc = gpu.gpu_sweep(
        [(8, 8), (32, 32)], copy_bytes=1 << 20, machine=machine, label="test", **FAST
    )
    check_document(doc, "gpu")
    got = {(r["backend"], r["steps_per_pass_asked"]) for r in doc["records"]}
    assert got == {(b, k) for b in gpu.GPU_BACKENDS for k in gpu.variants(b)}
    assert all(r["clock"] == "cuda-events" for r in doc["records"])
    assert doc["bandwidth"]["device_copy"]["gbps"] > 0
    assert {(c["backend"], c["rows"]) for c in doc["calls"]} == {
        (b, n) for b in gpu.GPU_BACKENDS for n in gpu.CALL_SIZES
    }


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
    argv = [sys.executable, "-m", "softbody.bench", "graphics", "--sizes", "6,8x5"]
    argv += ["--backends", "cpu", "--substeps", "2", "--modes", "physics,draw"]
    argv += ["--viewport", "64,64", "--label", "draw", "--out", str(tmp_path), *FAST_ARGV]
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


def test_baseline_random_force_is_the_specified_splitmix():
    """u(seed, step, index, comp) against docs/step-contract.md's formula in Python integers."""
    mask, seed, step = (1 << 64) - 1, 12345, 7

    def u(index: int, comp: int) -> float:
        z = seed * 0x9E3779B97F4A7C15 + step * 0xD1B54A32D192ED03
        z = (z + (2 * index + comp) * 0x8CB92BA72F3D8DD7 + 0x9E3779B97F4A7C15) & mask
        z ^= z >> 30
        z = (z * 0xBF58476D1CE4E5B9) & mask
        z ^= z >> 27
        z = (z * 0x94D049BB133111EB) & mask
        z ^= z >> 31
        return (z >> 40) * 2.0**-24 * 2 - 1

    got = uniform(seed, step, (3, 4))
    want = [[[u(r * 4 + c, k) for k in (0, 1)] for c in range(4)] for r in range(3)]
    np.testing.assert_array_equal(got, np.array(want, np.float32))
    assert got.dtype == np.float32 and -1 <= got.min() and got.max() < 1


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
    with pytest.raises(softbody.StateError):
        NumpyCloth(cfg, pos[:, :3])


def test_baseline_reports_divergence_and_resets():
    cfg = softbody.Config(rows=4, cols=4, spring_coeff=1e9, mass=1e-9, dt=1.0)
    base = NumpyCloth(cfg)
    with np.errstate(all="ignore"), pytest.raises(softbody.SimulationDiverged):
        base.step(1000)
    assert np.all(np.isfinite(base.positions)) and base.step_count > 0
    base.reset()
    assert base.step_count == 0
    np.testing.assert_array_equal(base.positions, softbody.Simulation(cfg).positions)


# --- results, criterion, plots, report -------------------------------------------------
def test_results_round_trip(tmp_path, cpu_doc, capsys):
    json_path, csv_path = R.write(cpu_doc, tmp_path)
    assert json_path.name == "cpu-test.json"
    assert R.read(json_path) == json.loads(json.dumps(cpu_doc))
    lines = csv_path.read_text().splitlines()
    assert lines[0].split(",")[:3] == ["label", "kind", "backend"]
    assert len(lines) == 1 + len(cpu_doc["records"])
    (tmp_path / "gpu_bench_old.json").write_text(json.dumps({"results": [{"rows": 8}]}))
    (doc,) = R.load_all([tmp_path])  # a foreign file is skipped, with a warning
    assert doc["records"] == json.loads(json.dumps(cpu_doc["records"]))
    assert "skipping" in capsys.readouterr().err
    with pytest.raises(ConfigError):
        R.read(tmp_path / "gpu_bench_old.json")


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
    doc = criterion.criterion_document(root, machine=machine, label="test")
    assert doc["kind"] == "criterion"
    rec = {r["rows"]: r for r in doc["records"]}[64]
    assert rec["threads"] == 2 and rec["steps"] == 10
    assert rec["point_steps_per_s"] == pytest.approx(64 * 64 * 10 / 1e-4)
    with pytest.raises(ConfigError):
        criterion.criterion_document(tmp_path / "none", machine=machine)


def fake_gpu_doc(cpu_doc: dict, old: bool = False) -> dict:
    """A GPU sweep's document from a CPU one (rates x10): every variant, or (``old``)
    one record per backend and size as sweeps before steps_per_pass_asked wrote them."""
    doc = json.loads(json.dumps(cpu_doc))
    doc["kind"] = "gpu"
    doc["hardware"]["gpu"] = {"name": "Fake GPU 80GB", "driver": "1.0"}
    doc["bandwidth"] = {"device_copy": {"gbps": 1000.0}}
    recs = []
    for rec in R.best_per_size(doc["records"]):
        for backend, ks, scale in (("cuda", (None, 1, 4), 10), ("cuda-fast", (None, 1, 4), 30)):
            for k in ks[:1] if old else ks:
                new = {**rec, "backend": backend, "threads": None, "steps_per_pass_asked": k}
                new["steps_per_pass"] = k or (1 if backend == "cuda" else 4)
                factor = scale * (1.5 if new["steps_per_pass"] == 4 else 1)
                for key in ("point_steps_per_s", "point_steps_per_s_min", "point_steps_per_s_max"):
                    new[key] *= factor
                if old:
                    del new["steps_per_pass_asked"]
                recs.append(new)
    doc["records"] = recs
    call = {"backend": "cuda", "rows": 64, "cols": 64, "steps_per_pass": 1, "max_us": 3.0}
    call |= {"steps_per_call": 2000, "warmup_us_per_step": 30.0, "us_per_step": [3, 2.5, 2, 2, 2]}
    doc["calls"] = [] if old else [call]
    return doc


@pytest.fixture
def all_docs(cpu_doc, baseline_doc, graphics_doc, terms_doc, tmp_path, machine):
    results = tmp_path / "results"
    root = tmp_path / "criterion"
    write_criterion(root, 8, 2, 1e4)
    crit = criterion.criterion_document(root, machine=machine, label="test")
    old = {**fake_gpu_doc(cpu_doc, old=True), "label": "old"}
    cpu_old = {**cpu_doc, "label": "old"}
    docs = (cpu_doc, fake_gpu_doc(cpu_doc), baseline_doc, graphics_doc, terms_doc, crit, old)
    for doc in (*docs, cpu_old):
        R.write(doc, results)
    return R.load_all([results])


def test_plots_are_written(tmp_path, all_docs):
    pytest.importorskip("matplotlib")
    from softbody.bench.plot import plot_all

    paths = plot_all(all_docs, tmp_path / "figures")
    assert sorted(p.name for p in paths) == [
        "cpu-old.png",
        "cpu-test.png",
        "engines-old.png",
        "engines-test.png",
        "graphics-test.png",
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_findings_state_what_the_data_show(all_docs):
    lead = facts.gpu_lead(all_docs, "test")
    assert lead == "At 8², CUDA bit-exact 10× and CUDA fast mode 45× as fast as the best CPU run"
    cpu_only = [d for d in all_docs if d["kind"] in ("cpu", "baseline")]
    assert facts.gpu_lead(cpu_only, "test") is None  # no GPU claimed without GPU data
    assert "as fast as the NumPy baseline" in facts.numpy_lead(cpu_only, "test")
    assert facts.threads(1) == "1 thread" and facts.threads(2) == "2 threads"
    rec = {"backend": "cuda-fast", "steps_per_pass_asked": 4, "threads": None}
    assert facts.engine(rec) == "CUDA fast mode, 4 steps/launch"
    assert facts.engine({**rec, "steps_per_pass_asked": 1}) == "CUDA fast mode, 1 step/launch"
    egl = {"records": [{"gl_renderer": "NVIDIA H100 80GB HBM3/PCIe/SSE2 (EGL, no Qt)"}]}
    assert facts.drawn_by(egl) == (
        "Drawn through EGL (moderngl, no Qt window) on NVIDIA H100 80GB HBM3, a compute card"
    )


def test_cpu_scaling_reads_the_thread_experiment(machine):
    doc = sweeps.cpu_sweep([(4, 4)], "1,2,4,8", cores=2, bandwidth=False, machine=machine, **FAST)
    for rec, rate in zip(doc["records"], (1.0, 1.8, 1.5, 0.9), strict=True):
        rec["point_steps_per_s"] = rate
    assert facts.cpu_scaling([doc], doc["label"]) == (
        "One thread per core (2) runs 1.8× one thread at 4²; 4 and 8 threads run 0.50–0.83× as fast as 2"
    )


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
    assert "- `test`: At 8², CUDA bit-exact 10× and CUDA fast mode 45× as fast" in text
    assert "| CUDA bit-exact | CUDA fast mode |" in text
    variants = "| cuda K=1 (default) | cuda K=4 | cuda-fast K=1 | cuda-fast K=4 (default) |"
    assert variants in text  # every variant, the defaults named
    assert "| cuda | 64² | 1 | 30.00 | 3.00 | 2.50 |" in text  # the call pattern
    assert "one-pass bound is the copy bandwidth" in text
    assert "1 threads" not in text
    assert "| terms | cpu 8² |" in text and "| none | " in text  # the cost of each term
    assert re.search(r"\| all \| [\d.,]+ \([\d.]+x\) \|", text)
    assert report.update_document(all_docs, doc) and doc.read_text() == text  # idempotent


# --- the command line and the errors -------------------------------------------------------
def main(argv: list[str]) -> int:
    return softbody_main(["bench", *argv])


def test_cli_bench_commands(tmp_path):
    fast = [*FAST_ARGV, "--label", "cli", "--out", str(tmp_path)]
    assert main(["cpu", "--sizes", "6,4x9", "--threads", "1,cores", "--no-bandwidth", *fast]) == 0
    depths = ",".join(["default", *map(str, softbody.steps_per_pass_options("cpu"))])
    assert (
        main(
            [
                "cpu",
                "--sizes",
                "4",
                "--threads",
                "1",
                "--steps-per-pass",
                depths,
                *fast,
                "--label",
                "k",
            ]
        )
        == 0
    )
    assert main(["baseline", "--sizes", "6", "--set", "external_magnitude=0.01", *fast]) == 0
    assert main(["graphics", "--sizes", "6", "--substeps", "2", "--modes", "physics", *fast]) == 0
    assert main(["graphics", "--sizes", "6", "--backends", "nonesuch", *fast]) == 1  # nothing ran
    assert main(["terms", "--sizes", "6", "--terms", "none,all", "--backends", "cpu", *fast]) == 0
    assert [r["terms"] for r in R.read(tmp_path / "terms-cli.json")["records"]] == ["none", "all"]
    base = R.read(tmp_path / "baseline-cli.json")
    assert base["parameters"]["config"]["external_magnitude"] == 0.01
    cpu = R.read(tmp_path / "cpu-cli.json")
    assert {(r["rows"], r["cols"]) for r in cpu["records"]} == {(6, 6), (4, 9)}
    assert len(R.read(tmp_path / "cpu-k.json")["records"]) == len(depths.split(","))
    status = main(["gpu", "--sizes", "8", "--no-bandwidth", *fast])
    assert status == (0 if "cuda" in softbody.available_backends() else 1)  # or says why not
    pytest.importorskip("matplotlib")
    assert main(["plot", str(tmp_path), "--out", str(tmp_path / "f")]) == 0
    assert (tmp_path / "f" / "cpu-cli.png").exists()
    assert main(["plot", str(tmp_path / "empty")]) == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["cpu", "--sizes", "0"],
        ["cpu", "--threads", "many"],
        ["cpu", "--steps-per-pass", "999"],
        ["baseline", "--set", "rows=-1"],
        ["baseline", "--set", "nonesuch=1"],
        ["graphics", "--substeps", "one"],
        ["terms", "--terms", "none,gravity"],
        ["nonesuch"],
    ],
)
def test_bad_usage_exits_with_2(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert "error: argument" in capsys.readouterr().err or argv == ["nonesuch"]


def test_every_error_the_bench_raises_is_a_softbody_error():
    """Each ``raise Name(...)`` in softbody/bench names a SoftbodyError subclass."""
    import softbody.bench as bench
    import softbody.errors as errors

    for path in Path(bench.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                name = getattr(node.exc.func, "id", getattr(node.exc.func, "attr", None))
                if name == "ArgumentTypeError":  # argparse's own: a usage error, exit 2
                    continue
                cls = getattr(errors, name, None)
                assert isinstance(cls, type) and issubclass(cls, SoftbodyError), (path.name, name)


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


def test_the_harness_stays_within_its_line_budget():
    # The harness (python/softbody/bench/ and benches/*.py) is kept at most 1,800 lines.
    root = Path(__file__).resolve().parents[1]
    files = [*(root / "python/softbody/bench").glob("*.py"), *(root / "benches").glob("*.py")]
    lines = sum(len(f.read_text(encoding="utf-8").splitlines()) for f in files)
    assert 0 < lines <= 1800, lines
