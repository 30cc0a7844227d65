"""`softbody record`: offscreen video with the readout burnt in, read back and checked."""

from __future__ import annotations

import numpy as np
import pytest
import softbody
from softbody import Config
from softbody.viewer.environment import ViewerUnavailableError
from softbody.viewer.geometry import BACKGROUND
from softbody.viewer.recorder import RecordingError, VideoWriter, parse_size

iio = pytest.importorskip("imageio.v3")


def test_size_and_path_checks():
    assert parse_size("960x720") == (960, 720)
    for bad in ("960", "961x720", "axb", "8x8", "99999x100"):
        with pytest.raises(RecordingError):
            parse_size(bad)
    with pytest.raises(RecordingError, match=r"\.mp4, \.gif"):
        VideoWriter("clip.avi", fps=30)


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
    # real time by default: dt 0.01 s at 12 fps -> 8 steps per frame
    assert result.substeps == max(1, round(1 / (fps * 0.01)))
    assert result.steps == n * result.substeps
    # the readout is burnt in (light text top-left) and the cloth moved between frames
    first, last = video[0].astype(int), video[-1].astype(int)
    assert (first[6:30, 6:150] > 190).all(axis=-1).any()
    assert np.abs(first - last).max() > 50
    bg = np.round(np.asarray(BACKGROUND[:3]) * 255)
    assert (np.abs(first[-2, 2] - bg) <= 8).all()


@pytest.mark.viewer
def test_record_command_line(gl_env, tmp_path, capsys):
    from softbody.viewer.cli import main

    out = tmp_path / "cli.mp4"
    code = main(
        [
            "record",
            "--out",
            str(out),
            "--seconds",
            "0.5",
            "--fps",
            "8",
            "--size",
            "160x120",
            "--rows",
            "6",
            "--cols",
            "6",
            "--substeps",
            "2",
            "--scenario",
            "hang",
        ]
    )
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    video = iio.imread(out, index=None)
    assert video.shape == (4, 120, 160, 3)


needs_cpu = pytest.mark.skipif(
    "cpu" not in softbody.available_backends(),
    reason="the CPU engine (softbody._core) is not built",
)


@needs_cpu
def test_trace_captures_the_same_run_as_the_controller(tmp_path):
    """`softbody trace` stores exactly the states the scene produces, frame by frame."""
    from softbody.viewer.controller import Controller
    from softbody.viewer.scenario import Scenario
    from softbody.viewer.trace import Trace, capture

    cfg = Config(rows=10, cols=9)
    result = capture(cfg, tmp_path / "t.npz", seconds=2.0, fps=10, substeps=4)
    trace = Trace(result.path)
    assert trace.frames == 20 and trace.fps == 10 and trace.config == cfg
    assert result.steps == 80 and trace.meta["backend"] == "cpu"

    sim = softbody.Simulation(cfg, backend="cpu")
    ctl = Controller(sim, substeps=4)
    script = Scenario("demo", ctl, 20)
    grabbed = 0
    for i in range(20):
        script.before_frame(i)
        ctl.advance()
        np.testing.assert_array_equal(trace.arrays["positions"][i], sim.positions)
        np.testing.assert_array_equal(trace.arrays["pinned"][i], sim.pinned)
        grabbed += ctl.grab is not None
        assert np.isnan(trace.arrays["grab"][i, 0]) == (ctl.grab is None)
    assert grabbed > 0  # the demo grabbed a point, and the trace says when
    assert (trace.arrays["physics_seconds"] > 0).all()


@pytest.mark.viewer
def test_replay_films_every_traced_frame_with_the_tracing_machines_readout(gl_env, tmp_path):
    from softbody.viewer.app import record_replay
    from softbody.viewer.trace import ReplayController, Trace, capture

    traced = capture(Config(rows=8, cols=8), tmp_path / "t.npz", seconds=1.5, fps=8)
    out = tmp_path / "replay.mp4"
    result = record_replay(traced.path, out, size=(240, 180))
    assert result.frames == 12 and result.steps == traced.steps
    video = iio.imread(out, index=None)
    assert video.shape == (12, 180, 240, 3)

    ctl = ReplayController(Trace(traced.path))
    from softbody.viewer.readout import readout_lines

    ctl.advance()
    text = "\n".join(readout_lines(ctl, 0.0, 0.0, video_fps=8))
    assert "backend cpu" in text and "measured on" in text and "physics" in text
    while ctl.advance():
        pass
    np.testing.assert_array_equal(ctl.sim.positions, Trace(traced.path).arrays["positions"][-1])


@needs_cpu
def test_trace_command_runs_without_qt(tmp_path):
    """The GPU machine has no Qt: `softbody trace` must not import it."""
    import subprocess
    import sys

    out = tmp_path / "t.npz"
    code = (
        "import sys; from softbody.viewer.cli import main; "
        f"rc = main(['trace', '--out', {str(out)!r}, '--seconds', '0.3', '--rows', '5', "
        "'--cols', '5', '--scenario', 'hang']); "
        "assert 'PySide6' not in sys.modules and 'pyqtgraph' not in sys.modules; sys.exit(rc)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout and out.exists()
