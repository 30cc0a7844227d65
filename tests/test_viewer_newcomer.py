"""What a newcomer tripped over in the viewer and its commands (issue 29), one test per
item: each failed before its fix."""

from __future__ import annotations

import argparse

import pytest
import softbody
from softbody import Config, Simulation
from softbody import cli as main_cli
from softbody.viewer import cli as viewer_cli
from softbody.viewer.controller import Controller
from softbody.viewer.parameters import PARAMETERS

needs_cpu = pytest.mark.skipif(
    "cpu" not in softbody.available_backends(),
    reason="the CPU engine (softbody._core) is not built",
)


def _sub(command: str) -> argparse.ArgumentParser:
    parser = main_cli.build_parser()
    return parser._subparsers._group_actions[0].choices[command]


def _option_help(parser: argparse.ArgumentParser, dest: str) -> str:
    return next(a.help for a in parser._actions if a.dest == dest and a.help)


# --- 4. a diverged benchmark is a failure ---------------------------------------------
@pytest.mark.viewer
def test_a_diverged_frame_benchmark_exits_1_and_says_why(gl_env, capsys):
    if "cpu" not in softbody.available_backends():
        pytest.skip("the CPU engine (softbody._core) is not built")
    unstable = "--rows 6 --cols 6 --spring-coeff 1e6 --dt 0.1 --benchmark-frames 30".split()
    code = viewer_cli.main(["view", *unstable])
    out, err = capsys.readouterr()
    assert code == 1
    assert "DIVERGED" in err and "lower spring_coeff" in err
    assert "steps/s" not in out  # no frame rate of a run that stopped


# --- 5. the help texts ----------------------------------------------------------------
def test_every_config_option_says_what_it_means_and_its_unit():
    assert set(PARAMETERS) == set(Config.field_names())
    for command in ("view", "record", "trace"):
        parser = _sub(command)
        for name in Config.field_names():
            text = _option_help(parser, name)
            assert not text.startswith("default"), (command, name, text)
            assert PARAMETERS[name].meaning in text and "(default " in text
    view = _sub("view")
    assert "N/m" in _option_help(view, "spring_coeff")
    assert "(default 10)" in _option_help(view, "spring_coeff")
    assert "s (default 0.01)" in _option_help(view, "dt")
    assert "(default the spacing)" in _option_help(view, "rest_length")


def test_the_grab_limit_is_given_in_newtons_per_metre():
    text = _option_help(_sub("view"), "grab_stiffness")
    assert "800 N/m" in text and "diverges" in text
    assert "the integrator's limit" not in text


def test_the_random_force_is_not_called_wind(capsys):
    for command in ("view", "record", "trace"):
        text = _sub(command).format_help()
        assert "--random-force N" in text and "--wind N" not in text, command
        assert "--wind-velocity" in _option_help(_sub(command), "wind")
    args = main_cli.build_parser().parse_args(["view", "--random-force", "0.5"])
    assert args.wind == 0.5
    args = main_cli.build_parser().parse_args(["view", "--wind", "0.25"])  # the old name
    assert args.wind == 0.25


@needs_cpu
def test_the_demo_script_calls_its_random_force_so():
    from softbody.viewer.scenes import Scenario

    sim = Simulation(Config(rows=8, cols=8), backend="cpu")
    ctl = Controller(sim)
    ctl.message_seconds = float("inf")
    script = Scenario("demo", ctl, 600)
    captions = set()
    for i in range(600):
        script.before_frame(i)
        ctl.advance(3)
        captions.add(ctl.message)
    assert any(c.startswith("random force on") for c in captions)
    assert not any("random wind" in c for c in captions)


def test_demo_and_info_have_descriptions_and_trace_speaks_of_no_video():
    for command in ("demo", "info"):
        parser = _sub(command)
        assert parser.description and len(parser.description) > 40, command
        assert "exit status" in parser.format_help()
    demo = _sub("demo")
    for dest in ("rows", "cols", "backend", "threads", "seconds"):
        assert _option_help(demo, dest), dest
    trace = _sub("trace")
    for dest in ("seconds", "fps", "time_scale"):
        text = _option_help(trace, dest)
        assert "video" not in text.replace("the video filmed from it", ""), (dest, text)
    assert "length of the video" in _option_help(_sub("record"), "seconds")


