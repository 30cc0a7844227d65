"""`softbody record` and `softbody trace`: offscreen video with the readout burnt in,
read back and checked; traces re-run and checked against their fingerprints."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import softbody
from softbody import Config, ConfigError, StateError
from softbody.viewer.colours import BACKGROUND
from softbody.viewer.environment import ViewerUnavailableError
from softbody.viewer.recorder import RecordingError, VideoWriter, gif_fps, parse_size

iio = pytest.importorskip("imageio.v3")

needs_cpu = pytest.mark.skipif(
    "cpu" not in softbody.available_backends(),
    reason="the CPU engine (softbody._core) is not built",
)


def test_size_and_path_checks():
    assert parse_size("960x720") == (960, 720)
    for bad in ("960", "961x720", "axb", "8x8", "99999x100"):
        with pytest.raises(RecordingError):
            parse_size(bad)
    with pytest.raises(RecordingError, match=r"\.mp4, \.gif"):
        VideoWriter("clip.avi", fps=30)


def test_a_gif_frame_rate_must_be_whole_hundredths():
    assert gif_fps(25) == 25 and gif_fps(30) == pytest.approx(100 / 3)
    with pytest.raises(RecordingError, match="hundredths"):
        VideoWriter("clip.gif", fps=30)


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_video_writer_round_trip(tmp_path, suffix):
    path = tmp_path / f"ramp{suffix}"
    with VideoWriter(path, fps=10) as writer:
        for i in range(7):
            writer.add(np.full((48, 64, 3), 30 * i, dtype=np.uint8))
        with pytest.raises(RecordingError, match="64x48"):
            writer.add(np.zeros((50, 64, 3), np.uint8))
    video = iio.imread(path, index=None)
    assert video.shape[:3] == (7, 48, 64)
    assert abs(int(video[3, 24, 32, 0]) - 90) <= 6


def test_a_gif_stores_only_what_changed(tmp_path):
    """After the first frame, a GIF frame holds the rectangle that changed: a frame like
    the one before adds a few bytes, a small change little more (a GIF of full frames,
    each with its own palette, added the whole noisy frame each time)."""
    rng = np.random.default_rng(7)
    frame = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)  # compresses badly
    changed = frame.copy()
    changed[100:110, 200:210] = 255 - changed[100:110, 200:210]
    frames = [frame, frame, frame, changed]
    sizes = []
    for n in range(1, 5):
        path = tmp_path / f"noise{n}.gif"
        with VideoWriter(path, fps=20) as writer:
            for f in frames[:n]:
                writer.add(f)
        sizes.append(path.stat().st_size)
    assert sizes[2] - sizes[1] < 64 and sizes[1] - sizes[0] < 64, sizes  # unchanged
    assert sizes[3] - sizes[2] < 400, sizes  # a 10 x 10 square
    video = iio.imread(path, index=None)[..., :3]
    assert video.shape == (4, 240, 320, 3)
    assert np.array_equal(video[1], video[0]) and not np.array_equal(video[3], video[0])
    assert np.abs(video[3].astype(int) - frame).mean() < 40  # the palette's nearest colours


def test_the_live_recorder_queues_frames_and_keeps_the_time_of_those_it_drops(
    tmp_path, monkeypatch
):
    """V's recorder (live_recorder.py) encodes on its own thread: with the encoder stuck
    the caller is not held up, frames past the queue are not queued but their time is
    kept (the next frame queued repeats), and closing encodes every frame handed over."""
    import threading

    from softbody.viewer.live_recorder import QUEUE_FRAMES, LiveRecorder

    release, threads = threading.Event(), set()
    add = VideoWriter.add

    def stuck_add(self, frame):
        threads.add(threading.current_thread())
        release.wait(timeout=10)
        add(self, frame)

    monkeypatch.setattr(VideoWriter, "add", stuck_add)
    rec = LiveRecorder(tmp_path / "live.mp4", fps=10)
    frames = [np.full((48, 64, 3), 10 * i, np.uint8) for i in range(20)]
    queued = [rec.add(f, repeats=1 + i % 2) for i, f in enumerate(frames)]  # not held up
    assert rec.frames == sum(1 + i % 2 for i in range(20)) == 30
    assert sum(queued) <= QUEUE_FRAMES + 1 and rec.dropped == 20 - sum(queued) > 0
    with pytest.raises(RecordingError, match="64x48"):
        rec.add(np.zeros((50, 64, 3), np.uint8))
    release.set()
    rec.close()
    assert threads and threading.main_thread() not in threads
    assert iio.imread(tmp_path / "live.mp4", index=None).shape == (30, 48, 64, 3)


@pytest.fixture(scope="module")
def gl_env():
    if "cpu" not in softbody.available_backends():
        pytest.skip("the CPU engine (softbody._core) is not built")
    from softbody.viewer import environment

    try:
        environment.application()
        return environment.check_opengl()
    except ViewerUnavailableError as exc:
        pytest.skip(f"the viewer cannot start here: {exc}")


@pytest.mark.viewer
@pytest.mark.parametrize(
    ("suffix", "seconds", "fps", "size"),
    [(".mp4", 1.0, 12, (320, 240)), (".gif", 0.5, 10, (200, 150))],
)
def test_record_writes_the_frames_and_size_asked_for(gl_env, tmp_path, suffix, seconds, fps, size):
    from softbody.viewer.app import record

    out = tmp_path / f"run{suffix}"
    result = record(Config(rows=12, cols=12), out, seconds=seconds, fps=fps, size=size)
    n = round(seconds * fps)
    assert result.frames == n and result.path == out
    video = iio.imread(out, index=None)
    assert video.shape == (n, size[1], size[0], 3)
    assert result.steps == round(seconds * 100)  # real time: 10 ms steps for the whole video
    # the readout is burnt in (light text top-left) and the cloth moved between frames
    first, last = video[0].astype(int), video[-1].astype(int)
    assert (first[6:30, 6:150] > 190).all(axis=-1).any()
    assert np.abs(first - last).max() > 50
    bg = np.round(np.asarray(BACKGROUND[:3]) * 255)
    assert (np.abs(first[-2, 2] - bg) <= 8).all()


@pytest.mark.viewer
def test_a_gif_plays_at_the_rate_its_summary_says(gl_env, tmp_path):
    from PIL import Image
    from softbody.viewer.app import record

    out = tmp_path / "run.gif"
    result = record(Config(rows=6, cols=6), out, seconds=0.3, fps=30, size=(64, 48))
    assert result.fps == pytest.approx(100 / 3) and "33.33 fps" in result.summary()
    assert "30 became 33.33" in result.summary()
    with Image.open(out) as gif:
        delays = []
        for i in range(gif.n_frames):
            gif.seek(i)
            delays.append(gif.info["duration"])
    assert set(delays) == {30} and len(delays) == result.frames
    assert result.steps == round(result.frames / result.fps * 100)  # still real time


@pytest.mark.viewer
def test_a_gif_of_the_demo_is_small_and_smaller_by_default(gl_env, tmp_path):
    """A GIF keeps about 0.025 bytes a pixel a frame of the demo (one fixed palette, only
    the changed pixels; per-frame palettes and whole frames took 0.09-0.10), and where no
    size or rate is asked for it gets 640x480 at 20 fps, an MP4 960x720 at 30."""
    from softbody.viewer.app import record

    out = tmp_path / "demo.gif"
    result = record(Config(rows=24, cols=24), out, seconds=3.0, fps=20, size=(320, 240))
    per_pixel_frame = out.stat().st_size / (result.frames * 320 * 240)
    assert per_pixel_frame < 0.05, per_pixel_frame
    plain = record(Config(rows=6, cols=6), tmp_path / "plain.gif", seconds=0.2)
    assert (plain.size, plain.fps, plain.frames) == ((640, 480), 20.0, 4)
    assert iio.imread(plain.path, index=None).shape[:3] == (4, 480, 640)
    mp4 = record(Config(rows=6, cols=6), tmp_path / "plain.mp4", seconds=0.2)
    assert (mp4.size, mp4.fps) == ((960, 720), 30.0)


@pytest.mark.viewer
def test_record_draws_the_lab_bench_plots_beside_the_cloth_only_when_asked(gl_env, tmp_path):
    pytest.importorskip("pyqtgraph")
    from softbody.viewer.cli import main
    from softbody.viewer.options import PANEL_WIDTH

    args = "record --seconds 1 --fps 10 --size 320x240 --rows 8 --cols 8 --out".split()
    assert main([*args, str(tmp_path / "plain.mp4")]) == 0
    assert main([*args, str(tmp_path / "plots.mp4"), "--panels"]) == 0
    plain = iio.imread(tmp_path / "plain.mp4", index=None)
    plots = iio.imread(tmp_path / "plots.mp4", index=None)
    assert plain.shape == (10, 240, 320, 3)  # the default: the cloth alone
    assert plots.shape == (10, 240, 320 + PANEL_WIDTH, 3)
    cloth, panel = plots[-1, :, :320].astype(int), plots[-1, :, 320:].astype(int)
    assert np.abs(cloth - plain[-1]).mean() < 3  # the same cloth frame (H.264 noise)
    # the panel has the plots: the strain curve's red, the titles' grey, axes
    red = (panel[..., 0] > 180) & (panel[..., 1] < 140) & (panel[..., 2] < 130)
    assert red.sum() > 50, red.sum()
    assert (panel.max(axis=-1) > 120).mean() > 0.01


def test_the_plots_show_one_cloth_so_a_race_with_panels_is_refused(tmp_path, capsys):
    from softbody.viewer.cli import main

    a, b = tmp_path / "a.npz", tmp_path / "b.npz"  # refused before they are read
    code = main(f"record --replay {a} --replay {b} --panels --out {tmp_path / 'r.mp4'}".split())
    assert code == 2
    assert "panels=True with 2 traces" in capsys.readouterr().err
    assert not (tmp_path / "r.mp4").exists()


@pytest.mark.viewer
def test_an_mp4_of_the_demo_has_a_sensible_bit_rate(gl_env, tmp_path):
    from softbody.viewer.app import record

    out = tmp_path / "demo.mp4"
    result = record(Config(rows=24, cols=24), out, seconds=2.0, fps=30, size=(640, 480))
    mbit_per_s = 8e-6 * out.stat().st_size / 2.0
    assert mbit_per_s < 1.0, result.summary()
    assert "Mbit/s" in result.summary()


@pytest.mark.viewer
def test_record_command_line(gl_env, tmp_path, capsys):
    from softbody.viewer.cli import main

    out = tmp_path / "cli.mp4"
    code = main(
        "record --seconds 0.5 --fps 8 --size 160x120 --rows 6 --cols 6 --substeps 2 "
        f"--scenario hang --out {out}".split()
    )
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    video = iio.imread(out, index=None)
    assert video.shape == (4, 120, 160, 3)


@pytest.mark.viewer
def test_recording_a_run_that_diverges_fails_and_leaves_no_video(gl_env, tmp_path, capsys):
    from softbody.viewer.cli import main

    out = tmp_path / "diverged.mp4"
    code = main(f"record --seconds 3 --fps 10 --size 160x120 --damping-coeff 5 --out {out}".split())
    assert code == 1
    assert not out.exists()
    err = capsys.readouterr().err
    assert "DIVERGED" in err and "lower damping_coeff or dt, or raise mass" in err


# --- scripted scenes and traces (no Qt) --------------------------------------------
@needs_cpu
def test_the_demo_waits_for_the_cloth_to_hang_before_pulling():
    from softbody.viewer.controller import Controller
    from softbody.viewer.pacing import video_steps
    from softbody.viewer.scenes import GRAB_AT, Scenario

    ctl = Controller(softbody.Simulation(Config(rows=32, cols=32), backend="cpu"))
    frames = 15 * 30
    script = Scenario("demo", ctl, frames)
    grabbed_at = None
    captions = []
    for i in range(frames):
        script.before_frame(i)
        ctl.advance(video_steps(i, 30.0, 0.01))
        if ctl.grab is not None and grabbed_at is None:
            grabbed_at = ctl.sim.time
        if ctl.message and (not captions or captions[-1] != ctl.message):
            captions.append(ctl.message)
    assert script.hung_at is not None and script.hung_at > 3.0  # it fell first
    assert grabbed_at >= script.hung_at + GRAB_AT - 0.05
    assert [c.split(" ")[0] for c in captions] == [
        "falling",
        "hanging",
        "the",
        "released:",
        "random",
        "random",
    ]


@needs_cpu
def test_trace_captures_the_same_run_as_the_controller(tmp_path):
    """`softbody trace` stores each frame's steps, inputs and fingerprint."""
    from softbody.viewer.controller import Controller
    from softbody.viewer.scenes import Scenario
    from softbody.viewer.trace import Trace, capture, fingerprint_index

    cfg = Config(rows=10, cols=9)
    result = capture(cfg, tmp_path / "t.npz", seconds=4.0, fps=10, substeps=4)
    trace = Trace(result.path)
    assert trace.frames == 40 and trace.fps == 10 and trace.config == cfg
    assert result.steps == 160 and trace.engine.backend == "cpu" and trace.engine.device
    assert trace.meta["speed_steps_per_s"] > 0

    sim = softbody.Simulation(cfg, backend="cpu")
    ctl = Controller(sim)
    script = Scenario("demo", ctl, 40)
    rows, cols = fingerprint_index(*cfg.shape)
    grabbed = 0
    for i in range(40):
        script.before_frame(i)
        ctl.advance(4)
        np.testing.assert_array_equal(
            trace.arrays["fingerprint"][i], sim.positions[np.ix_(rows, cols)]
        )
        grabbed += ctl.grab is not None
        assert np.isnan(trace.arrays["grab"][i, 0]) == (ctl.grab is None)
    assert grabbed > 0  # the demo grabbed a point, and the trace says when
    assert (trace.arrays["steps"] == 4).all()


