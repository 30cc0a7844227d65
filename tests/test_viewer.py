"""The viewer: CLI options, the controller behind the keys and mouse, pacing, the
readout, the colours, and the Qt window.

Tests marked ``viewer`` open real OpenGL windows; they need a display (``xvfb-run``)
and an OpenGL 3.3 driver (Mesa's llvmpipe is enough) and are skipped, with the reason,
where either is missing. The others need neither.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pytest
import softbody
from softbody import (
    PIN_MODES,
    Config,
    ConfigError,
    Simulation,
    SoftbodyError,
    grid,
    machine,
    stability,
)
from softbody.viewer import cli as viewer_cli
from softbody.viewer import measures, terms
from softbody.viewer.colours import (
    BACKGROUND,
    NEUTRAL_COLOUR,
    PLAIN_COLOUR,
    SCALE_LADDER,
    StrainScale,
    sample_strains,
    strain_colours,
)
from softbody.viewer.controller import Controller, FrameSource
from softbody.viewer.environment import ViewerUnavailableError, check_environment
from softbody.viewer.framerate import FrameMeter, SlidingWindow
from softbody.viewer.geometry import line_stride, nearest_point, spring_indices
from softbody.viewer.pacing import SUBSTEP_LADDER, Pacer, video_steps
from softbody.viewer.readout import amount, live_readout, video_readout

needs_cpu = pytest.mark.skipif(
    "cpu" not in softbody.available_backends(),
    reason="the CPU engine (softbody._core) is not built",
)


def rgb255(colour) -> np.ndarray:
    return np.round(np.asarray(colour[:3]) * 255).astype(int)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


# --- CLI ------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="softbody")
    viewer_cli.register(parser.add_subparsers(dest="command"))
    return parser


def _sub(command: str) -> argparse.ArgumentParser:
    return _parser()._subparsers._group_actions[0].choices[command]


def test_cli_has_an_option_for_every_config_field():
    for command in ("view", "record", "trace"):
        dests = {a.dest for a in _sub(command)._actions}
        assert set(Config.field_names()) <= dests, command
        assert {"backend", "threads", "substeps"} <= dests


def test_no_private_option_in_any_help():
    for command in ("view", "record", "trace"):
        text = _sub(command).format_help()
        assert "---" not in text and "rest-follows" not in text, command
        assert "exit status: 0 done, 1 failed" in text


def test_cli_builds_the_config_and_keeps_defaults_for_unset_fields():
    args = _parser().parse_args(
        "view --rows 12 --spring-coeff 12.5 --no-gravity-enabled --pin top --seed 7 "
        "--substeps 3 --threads 2".split()
    )
    cfg = viewer_cli.config_from_args(args)
    assert cfg == Config(rows=12, spring_coeff=12.5, gravity_enabled=False, pin="top", seed=7)
    assert (args.substeps, args.threads, args.backend) == (3, 2, "cpu")
    assert args.func is viewer_cli.run_view
    assert _parser().parse_args(["view"]).substeps is None  # real time by default


def test_cli_record_needs_out_and_rejects_bad_values(capsys):
    parser = _parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["record"])
    with pytest.raises(SystemExit):
        parser.parse_args(["record", "--out", "x.mp4", "--pin", "sideways"])
    args = parser.parse_args(["record", "--out", "x.avi"])
    assert args.func(args) == 2
    assert ".mp4, .gif" in capsys.readouterr().err
    args = parser.parse_args(["record", "--out", "x.mp4", "--size", "321x240"])
    assert args.func(args) == 2
    assert "even" in capsys.readouterr().err


def test_no_display_is_a_clear_error(monkeypatch):
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("QT_QPA_PLATFORM", "xcb")
    with pytest.raises(ViewerUnavailableError, match="xvfb-run"):
        check_environment()


# --- options that used to misbehave ------------------------------------------------
@needs_cpu
def test_an_unstable_grab_stiffness_is_refused_with_its_range(capsys):
    sim = Simulation(Config(rows=4, cols=4), backend="cpu")
    with pytest.raises(ConfigError, match=r"grab_stiffness=1000000000000.0 .*\[0, 800\) N/m"):
        Controller(sim, grab_stiffness=1e12)
    assert Controller(sim, grab_stiffness=799.0).grab_stiffness == 799.0
    for command in (["trace", "--out", "t.npz"], ["view"], ["record", "--out", "x.mp4"]):
        code = viewer_cli.main([*command, "--grab-stiffness", "1e12"])  # before any window
        assert code == 2, command
        err = capsys.readouterr().err
        assert "grab_stiffness" in err and "stability limit" in err and "Traceback" not in err


@needs_cpu
def test_a_frame_that_fails_stops_once_instead_of_raising_every_frame():
    sim = Simulation(Config(rows=6, cols=6, gravity_enabled=False), backend="cpu")
    ctl = Controller(sim, substeps=3, grab_stiffness=700.0)
    ctl.grab_point(5, 5, target=(1e29, 0.0))  # k (target - p) is past the API's force bound
    assert ctl.advance() == 0  # no exception
    assert ctl.paused and ctl.grab is None and "STOPPED" in ctl.message
    assert ctl.advance() == 0 and "R to reset" in ctl.message
    ctl.reset()
    assert not ctl.paused and ctl.advance() == 3


def test_stability_condition_and_advice_name_the_right_direction():
    over_damped = Config(damping_coeff=5.0)
    advice = stability.divergence_advice(over_damped)
    assert "damping_coeff·dt/mass = 5 " in advice
    assert "lower damping_coeff or dt, or raise mass" in advice
    assert "raise damping" not in advice
    stiff = Config(spring_coeff=1e6, dt=0.1)
    assert "lower spring_coeff or dt, or raise mass" in stability.divergence_advice(stiff)
    assert stability.stability_warning(Config()) is None
    assert stability.stability_warning(over_damped) is not None
    assert stability.max_grab_stiffness(Config()) == pytest.approx(800.0)


@needs_cpu
@pytest.mark.parametrize(("damping", "diverges"), [(3.0, False), (3.9, True), (5.0, True)])
def test_the_damping_limit_is_where_the_engine_diverges(damping, diverges):
    """c dt/m + K dt^2/(2m) < 4 (K = 4 spring_coeff relaxed): 3.0 + 0.2 holds, 3.9 + 0.2 not."""
    sim = Simulation(Config(rows=16, cols=16, damping_coeff=damping), backend="cpu")
    ctl = Controller(sim, substeps=100)
    for _ in range(30):
        ctl.advance()
    assert bool(ctl.diverged) == diverges
    if diverges:
        assert "lower damping_coeff" in ctl.message


def test_thread_counts_far_beyond_the_cores_warn(monkeypatch, capsys):
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert machine.threads_warning(None) is None
    assert machine.threads_warning(8) is None
    text = machine.threads_warning(999)
    assert "threads=999 on 2 cores" in text and "slower" in text
    args = _parser().parse_args(["trace", "--out", "x.txt", "--threads", "999"])
    assert args.func(args) == 2  # the bad --out stops it, after the warning
    assert "warning: threads=999 on 2 cores" in capsys.readouterr().err


# --- geometry and colours -------------------------------------------------------
def test_spring_index_lists_put_the_strain_vertex_last():
    h, v = spring_indices(3, 4)
    assert len(h) == 2 * 3 * 3 and len(v) == 2 * 2 * 4
    assert list(h[:4]) == [1, 0, 2, 1]  # (q, p): p, whose right neighbour is q, is last
    assert list(v[:2]) == [4, 0]
    assert (h.reshape(-1, 2)[:, 0] - h.reshape(-1, 2)[:, 1] == 1).all()
    assert (v.reshape(-1, 2)[:, 0] - v.reshape(-1, 2)[:, 1] == 4).all()


def test_strided_index_lists_and_the_stride_rule():
    h, v = spring_indices(7, 9, row_stride=3, col_stride=4)
    rows_drawn = sorted({int(i) // 9 for i in h})
    cols_drawn = sorted({int(i) % 9 for i in v})
    assert rows_drawn == [0, 3, 6] and cols_drawn == [0, 4, 8]
    assert len(h) == 2 * 3 * 8 and len(v) == 2 * 3 * 6  # each drawn line is whole
    assert line_stride(5.0, 3.0, 1) == 1  # lines 5 px apart: every spring
    assert line_stride(1.4, 3.0, 1) == 3  # 1.4 px: every 3rd (4.2 px)
    assert line_stride(1.2, 3.0, 3) == 3  # 3.6 px: no change, no flicker
    assert line_stride(0.5, 3.0, 3) == 6


def test_strain_colours_span_blue_grey_red():
    c = strain_colours(np.array([-5.0, 0.0, 5.0]))
    assert c[0, 2] > c[0, 0] and c[2, 0] > c[2, 2]  # compressed blue, stretched red
    np.testing.assert_allclose(c[1, :3], NEUTRAL_COLOUR)


def test_the_auto_strain_scale_follows_the_cloth_on_the_1_2_5_ladder():
    scale = StrainScale()
    rng = np.random.default_rng(0)
    big = rng.uniform(0.0, 0.8, 10_000)  # a large hanging cloth: springs up to +80%
    assert scale.update(big) == 1.0  # the ladder step above the 98th percentile (0.78)
    assert np.mean(np.abs(big) >= scale.value) < 0.02  # almost nothing saturates
    assert scale.update(big * 0.6) == 1.0  # while it moves the scale only grows
    assert scale.update(big * 0.04, settled=True) == 0.05  # settled: the step above, kept
    assert scale.label() == "5%" and scale.auto and scale.settled
    assert scale.update(big) == 0.05 and "fixed once settled" in scale.mode()
    scale.restart()
    assert scale.value == 0.5 and not scale.settled
    assert set(SCALE_LADDER) >= {0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0}
    fixed = StrainScale(0.1)
    assert fixed.update(big) == 0.1 and not fixed.auto
    with pytest.raises(ConfigError, match="strain_scale"):
        StrainScale(-1.0)


def test_strain_samples_measure_the_springs():
    cfg = Config(rows=100, cols=90)
    pos = grid.rest_positions(cfg)
    pos[:, :, 0] *= 1.5  # horizontal springs 50% longer, vertical unchanged
    s = sample_strains(pos, cfg.rest_length)
    assert len(s) < 2 * 100 * 90 / 2  # a subset
    assert np.isclose(s.max(), 0.5) and np.isclose(s.min(), 0.0)


def test_nearest_point_within_radius():
    pos = grid.rest_positions(Config(rows=4, cols=5))
    assert nearest_point(pos, 2.2, -1.1, 0.5) == (1, 2)
    assert nearest_point(pos, 2.5, -1.5, 0.3) is None


# --- pacing and meters (no Qt) ---------------------------------------------------
def test_the_pacer_follows_the_wall_clock_at_any_frame_rate():
    clock = FakeClock()
    pacer = Pacer(0.01, clock=clock)
    steps = 0
    for gap in [0.007] * 300 + [0.031] * 100:  # 143 FPS, then 32 FPS
        clock.t += gap
        steps += pacer.steps_for_frame()
    wall = 1 / 60 + 299 * 0.007 + 100 * 0.031  # the first frame counts as 1/60 s
    assert abs(steps * 0.01 - wall) <= 0.01
    pacer.faster()
    assert pacer.time_scale == 2.0
    clock.t += 1.0 / 60
    assert pacer.steps_for_frame() in (3, 4)  # 2 x 16.7 ms of 10 ms steps
    pacer.more_substeps(current=3)
    assert pacer.substeps == 4 and not pacer.real_time
    assert pacer.steps_for_frame() == 4
    pacer.follow_real_time()
    assert pacer.real_time and pacer.time_scale == 1.0


def test_the_pacer_drops_what_the_engine_cannot_keep_up_with():
    clock = FakeClock()
    pacer = Pacer(0.01, clock=clock, max_steps=5)
    pacer.steps_for_frame()
    clock.t += 0.2  # 20 steps owed, 5 allowed
    assert pacer.steps_for_frame() == 5 and pacer.limited
    clock.t += 0.01
    assert pacer.steps_for_frame() <= 2  # the backlog was dropped, not carried
    pacer.ran(10, 0.5)  # 50 ms a step: the physics budget allows one per frame
    clock.t += 0.1
    assert pacer.steps_for_frame() == 1


def test_video_steps_play_in_real_time_exactly():
    steps = [video_steps(i, 30.0, 0.01) for i in range(300)]
    assert sum(steps) == 1000 and set(steps) == {3, 4}  # 10 s of 10 ms steps
    assert sum(video_steps(i, 30.0, 0.01, time_scale=4) for i in range(30)) == 400


def test_the_frame_meter_counts_frames_and_spans():
    clock = FakeClock()
    meter = FrameMeter(clock=clock)
    meter.start_span()
    for _ in range(50):
        clock.t += 0.02
        meter.frame(physics=0.004, scene=0.001, paint=0.01)
    span = meter.span()
    assert span.frames == 50 and span.fps == pytest.approx(50.0)
    assert span.phase_ms["paint"] == pytest.approx(10.0)
    assert span.other_ms == pytest.approx(5.0)
    assert meter.rate == pytest.approx(50.0)
    w = SlidingWindow(clock=clock)
    w.add(10, 0.5)
    w.add(30, 0.5)
    assert w.ratio == 40.0


# --- controller (the keys' and mouse's actions, no Qt) --------------------------
@needs_cpu
def test_controller_keys_do_what_they_say():
    sim = Simulation(Config(rows=6, cols=6), backend="cpu")
    ctl = Controller(sim, substeps=4)
    assert isinstance(ctl, FrameSource)
    assert ctl.advance() == 4 and sim.step_count == 4

    ctl.toggle_gravity()
    assert sim.gravity_enabled is False
    ctl.toggle_gravity()
    assert sim.gravity_enabled is True

    ctl.toggle_pause()
    assert ctl.advance() == 0 and sim.step_count == 4
    ctl.toggle_pause()

    modes = [ctl.cycle_pin_mode() for _ in PIN_MODES]
    assert modes == [*PIN_MODES[1:], PIN_MODES[0]]
    ctl.cycle_pin_mode()
    np.testing.assert_array_equal(sim.pinned, grid.pin_mask(6, 6, "top"))

    ctl.toggle_wind()
    assert sim.external_magnitude == ctl.wind > 0
    ctl.toggle_wind()
    assert sim.external_magnitude == 0

    ctl.more_substeps()
    assert ctl.substeps == 5
    for _ in range(100):
        ctl.fewer_substeps()
    assert ctl.substeps == 1
    for _ in range(100):
        ctl.more_substeps()
    assert ctl.substeps == SUBSTEP_LADDER[-1]
    ctl.real_time()
    assert ctl.pacer.real_time
    ctl.faster()
    assert ctl.pacer.time_scale == 2.0 and "2×" in ctl.message

    ctl.advance()
    ctl.reset()
    assert sim.step_count == 0 and not ctl.paused
    np.testing.assert_array_equal(sim.positions, grid.rest_positions(sim.config))
    np.testing.assert_array_equal(sim.pinned, grid.pin_mask(6, 6, "corners"))


@needs_cpu
def test_pin_mode_top_holds_the_top_row_straight_at_rest():
    sim = Simulation(Config(rows=10, cols=12), backend="cpu")
    ctl = Controller(sim, substeps=50)
    for _ in range(6):
        ctl.advance()  # hanging from the corners: the top row sags
    rest = grid.rest_positions(sim.config)
    assert np.abs(sim.positions[0] - rest[0]).max() > 0.5
    ctl.set_pin_mode("top")
    for _ in range(4):
        ctl.advance()
    np.testing.assert_array_equal(sim.positions[0], rest[0])  # straight, where it began
    np.testing.assert_array_equal(sim.velocities[0], 0.0)
    assert sim.positions[1:, :, 1].max() < 0  # the rest hangs below it


@needs_cpu
def test_pin_mode_none_lets_it_fall_and_pinning_catches_it():
    sim = Simulation(Config(rows=8, cols=8), backend="cpu")
    ctl = Controller(sim, substeps=100)
    ctl.set_pin_mode("none")
    for _ in range(5):
        ctl.advance()
    assert not sim.pinned.any() and sim.positions[..., 1].max() < -10  # falling
    ctl.set_pin_mode("corners")
    rest = grid.rest_positions(sim.config)
    pos = sim.positions
    np.testing.assert_array_equal(pos[0, [0, -1]], rest[0, [0, -1]])
    assert not sim.velocities.any()  # caught at rest, not still falling
    assert np.abs(pos - rest).max() < 8  # the whole cloth came back with its pins
    ctl.advance()
    assert np.isfinite(sim.positions).all()


@needs_cpu
def test_controller_grab_pulls_toward_the_cursor_and_release_clears_the_force():
    sim = Simulation(Config(rows=8, cols=8, gravity_enabled=False), backend="cpu")
    ctl = Controller(sim, substeps=5)
    start = sim.positions[7, 3].copy()
    assert ctl.grab_at(float(start[0]) + 0.1, float(start[1]), radius=0.5)
    assert (ctl.grab.row, ctl.grab.col) == (7, 3)
    target = (float(start[0]) + 2.0, float(start[1]) - 2.0)
    ctl.drag_to(*target)
    for _ in range(10):
        ctl.advance()
    moved = sim.positions[7, 3]
    assert np.hypot(*(moved - target)) < 0.5 * np.hypot(*(start - target))
    f = sim.forces[7, 3]  # k_grab (target - p) from the position before the last step
    assert f.any() and np.hypot(*f) <= ctl.grab_stiffness * np.hypot(*(start - target))
    assert np.count_nonzero(sim.forces.any(axis=-1)) == 1
    ctl.release()
    assert ctl.grab is None and not sim.forces.any()


@needs_cpu
def test_controller_right_click_pins_and_unpins():
    sim = Simulation(Config(rows=5, cols=5), backend="cpu")
    ctl = Controller(sim)
    assert ctl.toggle_pin_at(2.0, -2.0, radius=0.3) == (2, 2)
    assert sim.pinned[2, 2]
    ctl.toggle_pin_at(2.0, -2.0, radius=0.3)
    assert not sim.pinned[2, 2]
    assert ctl.toggle_pin_at(2.5, -2.5, radius=0.3) is None


@needs_cpu
def test_controller_survives_divergence_and_reset_recovers():
    cfg = Config(rows=6, cols=6, spring_coeff=1e6, dt=0.1)  # far past the stability limit
    sim = Simulation(cfg, backend="cpu")
    ctl = Controller(sim, substeps=50)
    for _ in range(20):
        ctl.advance()
        if ctl.diverged:
            break
    assert ctl.diverged and ctl.paused
    assert "DIVERGED" in ctl.message and "R to reset" in ctl.message
    assert "lower spring_coeff" in ctl.message
    assert np.isfinite(sim.positions).all()
    assert ctl.advance() == 0
    ctl.reset()
    assert ctl.diverged is None and sim.step_count == 0


@needs_cpu
def test_controller_backend_switch_cycles_or_says_why_not():
    sim = Simulation(Config(rows=4, cols=4), backend="cpu")
    ctl = Controller(sim)
    backends = softbody.available_backends()
    if len(backends) > 1:  # cpu -> cuda -> cuda-fast -> cpu, the state carried each time
        sim.step(3)
        before = sim.positions
        seen = []
        for _ in backends:
            assert ctl.switch_backend()
            seen.append(ctl.sim.backend)
            assert ctl.sim.step_count == 3
        assert seen == [*backends[1:], backends[0]]
        np.testing.assert_array_equal(ctl.sim.positions, before)
    else:
        assert not ctl.switch_backend()
        assert ctl.sim is sim
        assert "CUDA backend not available" in ctl.message


# --- the readout's words (no Qt) --------------------------------------------------
@needs_cpu
def test_the_readout_says_what_runs_how_fast_and_what_colours_mean():
    sim = Simulation(Config(rows=8, cols=6), backend="cpu", threads=2)
    ctl = Controller(sim)
    for _ in range(5):
        ctl.advance()
    r = live_readout(ctl, fps=59.6, sim_rate=1.0, strain=StrainScale())
    text = "\n".join(r.lines)
    for part in (
        "CPU engine, 2 threads on ",
        "grid 8×6",
        "1.0× real time",
        "60 frames/s",
        "of 10 ms per frame",
        "without drawing, the engine simulates ",
        "point updates/s",
        "gravity on",
        "pins: corners",
        "H: help",
    ):
        assert part in text, part
    assert r.legend is not None and len(r.lines) <= 6
    ctl.toggle_pause()
    ctl.advance()
    text = "\n".join(live_readout(ctl, 0.0, 0.0, StrainScale()).lines)
    assert "paused" in text and "physics idle" in text  # not a stale rate
    capacity = ctl.measure_speed()  # one long step(): what per-frame calls hide
    assert capacity > 0 and ctl.engine_speed == capacity
    text = "\n".join(live_readout(ctl, 0.0, 0.0, StrainScale()).lines)
    assert f"({amount(capacity * 48)} point updates/s)" in text  # a capacity, kept
    assert "ms per frame" not in text  # nothing runs while paused
    ctl.toggle_pause()
    ctl.advance(4)
    video = "\n".join(video_readout(ctl, sim.time, StrainScale()).lines)
    assert "CPU engine" in video and "plays at 1.0× real time" in video
    for absent in ("H: help", "frames/s", "FPS", "pins:"):
        assert absent not in video, absent


# --- the Qt window --------------------------------------------------------------
def frame_of(win) -> np.ndarray:
    return win.grab_frame().astype(int)


def pixel_near(win, frame, x, y, colour, radius=1, tol=12) -> bool:
    """Whether a pixel within radius of world (x, y) has this colour (per channel)."""
    scale = frame.shape[1] / win.width()
    px, py = win.world_to_screen(x, y)
    cx, cy = int(px * scale), int(py * scale)
    patch = frame[cy - radius : cy + radius + 1, cx - radius : cx + radius + 1]
    return bool((np.abs(patch - rgb255(colour)).max(axis=-1) <= tol).any())


def spring_midpoints(sim, which):
    pos = sim.positions
    if which == "h":
        return 0.5 * (pos[:, :-1] + pos[:, 1:]).reshape(-1, 2)
    return 0.5 * (pos[:-1, :] + pos[1:, :]).reshape(-1, 2)


@pytest.mark.viewer
def test_window_draws_springs_where_they_are_and_background_elsewhere(make_window):
    win = make_window(Config(rows=8, cols=8, gravity_enabled=False))
    win.controller.colour_by_strain = False
    win.sync_scene()
    frame = frame_of(win)
    sim = win.controller.sim
    rows = sim.shape[0]
    # springs of the lower rows (the readout box covers none of them)
    h = spring_midpoints(sim, "h").reshape(rows, -1, 2)[3:].reshape(-1, 2)
    v = spring_midpoints(sim, "v").reshape(rows - 1, -1, 2)[3:].reshape(-1, 2)
    for x, y in np.concatenate([h, v]):
        assert pixel_near(win, frame, x, y, PLAIN_COLOUR), (x, y)
    # the middle of every lower cell and well outside the cloth: background
    for r in range(3, rows - 1):
        for c in range(sim.shape[1] - 1):
            assert pixel_near(win, frame, c + 0.5, -r - 0.5, BACKGROUND, radius=0, tol=3)
    h_img, w_img = frame.shape[:2]
    assert (np.abs(frame[h_img - 3, w_img // 2] - rgb255(BACKGROUND)) <= 3).all()
    # the readout is burnt into the framebuffer: light text in the top-left box
    assert (frame[8:40, 8:300] > 200).all(axis=-1).any()


@pytest.mark.viewer
def test_springs_are_coloured_by_their_strain(make_window):
    win = make_window(Config(rows=8, cols=8, gravity_enabled=False), strain_scale=0.5)
    sim = win.controller.sim
    pos = grid.rest_positions(sim.config)
    pos[:, :, 0] *= 1.3  # horizontal springs +30%
    pos[:, :, 1] *= 0.7  # vertical springs -30%
    sim.set_state(pos)
    win.controller.paused = True
    win.sync_scene()
    frame = frame_of(win)
    stretched, compressed = strain_colours(np.array([0.3, -0.3]), 0.5)
    rows = sim.shape[0]
    h = spring_midpoints(sim, "h").reshape(rows, -1, 2)[3:].reshape(-1, 2)
    v = spring_midpoints(sim, "v").reshape(rows - 1, -1, 2)[3:].reshape(-1, 2)
    assert all(pixel_near(win, frame, x, y, stretched) for x, y in h)
    assert all(pixel_near(win, frame, x, y, compressed) for x, y in v)
    assert not pixel_near(win, frame, *h[0], compressed)
    # C switches to the plain colour
    from PySide6.QtCore import Qt

    win.keyPressEvent(_key(Qt.Key.Key_C))
    frame = frame_of(win)
    assert all(pixel_near(win, frame, x, y, PLAIN_COLOUR) for x, y in h)


@pytest.mark.viewer
def test_the_auto_scale_keeps_a_strongly_stretched_cloth_readable(make_window):
    """Springs stretched by 80% are not all saturated red: the scale moves to 100%."""
    win = make_window(Config(rows=8, cols=8, gravity_enabled=False))
    sim = win.controller.sim
    pos = grid.rest_positions(sim.config)
    pos[:, :, 0] *= 1.8
    sim.set_state(pos)
    win.controller.paused = True
    win.sync_scene()
    assert win.stage.strain.value == 1.0
    assert "+100%  (auto, grows with the cloth)" in _legend_text(win)
    frame = frame_of(win)
    rows = sim.shape[0]
    h = spring_midpoints(sim, "h").reshape(rows, -1, 2)[3:].reshape(-1, 2)
    expected, saturated = strain_colours(np.array([0.8, 1.0]), 1.0)
    assert all(pixel_near(win, frame, x, y, expected) for x, y in h)
    assert not pixel_near(win, frame, *h[0], saturated, tol=4)


def _legend_text(win) -> str:
    r = win.stage.readout()
    return f"+{r.legend.label()}  ({r.legend.mode()})"


def _key(key):
    from PySide6 import QtCore, QtGui

    return QtGui.QKeyEvent(QtCore.QEvent.Type.KeyPress, key, QtCore.Qt.KeyboardModifier.NoModifier)


@pytest.mark.viewer
def test_real_time_pacing_keeps_simulated_time_with_the_wall_clock(make_window, qtbot):
    win = make_window(Config(rows=32, cols=32), substeps=None)
    win.start()
    qtbot.waitUntil(lambda: win.frames_drawn >= 10, timeout=10_000)
    sim = win.controller.sim
    t_sim, t_wall = sim.time, time.perf_counter()
    qtbot.wait(3000)
    sim_s, wall_s = sim.time - t_sim, time.perf_counter() - t_wall
    win.stop()
    assert abs(sim_s - wall_s) <= 0.1 * wall_s, (sim_s, wall_s)
    assert "1.0× real time" in "\n".join(win.readout_text())


@pytest.mark.viewer
def test_keys(make_window, qtbot, tmp_path):
    from PySide6.QtCore import Qt

    win = make_window(Config(rows=8, cols=8), substeps=4)
    ctl = win.controller
    sim = ctl.sim

    qtbot.keyClick(win, Qt.Key.Key_G)
    assert ctl.sim.gravity_enabled is False
    qtbot.keyClick(win, Qt.Key.Key_G)
    assert ctl.sim.gravity_enabled is True

    win.advance_frame()
    assert sim.step_count == 4
    qtbot.keyClick(win, Qt.Key.Key_Space)
    assert ctl.paused
    win.advance_frame()
    assert sim.step_count == 4
    qtbot.keyClick(win, Qt.Key.Key_Space)
    win.advance_frame()
    assert sim.step_count == 8

    qtbot.keyClick(win, Qt.Key.Key_Plus)
    assert ctl.substeps == 5
    qtbot.keyClick(win, Qt.Key.Key_Equal)  # + without shift
    assert ctl.substeps == 6
    qtbot.keyClick(win, Qt.Key.Key_Minus)
    qtbot.keyClick(win, Qt.Key.Key_Minus)
    assert ctl.substeps == 4
    qtbot.keyClick(win, Qt.Key.Key_T)
    assert ctl.pacer.real_time
    qtbot.keyClick(win, Qt.Key.Key_BracketRight)
    assert ctl.pacer.time_scale == 2.0
    qtbot.keyClick(win, Qt.Key.Key_BracketLeft)
    qtbot.keyClick(win, Qt.Key.Key_BracketLeft)
    assert ctl.pacer.time_scale == 0.5

    for mode in (*PIN_MODES[1:], PIN_MODES[0]):
        qtbot.keyClick(win, Qt.Key.Key_P)
        np.testing.assert_array_equal(sim.pinned, grid.pin_mask(8, 8, mode))
        assert f"pins: {mode}" in " ".join(win.readout_text())

    qtbot.keyClick(win, Qt.Key.Key_W)
    assert sim.external_magnitude > 0
    qtbot.keyClick(win, Qt.Key.Key_W)
    assert sim.external_magnitude == 0

    qtbot.keyClick(win, Qt.Key.Key_R)
    assert sim.step_count == 0
    np.testing.assert_array_equal(sim.positions, grid.rest_positions(sim.config))

    qtbot.keyClick(win, Qt.Key.Key_H)
    assert ctl.show_help
    qtbot.keyClick(win, Qt.Key.Key_H)
    assert not ctl.show_help

    qtbot.keyClick(win, Qt.Key.Key_S)
    shots = list(tmp_path.glob("softbody-*.png"))
    assert len(shots) == 1 and shots[0].stat().st_size > 1000

    qtbot.keyClick(win, Qt.Key.Key_B)
    if "cuda" not in softbody.available_backends():
        assert ctl.sim.backend == "cpu"
        assert any("CUDA backend not available" in line for line in win.readout_text())


@pytest.mark.viewer
def test_readout_shows_the_state_and_scales_with_the_window(make_window, qtbot):
    win = make_window(Config(rows=8, cols=6), substeps=7)
    win.start()
    qtbot.waitUntil(lambda: win.frames_drawn >= 10, timeout=10_000)
    text = "\n".join(win.readout_text())
    for part in ("CPU engine", "threads", "grid 8×6", "7 steps", "frames/s", "gravity on"):
        assert part in text
    assert win.meter.rate > 0 and win.controller.engine_speed > 0
    win.controller.toggle_pause()
    win.sync_scene()
    assert "paused" in "\n".join(win.readout_text())
    win.stop()
    small = win.stage.text.readout(win.stage.readout(), 480, 400)
    large = win.stage.text.readout(win.stage.readout(), 1920, 1200)
    assert small.width() <= 480 - 16 and small.height() < 400 / 3  # a few lines, no wrap
    assert large.height() > 1.3 * small.height()  # the font grows with the window


@pytest.mark.viewer
def test_a_dense_cloth_draws_lines_no_closer_than_3_px_unless_asked(make_window, qtbot):
    from PySide6.QtCore import Qt

    win = make_window(Config(rows=160, cols=160), size=(320, 240))
    win.sync_scene()
    k = win.stage.strides[0]
    cell_px = 1 / win.world_per_pixel()
    assert k >= 2 and k * cell_px >= 3.0 > (k - 1) * cell_px
    assert any(f"every {k}th row" in line for line in win.readout_text())
    dense = (np.abs(frame_of(win) - rgb255(BACKGROUND)).max(axis=-1) > 30).mean()
    qtbot.keyClick(win, Qt.Key.Key_A)
    assert win.stage.strides == (1, 1) and win.stage.all_springs
    assert (np.abs(frame_of(win) - rgb255(BACKGROUND)).max(axis=-1) > 30).mean() > dense


@pytest.mark.viewer
def test_a_hanging_cloth_keeps_a_margin_to_the_bottom_edge(make_window):
    win = make_window(Config(rows=16, cols=16), size=(480, 400), substeps=50)
    for _ in range(40):
        win.advance_frame()
    ymin = win.controller.sim.positions[..., 1].min()
    gap_px = win.height() - win.world_to_screen(0.0, float(ymin))[1]
    assert gap_px >= 0.02 * win.height()


@pytest.mark.viewer
def test_mouse_drag_pulls_the_grabbed_point_and_release_lets_go(make_window, qtbot):
    from PySide6.QtCore import QPoint, Qt

    win = make_window(Config(rows=8, cols=8, gravity_enabled=False), substeps=5)
    sim = win.controller.sim
    r, c = 6, 2
    start = sim.positions[r, c].copy()
    press = QPoint(*(int(round(v)) for v in win.world_to_screen(*start)))
    qtbot.mousePress(win, Qt.MouseButton.LeftButton, pos=press)
    assert win.controller.grab is not None
    assert (win.controller.grab.row, win.controller.grab.col) == (r, c)

    drag = QPoint(press.x() + 120, press.y() + 60)
    qtbot.mouseMove(win, pos=drag)
    cursor = np.array(win.screen_to_world(drag.x(), drag.y()))
    assert np.allclose(win.controller.grab.target, cursor)
    for _ in range(15):
        win.advance_frame()
    moved = sim.positions[r, c]
    assert np.linalg.norm(moved - cursor) < 0.5 * np.linalg.norm(start - cursor)
    assert sim.forces[r, c].any()

    qtbot.mouseRelease(win, Qt.MouseButton.LeftButton, pos=drag)
    assert win.controller.grab is None
    assert not sim.forces.any()


@pytest.mark.viewer
def test_right_click_pins_and_unpins_the_point_under_the_cursor(make_window, qtbot):
    from PySide6.QtCore import QPoint, Qt

    win = make_window(Config(rows=8, cols=8, gravity_enabled=False))
    sim = win.controller.sim
    at = QPoint(*(int(round(v)) for v in win.world_to_screen(*sim.positions[5, 4])))
    qtbot.mouseClick(win, Qt.MouseButton.RightButton, pos=at)
    assert sim.pinned[5, 4]
    qtbot.mouseClick(win, Qt.MouseButton.RightButton, pos=at)
    assert not sim.pinned[5, 4]


@pytest.mark.viewer
def test_screen_and_world_coordinates_agree(make_window):
    win = make_window(size=(500, 300))
    for x, y in [(0.0, 0.0), (3.5, -2.25), (-10.0, 4.0)]:
        assert np.allclose(win.screen_to_world(*win.world_to_screen(x, y)), (x, y))
    left, right, bottom, top = win.world_rect()
    assert np.isclose((right - left) / (top - bottom), 500 / 300)  # one scale for x and y
    assert np.allclose(win.screen_to_world(0, 0), (left, top))


@pytest.mark.viewer
def test_divergence_pauses_the_window_with_a_message(make_window):
    win = make_window(Config(rows=6, cols=6, spring_coeff=1e6, dt=0.1), substeps=50)
    for _ in range(20):
        win.advance_frame()
    assert win.controller.paused
    assert any("DIVERGED" in line for line in win.readout_text())
    frame_of(win)  # still draws
    from PySide6.QtCore import Qt

    win.keyPressEvent(_key(Qt.Key.Key_R))
    assert win.controller.diverged is None


@pytest.mark.viewer
def test_interactive_recording_writes_the_frames_drawn(make_window, qtbot, tmp_path):
    import imageio.v3 as iio

    win = make_window(Config(rows=8, cols=8), size=(320, 240), substeps=None)
    out = tmp_path / "live.mp4"
    t0 = time.perf_counter()
    win.toggle_recording(out)
    win.start()
    qtbot.waitUntil(lambda: win.recorder.frames >= 30, timeout=20_000)
    win.stop()
    frames = win.recorder.frames
    wall = time.perf_counter() - t0
    win.toggle_recording()
    video = iio.imread(out, index=None)
    assert video.shape[0] == frames
    assert video.shape[1:] == (240, 320, 3)
    assert abs(frames / 30.0 - wall) < 0.25 * wall  # it plays in the time it took


@pytest.mark.viewer
def test_wheel_zooms_about_the_cursor_and_drag_on_empty_space_pans(make_window, qtbot):
    from PySide6 import QtCore, QtGui
    from PySide6.QtCore import QPoint, QPointF, Qt

    win = make_window(Config(rows=8, cols=8, gravity_enabled=False))
    at = QPointF(150.0, 300.0)
    before = win.screen_to_world(at.x(), at.y())
    half = win.camera.half_height
    wheel = QtGui.QWheelEvent(
        at,
        win.mapToGlobal(at),
        QPoint(0, 0),
        QPoint(0, 120),
        Qt.MouseButton.NoButton,
        Qt.KeyboardModifier.NoModifier,
        Qt.ScrollPhase.NoScrollPhase,
        False,
    )
    QtCore.QCoreApplication.sendEvent(win, wheel)
    assert win.camera.half_height < half  # zoomed in
    assert np.allclose(win.screen_to_world(at.x(), at.y()), before, atol=1e-9)
    assert not win.auto_fit

    empty = QPoint(5, win.height() - 5)  # no point near the bottom-left corner
    world = win.screen_to_world(empty.x(), empty.y())
    qtbot.mousePress(win, Qt.MouseButton.LeftButton, pos=empty)
    assert win.controller.grab is None
    qtbot.mouseMove(win, pos=QPoint(empty.x() + 40, empty.y() - 30))
    qtbot.mouseRelease(win, Qt.MouseButton.LeftButton, pos=QPoint(empty.x() + 40, empty.y() - 30))
    assert np.allclose(win.screen_to_world(empty.x() + 40, empty.y() - 30), world)

    qtbot.keyClick(win, Qt.Key.Key_F)  # fit the cloth again
    assert win.auto_fit
    left, right, bottom, top = win.world_rect()
    assert left < 0 and right > 7 and bottom < -7 and top > 0


@pytest.mark.viewer
def test_v_key_records_while_running(make_window, qtbot, tmp_path):
    import imageio.v3 as iio
    from PySide6.QtCore import Qt

    win = make_window(Config(rows=8, cols=8), size=(321, 241))  # odd: cropped to even
    win.start()
    qtbot.keyClick(win, Qt.Key.Key_V)
    assert win.recorder is not None
    qtbot.waitUntil(lambda: win.recorder.frames >= 5, timeout=20_000)
    qtbot.keyClick(win, Qt.Key.Key_V)
    win.stop()
    assert win.recorder is None
    videos = list(tmp_path.glob("softbody-*.mp4"))
    assert len(videos) == 1 and videos == [win.last_saved]
    video = iio.imread(videos[0], index=None)
    assert video.shape[0] >= 5 and video.shape[1:] == (240, 320, 3)


@pytest.mark.viewer
def test_everything_at_once_while_the_timer_runs(make_window, qtbot):
    """Keys, grabs and pins in quick succession with frames running: nothing raises."""
    from PySide6.QtCore import QPoint, Qt

    win = make_window(Config(rows=10, cols=10), substeps=3)
    win.start()
    keys = [
        Qt.Key.Key_W,
        Qt.Key.Key_P,
        Qt.Key.Key_Plus,
        Qt.Key.Key_G,
        Qt.Key.Key_C,
        Qt.Key.Key_H,
        Qt.Key.Key_Space,
        Qt.Key.Key_Space,
        Qt.Key.Key_Minus,
        Qt.Key.Key_BracketRight,
        Qt.Key.Key_P,
        Qt.Key.Key_F,
        Qt.Key.Key_B,
        Qt.Key.Key_H,
        Qt.Key.Key_T,
        Qt.Key.Key_R,
    ]
    for key in keys:
        qtbot.keyClick(win, key)
        qtbot.wait(15)
        pos = win.controller.sim.positions[9, 5]
        at = QPoint(*(int(round(v)) for v in win.world_to_screen(*pos)))
        qtbot.mousePress(win, Qt.MouseButton.LeftButton, pos=at)
        qtbot.mouseMove(win, pos=QPoint(at.x() - 20, at.y() + 10))
        qtbot.wait(15)
        qtbot.mouseRelease(win, Qt.MouseButton.LeftButton, pos=QPoint(at.x() - 20, at.y() + 10))
        qtbot.mouseClick(win, Qt.MouseButton.RightButton, pos=at)
    frames = win.frames_drawn
    qtbot.waitUntil(lambda: win.frames_drawn > frames + 3, timeout=10_000)
    win.stop()
    assert np.isfinite(win.controller.sim.positions).all()


def test_every_viewer_error_is_a_softbody_error():
    from softbody.viewer.recorder import RecordingError
    from softbody.viewer.trace import TraceDiverged

    for cls in (RecordingError, ViewerUnavailableError, TraceDiverged, ConfigError):
        assert issubclass(cls, SoftbodyError), cls


# --- shear and bend springs, tearing, wind, obstacles ---------------------------------
def test_the_command_line_takes_circles_and_the_wind_velocity():
    args = _parser().parse_args(
        "view --circles 1 -2 3 --circles 4 5 0.5 --wind-velocity 2 -1 --wind-drag 0.02 "
        "--floor -30 --tear-strain 0.4 --shear-coeff 2 --bend-coeff 1".split()
    )
    cfg = viewer_cli.config_from_args(args)
    assert cfg.circles == ((1.0, -2.0, 3.0), (4.0, 5.0, 0.5))
    assert cfg.wind_velocity == (2.0, -1.0) and cfg.wind_drag == 0.02
    assert (cfg.floor, cfg.tear_strain, cfg.shear_coeff, cfg.bend_coeff) == (-30, 0.4, 2, 1)
    scene = viewer_cli.config_from_args(_parser().parse_args("view --scene curtain".split()))
    assert scene.tear_strain and scene.circles and scene.shear_coeff
    given = _parser().parse_args("view --scene curtain --rows 20 --tear-strain 0.5".split())
    cfg = viewer_cli.config_from_args(given)
    assert (cfg.rows, cfg.cols, cfg.tear_strain) == (20, 64, 0.5)  # options win


def test_the_stability_bound_counts_shear_bend_and_wind_drag():
    plain = Config()
    both = Config(shear_coeff=5.0, bend_coeff=5.0, wind_drag=0.03)
    assert stability.point_stiffness(both) == 8 * 20.0
    assert stability.spring_term(both) == pytest.approx(2 * stability.spring_term(plain))
    assert stability.damping_term(both) == pytest.approx(2 * stability.damping_term(plain))
    assert stability.stability_warning(Config(spring_coeff=100.0)) is None
    warning = stability.stability_warning(Config(spring_coeff=100.0, bend_coeff=100.0))
    assert warning and "lower spring_coeff, shear_coeff, bend_coeff or dt" in warning


@needs_cpu
def test_the_default_grab_stays_stable_beside_shear_and_bend_springs():
    cfg = Config(rows=8, cols=8, spring_coeff=40.0, shear_coeff=20.0, bend_coeff=10.0)
    ctl = Controller(Simulation(cfg, backend="cpu"))
    assert stability.spring_term(cfg, ctl.grab_stiffness) < stability.STABILITY_LIMIT
    plain = Controller(Simulation(cfg.replace(shear_coeff=0.0, bend_coeff=0.0)))
    assert ctl.grab_stiffness < plain.grab_stiffness  # the slack the extras take


@needs_cpu
@pytest.mark.parametrize("tear", [0.3, 1.0])
def test_a_hard_pull_with_the_mouse_tears_the_cloth(tear):
    """The default grab spring, within the stability bound, tears springs stretched past
    the threshold once the cursor is a few spacings away (a hard, realistic drag)."""
    cfg = Config(rows=12, cols=12, pin="top", shear_coeff=3.0, bend_coeff=1.5, tear_strain=tear)
    for torn_expected, pull in ((False, 0.1), (True, 4.0)):
        ctl = Controller(Simulation(cfg, backend="cpu"), substeps=10)
        for _ in range(10):  # let it hang first
            ctl.advance()
        p = ctl.sim.positions[11, 6]
        ctl.grab_point(11, 6, target=(float(p[0]), float(p[1]) - pull * cfg.spacing))
        for _ in range(30):
            ctl.advance()
        assert not ctl.diverged
        assert (ctl.sim.broken_spring_count > 0) == torn_expected, (tear, pull)
    assert stability.spring_term(cfg, ctl.grab_stiffness) < stability.STABILITY_LIMIT


@needs_cpu
def test_keys_for_the_new_terms_change_the_config_and_keep_the_state():

    sim = Simulation(Config(rows=8, cols=10, pin="top"), backend="cpu")
    ctl = Controller(sim, substeps=7)
    ctl.advance()
    ctl.advance()
    pos, prev, steps = ctl.sim.positions, ctl.sim.previous_positions, ctl.sim.step_count

    springs = []
    for _ in range(4):  # K: none -> shear -> both -> bend -> none
        assert ctl.cycle_springs()
        springs.append((ctl.sim.config.shear_coeff > 0, ctl.sim.config.bend_coeff > 0))
    assert springs == [(True, False), (True, True), (False, True), (False, False)]
    assert ctl.sim is not sim and ctl.sim.step_count == steps  # a new engine, same state
    for now, then in ((ctl.sim.positions, pos), (ctl.sim.previous_positions, prev)):
        np.testing.assert_array_equal(now.view(np.uint32), then.view(np.uint32))
    ctl.cycle_springs()
    assert ctl.sim.config.shear_coeff == pytest.approx(terms.SHEAR_PER_SPRING * 10.0)
    assert "shear 2 N/m springs" in ctl.message
    ctl.sim.step(5)

    thresholds = []
    reference = max(measures.largest_strain(ctl.sim), terms.MIN_REFERENCE_STRAIN)
    for _ in range(len(terms.TEAR_FACTORS) + 1):  # X: off -> 3x the largest strain ... -> off
        assert ctl.cycle_tearing()
        thresholds.append(ctl.sim.config.tear_strain)
    assert thresholds == [*(f * reference for f in terms.TEAR_FACTORS), None]

    winds = []
    for _ in range(3):  # D: off -> blowing -> reversed -> off
        assert ctl.cycle_wind()
        winds.append((ctl.sim.config.wind_velocity, ctl.sim.config.wind_drag))
    (v, drag), (back, drag2), off = winds
    assert v[0] > 0 and drag > 0 and back == (-v[0], -v[1]) and drag2 == drag
    assert off == ((0.0, 0.0), 0.0)
    # the default wind's drag on a point at rest is its weight
    assert drag * v[0] == pytest.approx(sim.config.mass * sim.config.gravity)

    assert ctl.toggle_obstacles()  # none given: a ball under the cloth and a floor
    cfg = ctl.sim.config
    (_, y, r), lowest = cfg.circles[0], float(ctl.sim.positions[..., 1].min())
    assert y + r < lowest and cfg.floor < y - r
    assert ctl.toggle_obstacles() and not ctl.sim.config.circles and ctl.sim.config.floor is None
    assert ctl.toggle_obstacles() and ctl.sim.config.circles == cfg.circles  # the same back
    assert ctl.sim.step_count == steps + 5


@needs_cpu
def test_an_unstable_live_change_is_refused_and_changes_nothing():
    sim = Simulation(Config(rows=6, cols=6, spring_coeff=170.0), backend="cpu")
    ctl = Controller(sim)
    assert not ctl.cycle_springs()  # shear 34 N/m: 8·204·dt²/(2m)/2 + c·dt/m > 4
    assert ctl.sim is sim and sim.config.shear_coeff == 0
    assert "not changed" in ctl.message and "stability" in ctl.message


@needs_cpu
def test_tearing_switched_off_keeps_torn_springs_and_reset_mends_them():

    cfg = Config(rows=8, cols=9, pin="top", tear_strain=0.1)
    ctl = Controller(Simulation(cfg, backend="cpu"), substeps=10)
    p = ctl.sim.positions[7, 4]
    ctl.grab_point(7, 4, target=(float(p[0]), float(p[1]) - 5.0))
    for _ in range(20):
        ctl.advance()
    torn = ctl.sim.broken_spring_count
    assert torn > 0
    assert ctl.cycle_tearing()  # 3x the largest strain is past 10%: off, torn kept
    assert ctl.sim.config.tear_strain == terms.NO_NEW_TEARS
    assert ctl.sim.broken_spring_count == torn and "stay torn" in ctl.message
    assert "tearing off" in terms.describe(ctl.sim.config, torn)
    ctl.advance()
    assert ctl.sim.broken_spring_count == torn  # nothing more tears
    reference = max(measures.largest_strain(ctl.sim), terms.MIN_REFERENCE_STRAIN)
    assert ctl.cycle_tearing() and ctl.sim.config.tear_strain == 3 * reference
    ctl.reset()
    assert ctl.sim.broken_spring_count == 0 and ctl.sim.step_count == 0
    np.testing.assert_array_equal(ctl.sim.positions, grid.rest_positions(ctl.sim.config))


@needs_cpu
def test_the_readout_names_the_new_terms_and_counts_torn_springs():
    cfg = Config(
        rows=6,
        cols=6,
        shear_coeff=2.0,
        bend_coeff=1.0,
        tear_strain=0.3,
        wind_velocity=(4.0, 0.0),
        wind_drag=0.01,
        floor=-20.0,
        circles=((2.5, -9.0, 1.5),),
    )
    ctl = Controller(Simulation(cfg, backend="cpu"))
    text = "\n".join(live_readout(ctl, 30.0, 1.0, StrainScale(), torn=1234).lines)
    for part in (
        "shear 2 + bend 1 N/m springs",
        "tears past 30% strain: 1,234 springs torn",
        "wind 4 m/s →",
        "a ball and a floor at y = -20 m",
        "random force off",
    ):
        assert part in text, part
    video = "\n".join(video_readout(ctl, 1.0, StrainScale(), torn=7).lines)
    assert "7 springs torn" in video
    plain = Controller(Simulation(Config(rows=6, cols=6), backend="cpu"))
    assert "torn" not in "\n".join(live_readout(plain, 30.0, 1.0, StrainScale()).lines)


def test_shear_and_bend_index_lists_and_torn_springs_left_out():
    from softbody.viewer.geometry import FAMILY, family_indices

    rows, cols = 4, 5
    pairs = {n: family_indices(rows, cols, FAMILY[n]).reshape(-1, 2) for n in FAMILY}
    assert len(pairs["down-right"]) == len(pairs["down-left"]) == (rows - 1) * (cols - 1)
    assert len(pairs["two right"]) == rows * (cols - 2)
    assert len(pairs["two down"]) == (rows - 2) * cols
    for name, (dr, dc) in (("down-right", (1, 1)), ("down-left", (1, -1)), ("two down", (2, 0))):
        other, owner = pairs[name][:, 0].astype(int), pairs[name][:, 1].astype(int)
        assert ((other // cols - owner // cols) == dr).all()  # (q, p): the owner last
        assert ((other % cols - owner % cols) == dc).all()
    broken = np.zeros((rows, cols), np.uint8)
    broken[1, 2] = 1 | 8  # its right and down-left springs
    right = family_indices(rows, cols, FAMILY["right"], broken=broken).reshape(-1, 2)
    assert len(right) == rows * (cols - 1) - 1 and 7 not in set(right[:, 1])
    down_left = family_indices(rows, cols, FAMILY["down-left"], broken=broken).reshape(-1, 2)
    assert len(down_left) == (rows - 1) * (cols - 1) - 1
    assert len(family_indices(rows, cols, FAMILY["down"], broken=broken)) == 2 * 3 * 5


# --- the cloth terms in the window ------------------------------------------------------
def _drawn(win):
    win.sync_scene()
    frame = frame_of(win)
    return frame, win.stage.renderer.segments_drawn


@pytest.mark.viewer
def test_torn_springs_are_not_drawn(make_window):
    cfg = Config(rows=8, cols=8, gravity_enabled=False, tear_strain=0.5)
    win = make_window(cfg, substeps=1)
    ctl = win.controller
    ctl.colour_by_strain = False
    ctl.paused = True
    frame, before = _drawn(win)
    assert before == 2 * 8 * 7
    pos = grid.rest_positions(cfg)
    pos[5, 3, 0] += 0.9  # its left spring 1.9 long (strain 0.9), the right one 0.1
    ctl.sim.set_state(pos)
    ctl.paused = False
    ctl.advance(1)
    ctl.paused = True
    bits = ctl.sim.broken_springs
    torn = int(np.unpackbits(bits & 3).sum())
    assert bits[5, 2] & 1 and torn >= 1  # the stretched one tore
    frame, after = _drawn(win)
    assert after == before - torn
    p = ctl.sim.positions
    gap = 0.5 * (p[5, 2] + p[5, 3])
    assert pixel_near(win, frame, *gap, BACKGROUND, radius=0, tol=3)  # not drawn
    intact = 0.5 * (p[6, 2] + p[6, 3])
    assert pixel_near(win, frame, *intact, PLAIN_COLOUR)
    # nothing changed since: the lists stay as they are
    win.stage.renderer._family_lists["right"] = sentinel = np.zeros(0, np.uint32)
    _drawn(win)
    assert win.stage.renderer._family_lists["right"] is sentinel


@pytest.mark.viewer
def test_floor_and_circles_are_drawn_where_they_are_in_the_world(make_window):
    from softbody.viewer.colours import OBSTACLE_COLOUR, OBSTACLE_FILL

    ball = (12.0, -3.5, 2.5)
    cfg = Config(rows=8, cols=8, gravity_enabled=False, circles=(ball,), floor=-9.0)
    win = make_window(cfg, substeps=1)
    win.controller.paused = True
    frame, _ = _drawn(win)
    x, y, r = ball
    for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
        edge = (x + r * np.cos(a), y + r * np.sin(a))
        assert pixel_near(win, frame, *edge, OBSTACLE_COLOUR, radius=1), a
    assert pixel_near(win, frame, x, y, OBSTACLE_FILL, radius=0, tol=3)
    assert pixel_near(win, frame, x + 1.3 * r, y, BACKGROUND, radius=0, tol=3)
    left, right, _, _ = win.world_rect()
    for fx in np.linspace(left + 1, right - 1, 7):
        assert pixel_near(win, frame, fx, -9.0, OBSTACLE_COLOUR, radius=1), fx
        assert pixel_near(win, frame, fx, -9.3, OBSTACLE_FILL, radius=0, tol=3), fx
        assert pixel_near(win, frame, fx, -8.2, BACKGROUND, radius=0, tol=3), fx
    # O takes them away, and they are drawn no more
    win.keyPressEvent(_key(__import__("PySide6.QtCore").QtCore.Qt.Key.Key_O))
    frame, _ = _drawn(win)
    assert pixel_near(win, frame, x, y, BACKGROUND, radius=0, tol=3)
    assert pixel_near(win, frame, left + 1, -9.3, BACKGROUND, radius=0, tol=3)


@pytest.mark.viewer
def test_shear_springs_are_drawn_when_on_and_l_steps_what_is_drawn(make_window):
    from PySide6.QtCore import Qt
    from softbody.viewer.renderer import EXTRA_SPRING_DIM

    cfg = Config(rows=8, cols=8, gravity_enabled=False, shear_coeff=2.0, bend_coeff=1.0)
    win = make_window(cfg, substeps=1)
    ctl = win.controller
    ctl.colour_by_strain = False
    ctl.paused = True
    dim = np.asarray(PLAIN_COLOUR[:3]) * EXTRA_SPRING_DIM
    centres = [(c + 0.5, -r - 0.5) for r in range(3, 7) for c in range(7)]  # diagonals cross
    frame, shear_only = _drawn(win)
    assert shear_only == 2 * 8 * 7 + 2 * 7 * 7
    assert all(pixel_near(win, frame, x, y, dim, radius=1) for x, y in centres)
    win.keyPressEvent(_key(Qt.Key.Key_L))
    frame, with_bend = _drawn(win)
    assert with_bend == shear_only + 2 * 8 * 6
    win.keyPressEvent(_key(Qt.Key.Key_L))
    frame, structural = _drawn(win)
    assert structural == 2 * 8 * 7
    assert all(pixel_near(win, frame, x, y, BACKGROUND, radius=0, tol=3) for x, y in centres)
    assert "drawing no shear or bend springs" in " ".join(win.readout_text())


@pytest.mark.viewer
def test_the_new_keys_in_the_window_and_the_help(make_window, qtbot):
    from PySide6.QtCore import Qt

    win = make_window(Config(rows=8, cols=8, pin="top"), substeps=4)
    ctl = win.controller
    qtbot.keyClick(win, Qt.Key.Key_K)
    assert ctl.sim.config.shear_coeff > 0
    qtbot.keyClick(win, Qt.Key.Key_X)
    assert ctl.sim.config.tear_strain == pytest.approx(3 * terms.MIN_REFERENCE_STRAIN)
    assert "tears past 30% strain (the largest now " in "\n".join(win.readout_text())
    qtbot.keyClick(win, Qt.Key.Key_D)
    assert ctl.sim.config.wind_drag > 0
    qtbot.keyClick(win, Qt.Key.Key_O)
    assert ctl.sim.config.circles and ctl.sim.config.floor is not None
    win.advance_frame()
    assert ctl.sim.step_count == 4  # the new simulation runs on
    frame, segments = _drawn(win)
    assert segments == 2 * 8 * 7 + 2 * 7 * 7  # its shear springs are drawn
    qtbot.keyClick(win, Qt.Key.Key_H)
    help_text = "\n".join(__import__("softbody.viewer.readout").viewer.readout.help_lines(ctl))
    for key in ("K ", "L ", "X ", "D ", "O ", "pull hard to tear"):
        assert key in help_text, key