@pytest.mark.parametrize("command", ["view", "record", "demo", "trace"])
def test_an_unknown_option_prints_the_commands_usage(command, capsys):
    out = ["--out", "x.mp4"] if command in ("record", "trace") else []
    with pytest.raises(SystemExit) as info:
        main_cli.main([command, *out, "--bogus"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert f"usage: softbody {command}" in err
    assert f"softbody {command}: error: unrecognized arguments: --bogus" in err


def test_an_unknown_option_of_a_nested_command_prints_that_commands_usage(capsys):
    with pytest.raises(SystemExit) as info:
        main_cli.main(["bench", "cpu", "--bogus"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: softbody bench cpu" in err and "unrecognized arguments: --bogus" in err


@needs_cpu
def test_demo_warns_of_far_more_threads_than_cores(monkeypatch, capsys):
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0, 1}, raising=False)
    code = main_cli.main("demo --rows 4 --cols 4 --seconds 0.05 --threads 12".split())
    assert code == 0
    assert "softbody demo: warning: threads=12 on 2 cores" in capsys.readouterr().err


# --- 1. tearing thresholds that mean something for the cloth on screen ---------------
@needs_cpu
def test_x_on_the_default_cloth_tears_nothing_until_it_is_pulled():
    from softbody.viewer import measures, terms

    ctl = Controller(Simulation(Config(), backend="cpu"), substeps=50)
    for _ in range(12):  # 6 s: the corner springs sit near 190% strain
        ctl.advance()
    largest = measures.largest_strain(ctl.sim)
    assert largest > 1.0  # past the fixed 100% that X used to set first
    thresholds = []
    for factor in terms.TEAR_FACTORS:
        assert ctl.cycle_tearing()
        thresholds.append(ctl.sim.config.tear_strain)
        assert f"{factor:g}× the largest now" in ctl.message
    assert thresholds == sorted(thresholds, reverse=True)
    assert min(thresholds) > largest
    for _ in range(4):  # 2 s more of hanging at the last, lowest step
        ctl.advance()
    assert ctl.sim.broken_spring_count == 0
    line = terms.describe(ctl.sim.config, 0, measures.largest_strain(ctl.sim))
    assert "(the largest now " in line and ": 0 springs torn" in line
    p = ctl.sim.positions[-1, 0]  # the mouse pulls the bottom-left corner hard
    ctl.grab_point(31, 0, target=(float(p[0]) - 60.0, float(p[1]) - 60.0))
    for _ in range(6):
        ctl.advance()
    assert ctl.sim.broken_spring_count > 0
    assert ctl.cycle_tearing() and ctl.sim.config.tear_strain == terms.NO_NEW_TEARS


# --- 2. a strain scale that keeps its meaning ----------------------------------------
@needs_cpu
def test_the_auto_strain_scale_keeps_its_meaning_through_hang_pins_and_divergence():
    from softbody.viewer.colours import StrainScale
    from softbody.viewer.stage import Stage

    ctl = Controller(Simulation(Config(), backend="cpu"), substeps=10)
    stage = Stage(ctl)
    legends = []

    def frames(n):
        for _ in range(n):
            ctl.advance()
            stage.sync(refresh=True)  # a readout refresh every 0.1 s simulated
            s = stage.strain  # (main's legend was symmetric and had no mode)
            compress = getattr(s, "compress_label", s.label)()
            legends.append((compress, s.label(), getattr(s, "mode", lambda: "")()))

    frames(150)  # 15 s: falls, hangs, settles
    ctl.set_pin_mode("top")
    frames(50)
    ctl.sim = ctl.sim.with_config(ctl.sim.config.replace(spring_coeff=1e6))  # unstable
    frames(30)
    assert ctl.diverged
    stretch = [float(label.rstrip("%")) for _, label, _ in legends]
    assert stretch[0] >= 50  # not ±0.01% on the first frame
    assert len(set(stretch)) <= 2  # grows once, then stays (was 0.01, 20, 50, 100, 500, 5000)
    assert stretch == sorted(stretch) and max(stretch) <= 100
    assert all(float(c.rstrip("%")) <= 100 for c, _, _ in legends)  # no -500% compression
    assert legends[-1][2] == "auto, fixed once settled"
    assert legends[0][2] == "auto, grows with the cloth"
    assert StrainScale(3.0).compress_label() == "100%"  # one-sided above 100%
    ctl.reset()
    stage.sync(refresh=True)
    assert stage.strain.mode() == "auto, grows with the cloth"  # R: it follows anew


# --- 3. the view keeps the cloth and its obstacles -------------------------------------
def _inside(rect, b) -> bool:
    left, right, bottom, top = rect
    return left <= b[0] and b[1] <= right and bottom <= b[2] and b[3] <= top


def _cloth(win):
    from softbody.viewer.geometry import bounds

    return bounds(win.controller.sim.positions)


@pytest.mark.viewer
def test_a_cloth_falling_free_stays_in_view_and_f_follows_it_again(make_window, qtbot):
    from PySide6.QtCore import Qt

    win = make_window(Config(rows=8, cols=8), substeps=50)
    win.controller.set_pin_mode("none")
    before = win.camera.half_height
    for _ in range(20):  # 10 s of falling: about 30 m
        win.advance_frame()
        assert _inside(win.world_rect(), _cloth(win))
    assert win.camera.half_height == pytest.approx(before)  # slid, not zoomed out
    win.sync_scene()
    assert not any("out of view" in line for line in win.readout_text())
    win.camera.pan_pixels(0, 400)  # the user drags the view away
    win.stage.auto_fit = False
    for _ in range(10):
        win.advance_frame()
    win.sync_scene()  # the readout now, not as of its last refresh
    assert any("F follows it again" in line for line in win.readout_text())
    for _ in range(2):  # F, then more falling: it stays followed, not fitted once
        qtbot.keyClick(win, Qt.Key.Key_F)
        for _ in range(10):
            win.advance_frame()
        assert _inside(win.world_rect(), _cloth(win))


@pytest.mark.viewer
def test_obstacles_are_framed_whole_and_f_fits_them_too(make_window, qtbot):
    from PySide6.QtCore import Qt

    win = make_window(Config(), size=(640, 480), substeps=50)
    for _ in range(12):  # 6 s: hanging
        win.advance_frame()
    qtbot.keyClick(win, Qt.Key.Key_O)  # a ball under the cloth and a floor below it
    win.advance_frame()
    cfg = win.controller.sim.config
    (x, y, r), floor = cfg.circles[0], cfg.floor
    assert _inside(win.world_rect(), (x - r, x + r, floor, y + r))  # ball whole, floor seen
    win.camera.zoom_at(320, 240, 0.3)  # zoomed in on the cloth
    win.stage.auto_fit = False
    qtbot.keyClick(win, Qt.Key.Key_F)
    assert _inside(win.world_rect(), (x - r, x + r, floor, y + r))
    assert _inside(win.world_rect(), _cloth(win))


@needs_cpu
def test_obstacles_back_on_never_cut_through_the_cloth():
    from softbody.viewer import terms

    ctl = Controller(Simulation(Config(rows=12, cols=12), backend="cpu"), substeps=50)
    assert ctl.toggle_obstacles()  # a ball under the cloth
    ball = ctl.sim.config.circles
    for _ in range(6):
        ctl.advance()
    assert ctl.toggle_obstacles()  # off: the cloth sags on through where the ball was
    for _ in range(20):
        ctl.advance()
    assert terms.cuts_cloth(ctl.sim.positions, ball, None)  # the old ball would cut it
    assert ctl.toggle_obstacles()
    cfg = ctl.sim.config
    assert cfg.circles and cfg.circles != ball and "under the cloth" in ctl.message
    assert not terms.cuts_cloth(ctl.sim.positions, cfg.circles, cfg.floor)


# --- 6. the readout --------------------------------------------------------------------
@needs_cpu
def test_the_readout_speaks_of_whole_steps_and_simulated_seconds_per_second():
    from softbody.viewer.colours import StrainScale
    from softbody.viewer.readout import live_readout

    ctl = Controller(Simulation(Config(rows=8, cols=8), backend="cpu"))
    ctl.advance()
    ctl.sustained_speed = 105_300.0  # steps/s of the physics alone
    text = "\n".join(live_readout(ctl, fps=122.0, sim_rate=1.0, strain=StrainScale()).lines)
    assert "a 10 ms step every 1.2 frames" in text  # not "0.82 steps of 10 ms per frame"
    assert "without drawing, the engine simulates 1,053 s per second" in text
    assert "× real time (" not in text  # the old "engine alone: 1,053× real time (...)"
    text = "\n".join(live_readout(ctl, fps=30.0, sim_rate=1.0, strain=StrainScale()).lines)
    assert "3.3 steps of 10 ms per frame" in text


@needs_cpu
def test_c_says_what_it_did_and_replaces_the_last_message():
    ctl = Controller(Simulation(Config(rows=4, cols=4), backend="cpu"))
    ctl.notify("CUDA backend not available: a long reason\nover two lines")
    ctl.toggle_colour()
    assert ctl.message.startswith("springs drawn plain") and "CUDA" not in ctl.message
    ctl.toggle_colour()
    assert ctl.message.startswith("springs coloured by strain")


@pytest.mark.viewer
def test_at_480x400_the_help_does_not_cover_the_readout(make_window):
    win = make_window(Config(rows=8, cols=8), size=(480, 400))
    win.controller.toggle_help()
    win.sync_scene()
    (readout, rx, ry), (help_box, hx, hy) = win.stage.overlays(480, 400)
    assert hy >= ry + readout.height() or hx >= rx + readout.width()  # apart
    assert hy + help_box.height() <= 400 + 2  # and on screen


@pytest.mark.viewer
def test_recording_reads_back_only_the_frames_the_video_keeps(make_window, qtbot, tmp_path):
    win = make_window(Config(rows=8, cols=8), substeps=1)
    reads = []
    read_rgb = win.stage.renderer.read_rgb
    win.stage.renderer.read_rgb = lambda *a, **k: (reads.append(1), read_rgb(*a, **k))
    win.toggle_recording(tmp_path / "rec.mp4")
    drawn = win.frames_drawn
    win.start()
    qtbot.wait(1500)
    win.stop()
    drawn = win.frames_drawn - drawn
    frames = win.recorder.frames
    win.toggle_recording()
    assert frames >= 30  # 1.5 s at 30 fps, the wall clock's frames all there
    assert len(reads) <= frames + 2
    assert drawn > len(reads) or drawn <= frames + 2  # at most one read per video frame


@pytest.mark.viewer
def test_v_encodes_off_the_gui_thread_so_a_slow_encoder_does_not_stop_the_window(
    make_window, qtbot, tmp_path, monkeypatch
):
    """V made every recorded frame wait for H.264 on the GUI thread (6 FPS, 0.78x real
    time): an encoder taking half a second a frame then all but stopped the window."""
    import threading
    import time

    import imageio.v3 as iio
    from PySide6.QtCore import Qt
    from softbody.viewer.recorder import VideoWriter

    release, threads = threading.Event(), []
    add = VideoWriter.add
    slow_until = []  # 6 s after the first frame: longer than the wait below, not forever

    def slow_add(self, frame):
        threads.append(threading.current_thread())
        slow_until[:] = slow_until or [time.monotonic() + 6.0]
        if time.monotonic() < slow_until[0]:
            release.wait(timeout=0.5)  # half a second a frame until the test is done
        add(self, frame)

    monkeypatch.setattr(VideoWriter, "add", slow_add)
    win = make_window(Config(rows=8, cols=8), size=(320, 240), substeps=1)
    win.start()
    try:
        qtbot.keyClick(win, Qt.Key.Key_V)
        qtbot.waitUntil(lambda: len(threads) >= 1, timeout=5000)  # the encoder has a frame
        drawn = win.frames_drawn
        qtbot.waitUntil(lambda: win.frames_drawn >= drawn + 20, timeout=4000)  # drawing on
        recorder = win.recorder
    finally:
        release.set()
    qtbot.keyClick(win, Qt.Key.Key_V)  # stops: the frames queued are encoded first
    win.stop()
    assert win.recorder is None and threading.main_thread() not in threads
    video = iio.imread(win.last_saved, index=None)
    assert video.shape[0] == recorder.frames >= 2


# --- the buckled cells are the specification's model: the readout says so --------------
@needs_cpu
@pytest.mark.parametrize("shear", [0.0, 2.0])
def test_cells_inside_out_get_a_hint_naming_k_only_without_shear_springs(shear):
    from softbody.viewer import measures
    from softbody.viewer.stage import Stage

    ctl = Controller(Simulation(Config(shear_coeff=shear), backend="cpu"), substeps=10)
    stage = Stage(ctl)
    for _ in range(100):
        ctl.advance()
    ctl.set_pin_mode("top")  # the sagged top row pulled straight: cells fold over
    for _ in range(20):
        ctl.advance()
    assert measures.inverted_cells(ctl.sim.positions) > 0
    stage.sync(refresh=True)
    text = "\n".join(stage.readout().lines)
    hinted = "cells turned inside out" in text and "K adds shear springs" in text
    assert hinted == (shear == 0.0)
    assert "structural springs only" in text or shear


# --- 7. videos: the demo waits for a still cloth; captions fade; words a viewer reads ----
@needs_cpu
def test_the_demo_pulls_only_once_the_cloth_hangs_still_and_captions_fade():
    from softbody.viewer import measures
    from softbody.viewer.controller import MESSAGE_SECONDS, VideoClock
    from softbody.viewer.pacing import video_steps
    from softbody.viewer.scenes import Scenario

    fps, frames = 30.0, 900  # a 30 s video
    ctl = Controller(Simulation(Config(), backend="cpu"))
    ctl.clock = clock = VideoClock(fps)
    script = Scenario("demo", ctl, frames)
    shown: dict[str, list[int]] = {}
    speed_at_grab = None
    for i in range(frames):
        clock.frame = i
        script.before_frame(i)
        if ctl.grab is not None and speed_at_grab is None:
            speed_at_grab = measures.rms_speed(ctl.sim)
            assert measures.settled(ctl.sim)
        ctl.advance(video_steps(i, fps, ctl.sim.config.dt))
        if ctl.message:
            shown.setdefault(ctl.message, []).append(i)
    assert speed_at_grab is not None and speed_at_grab < 1.0  # main: 1.3 m/s at 5.8 s
    assert not any("still moving" in caption for caption in shown)
    for caption, seen in shown.items():  # none stays on past its few seconds
        assert len(seen) <= MESSAGE_SECONDS * fps + 1, caption
    assert ctl.message == ""  # the last one too, by the video's end
    grab = next(c for c in shown if c.startswith("the mouse pulls"))
    assert "k_grab" not in grab and "N per metre of stretch" in grab


@needs_cpu
def test_the_curtains_grab_marker_goes_once_its_point_tore_out():
    from softbody.viewer.controller import VideoClock
    from softbody.viewer.pacing import video_steps
    from softbody.viewer.scenes import Scenario, scene_config
    from softbody.viewer.stage import Stage

    ctl = Controller(Simulation(scene_config("curtain", {}), backend="cpu"))
    ctl.clock = clock = VideoClock(30.0)
    stage = Stage(ctl)
    script = Scenario("curtain", ctl, 90)
    marked = []
    for i in range(70):  # until just before the rod lets go (2.5 s)
        clock.frame = i
        script.before_frame(i)
        ctl.advance(video_steps(i, 30.0, ctl.sim.config.dt))
        stage.sync()
        marked.append((ctl.grab is not None, stage.grab_marker() is not None))
    assert (True, True) in marked  # marked while it pulls the cloth
    assert marked[-1] == (True, False)  # still held, its point out of the cloth: unmarked