@needs_cpu
def test_a_replay_reruns_the_trace_exactly_and_refuses_a_tampered_one(tmp_path):
    from softbody.viewer.colours import StrainScale
    from softbody.viewer.controller import FrameSource
    from softbody.viewer.readout import video_readout
    from softbody.viewer.trace import ReplayController, Trace, capture

    traced = capture(Config(rows=8, cols=8), tmp_path / "t.npz", seconds=1.5, fps=8)
    ctl = ReplayController(Trace(traced.path))
    assert isinstance(ctl, FrameSource)
    frames = 0
    while ctl.advance():
        frames += 1
    assert frames == 12 and ctl.max_deviation == 0.0 and ctl.sim.step_count == traced.steps
    text = "\n".join(video_readout(ctl, 1.5, StrainScale()).lines)
    assert "CPU engine" in text and "measured on" in text and "the engine simulates" in text

    with np.load(traced.path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["fingerprint"][5] += 0.01
    np.savez(tmp_path / "bad.npz", **arrays)
    bad = ReplayController(Trace(tmp_path / "bad.npz"))
    with pytest.raises(StateError, match="left the traced run at frame 5"):
        while bad.advance():
            pass
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(StateError, match="not a softbody trace"):
        Trace(tmp_path / "junk.npz")


@needs_cpu
def test_trace_refuses_what_it_cannot_replay_and_runs_that_diverge(tmp_path, capsys):
    from softbody.viewer.cli import main
    from softbody.viewer.trace import capture

    with pytest.raises(ConfigError, match="cuda-fast"):
        capture(Config(rows=4, cols=4), tmp_path / "f.npz", backend="cuda-fast")
    out = tmp_path / "d.npz"
    assert main(f"trace --seconds 3 --damping-coeff 5 --out {out}".split()) == 1
    assert not out.exists() and "lower damping_coeff" in capsys.readouterr().err


@pytest.mark.viewer
def test_replay_films_every_traced_frame_with_the_tracing_machines_readout(gl_env, tmp_path):
    from softbody.viewer.app import record_replay
    from softbody.viewer.trace import capture

    traced = capture(Config(rows=8, cols=8), tmp_path / "t.npz", seconds=1.5, fps=8)
    out = tmp_path / "replay.mp4"
    result = record_replay(traced.path, out, size=(240, 180))
    assert result.frames == 12 and result.steps == traced.steps
    assert "matched the traces' states within 0 m" in result.summary()
    video = iio.imread(out, index=None)
    assert video.shape == (12, 180, 240, 3)


def _with_speed(src, dst, speed: float):
    """A copy of a trace whose engine claims another sustained speed."""
    import json

    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    meta["speed_steps_per_s"] = speed
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(dst, **arrays)
    return dst


@needs_cpu
def test_a_race_shows_each_engine_where_its_speed_got_it(tmp_path):
    from softbody.viewer.trace import Race, Trace, capture

    traced = capture(Config(rows=8, cols=8), tmp_path / "t.npz", seconds=2.0, fps=10)
    fast = Trace(_with_speed(traced.path, tmp_path / "fast.npz", 2000.0))
    slow = Trace(_with_speed(traced.path, tmp_path / "slow.npz", 500.0))
    race = Race([slow, fast])
    assert race.slowdown == pytest.approx(2.0 / (200 / 2000.0))  # 2 s of video, 0.1 s of run
    for i in range(race.frames):
        race.before_frame(i)
        s, f = race.controllers
        assert s.index <= f.index
    assert f.index == race.frames - 1  # the fast engine finished as the video ends
    assert 3 <= s.index <= 5  # a quarter of the way
    assert "1 s of video = 50 ms of the engines'" in race.title
    other = capture(Config(rows=8, cols=9), tmp_path / "o.npz", seconds=2.0, fps=10)
    with pytest.raises(RecordingError, match="not traces of one scene"):
        Race([fast, Trace(other.path)])


@pytest.mark.viewer
def test_a_race_video_has_one_panel_per_engine(gl_env, tmp_path):
    from softbody.viewer.cli import main
    from softbody.viewer.trace import capture

    traced = capture(Config(rows=8, cols=8), tmp_path / "t.npz", seconds=1.0, fps=10)
    slow = _with_speed(traced.path, tmp_path / "slow.npz", 300.0)
    out = tmp_path / "race.mp4"
    code = main(f"record --replay {slow} --replay {traced.path} --size 320x120 --out {out}".split())
    assert code == 0
    video = iio.imread(out, index=None)
    assert video.shape == (10, 120, 320, 3)
    left, right = video[-1, :, :160].astype(int), video[-1, :, 160:].astype(int)
    assert np.abs(left - right).max() > 50  # the slow engine's cloth is behind


@needs_cpu
def test_a_cuda_trace_names_the_gpu_and_replays_here(tmp_path, monkeypatch):
    """The CUDA path of `trace`, with the CPU engine standing in for the GPU: the device
    is named through the public API (sim.device_name)."""
    from softbody.viewer import engine, trace
    from softbody.viewer.colours import StrainScale
    from softbody.viewer.readout import video_readout

    class CudaStandIn(softbody.Simulation):
        def __init__(self, cfg, backend="cpu", threads=None, steps_per_pass=None):
            assert backend == "cuda" and threads is None
            super().__init__(cfg, backend="cpu", threads=1)

        backend = property(lambda self: "cuda")
        threads = property(lambda self: None)
        device_name = property(lambda self: "NVIDIA H100 80GB HBM3")

    monkeypatch.setattr(trace, "Simulation", CudaStandIn)
    monkeypatch.setattr(engine, "Simulation", CudaStandIn)
    result = trace.capture(Config(rows=8, cols=8), tmp_path / "c.npz", backend="cuda", seconds=1)
    assert result.engine.label == "CUDA engine · NVIDIA H100 80GB HBM3" and result.speed > 0
    monkeypatch.undo()
    ctl = trace.ReplayController(trace.Trace(result.path))  # re-run on the real CPU engine
    while ctl.advance():
        pass
    assert ctl.max_deviation == 0.0
    text = "\n".join(video_readout(ctl, 1.0, StrainScale()).lines)
    assert "CUDA engine · NVIDIA H100 80GB HBM3 · grid 8×8" in text and "measured on" in text


@needs_cpu
def test_trace_command_runs_without_qt(tmp_path):
    """The GPU machine has no Qt: `softbody trace` must not import it."""
    out = tmp_path / "t.npz"
    code = (
        "import sys; from softbody.viewer.cli import main; "
        f"rc = main(['trace', '--out', {str(out)!r}, '--seconds', '0.3', '--rows', '5', "
        "'--cols', '5', '--scenario', 'hang']); "
        "assert 'PySide6' not in sys.modules and 'OpenGL' not in sys.modules; sys.exit(rc)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout and out.exists()


# --- the curtain scene --------------------------------------------------------------------
CURTAIN_SECONDS = 10.0  # the length of docs/video/curtain-tear-cpu-2c.mp4


@needs_cpu
def test_the_curtain_scene_tears_on_the_ball_within_its_duration():
    from softbody import stability
    from softbody.viewer.controller import Controller
    from softbody.viewer.pacing import video_steps
    from softbody.viewer.scenes import RELEASE_AT, Scenario, scene_config

    cfg = scene_config("curtain", {})
    assert cfg.shear_coeff > 0 and cfg.bend_coeff > 0 and cfg.tear_strain is not None
    assert cfg.pin == "top" and len(cfg.circles) == 1 and cfg.floor is not None
    assert stability.stability_warning(cfg) is None
    ctl = Controller(softbody.Simulation(cfg, backend="cpu"))
    assert stability.spring_term(cfg, ctl.grab_stiffness) + stability.damping_term(cfg) < 2.0
    fps, frames = 30.0, round(CURTAIN_SECONDS * 30)
    script = Scenario("curtain", ctl, frames)
    captions, before_release = [], None
    for i in range(frames):
        script.before_frame(i)
        if ctl.sim.time >= RELEASE_AT and before_release is None:
            before_release = ctl.sim.broken_springs.copy()
        ctl.advance(video_steps(i, fps, cfg.dt))
        assert not ctl.diverged
        if ctl.message and (not captions or captions[-1] != ctl.message):
            captions.append(ctl.message)
    assert [c.split(" ")[:3] for c in captions] == [
        ["a", "curtain", "hangs"],
        ["the", "mouse", "pulls"],  # ... a point hard (k_grab ...)
        ["the", "mouse", "pulls"],  # ... it tears out
        ["the", "rod", "lets"],
        ["the", "ball", "tears"],
    ]
    # before the rod let go: only the springs of the point the mouse tore out
    rows, cols = np.nonzero(before_release)
    assert 0 < len(rows) and rows.min() >= cfg.rows - 3
    assert abs(cols.mean() - cfg.cols // 4) <= 2
    # then the ball: many springs, around it
    bits = ctl.sim.broken_springs
    assert ctl.sim.broken_spring_count > 20 * int(np.unpackbits(before_release).sum())
    x, y, r = cfg.circles[0]
    p = ctl.sim.positions[bits != 0]
    near = np.hypot(p[:, 0] - x, p[:, 1] - y) < 2.5 * r
    assert near.mean() > 0.5


@needs_cpu
def test_the_curtain_scene_follows_the_grid_it_is_given():
    from softbody import stability
    from softbody.viewer.scenes import scene_config

    small, tall = scene_config("curtain", {}), scene_config("curtain", {"rows": 128})
    assert tall.spring_coeff == 4 * small.spring_coeff and tall.dt == small.dt / 2
    assert stability.spring_term(tall) == pytest.approx(stability.spring_term(small))
    (x, y, r), width = tall.circles[0], (tall.cols - 1) * tall.spacing
    assert x == pytest.approx(width / 2) and y + r < -(tall.rows - 1) * tall.spacing
    given = scene_config("curtain", {"tear_strain": 0.6, "circles": ((1.0, -50.0, 2.0),)})
    assert given.tear_strain == 0.6 and given.circles == ((1.0, -50.0, 2.0),)
    with pytest.raises(ConfigError, match="scene"):
        scene_config("sofa", {})


@pytest.mark.viewer
def test_record_and_trace_the_curtain_scene(gl_env, tmp_path, capsys):
    from softbody.viewer.cli import main
    from softbody.viewer.colours import OBSTACLE_FILL

    out = tmp_path / "curtain.mp4"
    assert (
        main(f"record --scene curtain --seconds 1 --fps 10 --size 320x240 --out {out}".split()) == 0
    )
    assert "wrote" in capsys.readouterr().out
    video = iio.imread(out, index=None)
    assert video.shape == (10, 240, 320, 3)
    inside = np.round(np.asarray(OBSTACLE_FILL[:3]) * 255)
    filled = (np.abs(video[-1].astype(int) - inside).max(axis=-1) <= 6).sum()
    assert filled > 0.02 * 320 * 240  # the ball and the floor, filled
    # traced (as on a machine without a display) and replayed here, frame for frame
    trace = tmp_path / "curtain.npz"
    assert main(f"trace --scene curtain --seconds 4 --fps 10 --out {trace}".split()) == 0
    replay = tmp_path / "replay.mp4"
    assert main(f"record --replay {trace} --size 160x120 --out {replay}".split()) == 0
    assert "matched the traces' states within 0 m" in capsys.readouterr().out


@needs_cpu
def test_the_live_curtain_script_lets_go_of_the_rod_and_starts_over_on_reset():
    from softbody.viewer.controller import Controller
    from softbody.viewer.scenes import RELEASE_AT, Scenario, scene_config

    cfg = scene_config("curtain", {"rows": 10, "cols": 16})
    ctl = Controller(softbody.Simulation(cfg, backend="cpu"), substeps=10)
    script = Scenario("curtain", ctl, 0, live=True)
    for run in range(2):
        for i in range(int(RELEASE_AT / cfg.dt / 10) + 2):
            script.before_frame(i)
            assert ctl.grab is None  # live, the mouse is the user's
            ctl.advance()
        assert not ctl.sim.pinned.any() and ctl.pin_label == "none", run
        ctl.reset()
        assert ctl.sim.pinned[0].all()
