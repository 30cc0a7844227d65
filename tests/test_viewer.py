"""The viewer: CLI options, the controller behind the keys and mouse, and the Qt window.

Tests marked ``viewer`` open real OpenGL windows; they need a display (``xvfb-run``)
and an OpenGL driver (Mesa's llvmpipe is enough) and are skipped, with the reason,
where either is missing. The others need neither.
"""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import softbody
from softbody import PIN_MODES, Config, Simulation, grid
from softbody.viewer import cli as viewer_cli
from softbody.viewer.controller import SUBSTEP_LADDER, Controller
from softbody.viewer.environment import ViewerUnavailableError, check_environment
from softbody.viewer.geometry import (
    BACKGROUND,
    NEUTRAL_COLOUR,
    PLAIN_COLOUR,
    SpringGeometry,
    nearest_point,
    strain_colours,
)

needs_cpu = pytest.mark.skipif(
    "cpu" not in softbody.available_backends(),
    reason="the CPU engine (softbody._core) is not built",
)


def rgb255(colour) -> np.ndarray:
    return np.round(np.asarray(colour[:3]) * 255).astype(int)


# --- CLI ------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="softbody")
    viewer_cli.register(parser.add_subparsers(dest="command"))
    return parser


def test_cli_has_an_option_for_every_config_field():
    parser = _parser()
    for command in ("view", "record"):
        sub = parser._subparsers._group_actions[0].choices[command]
        dests = {a.dest for a in sub._actions}
        assert set(Config.field_names()) <= dests, command
        assert {"backend", "threads", "substeps"} <= dests


def test_cli_builds_the_config_and_keeps_defaults_for_unset_fields():
    args = _parser().parse_args(
        [
            "view",
            "--rows",
            "12",
            "--spring-coeff",
            "12.5",
            "--no-gravity-enabled",
            "--pin",
            "top",
            "--seed",
            "7",
            "--substeps",
            "3",
            "--threads",
            "2",
        ]
    )
    cfg = viewer_cli.config_from_args(args)
    assert cfg == Config(rows=12, spring_coeff=12.5, gravity_enabled=False, pin="top", seed=7)
    assert (args.substeps, args.threads, args.backend) == (3, 2, "cpu")
    assert args.func is viewer_cli.run_view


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


# --- geometry -------------------------------------------------------------------
def test_spring_vertices_and_strain():
    cfg = Config(rows=3, cols=4)
    pos = grid.rest_positions(cfg)
    pos[:, :, 0] *= 1.5  # horizontal springs 50% longer, vertical unchanged
    g = SpringGeometry(3, 4, cfg.rest_length)
    verts = g.update(pos)
    assert verts.shape == (2 * g.n_springs, 2) and g.n_springs == 3 * 3 + 2 * 4
    np.testing.assert_array_equal(verts.reshape(-1, 2, 2), pos.reshape(-1, 2)[g.pairs])
    strain = g.update_strain().reshape(-1, 2)
    np.testing.assert_allclose(strain[:9], 0.5, rtol=1e-6)  # horizontal first
    np.testing.assert_allclose(strain[9:], 0.0, atol=1e-6)
    assert (strain[:, 0] == strain[:, 1]).all()


def test_strain_colours_span_blue_grey_red():
    c = strain_colours(np.array([-5.0, 0.0, 5.0]))
    assert c[0, 2] > c[0, 0] and c[2, 0] > c[2, 2]  # compressed blue, stretched red
    np.testing.assert_allclose(c[1, :3], NEUTRAL_COLOUR)


def test_nearest_point_within_radius():
    pos = grid.rest_positions(Config(rows=4, cols=5))
    assert nearest_point(pos, 2.2, -1.1, 0.5) == (1, 2)
    assert nearest_point(pos, 2.5, -1.5, 0.3) is None


# --- controller (the keys' and mouse's actions, no Qt) --------------------------
@needs_cpu
def test_controller_keys_do_what_they_say():
    sim = Simulation(Config(rows=6, cols=6), backend="cpu")
    ctl = Controller(sim, substeps=4)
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

    ctl.faster()
    assert ctl.substeps == 5
    for _ in range(100):
        ctl.slower()
    assert ctl.substeps == 1
    for _ in range(100):
        ctl.faster()
    assert ctl.substeps == SUBSTEP_LADDER[-1]

    ctl.advance()
    ctl.reset()
    assert sim.step_count == 0 and not ctl.paused
    np.testing.assert_array_equal(sim.positions, grid.rest_positions(sim.config))
    np.testing.assert_array_equal(sim.pinned, grid.pin_mask(6, 6, "corners"))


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


# --- the Qt window --------------------------------------------------------------
@pytest.fixture(scope="session")
def gl_env():
    from softbody.viewer import environment

    try:
        environment.application()
        return environment.check_opengl()
    except ViewerUnavailableError as exc:
        pytest.skip(f"the viewer cannot start here: {exc}")


@pytest.fixture
def make_window(gl_env, qtbot, tmp_path):
    if "cpu" not in softbody.available_backends():
        pytest.skip("the CPU engine (softbody._core) is not built")
    from softbody.viewer.window import ViewerWindow

    def make(cfg=None, size=(640, 480), substeps=10, **options):
        sim = Simulation(cfg or Config(rows=8, cols=8), backend="cpu")
        win = ViewerWindow(
            Controller(sim, substeps=substeps, **options),
            output_dir=tmp_path,
            gl_renderer=gl_env.renderer,
        )
        qtbot.addWidget(win)
        win.resize(*size)
        win.show()
        qtbot.waitExposed(win)
        return win

    return make


def frame_of(win) -> np.ndarray:
    from softbody.viewer.recorder import qimage_to_rgb

    return qimage_to_rgb(win.grabFramebuffer()).astype(int)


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
    win = make_window(Config(rows=8, cols=8, gravity_enabled=False))
    sim = win.controller.sim
    pos = grid.rest_positions(sim.config)
    pos[:, :, 0] *= 1.3  # horizontal springs +30%
    pos[:, :, 1] *= 0.7  # vertical springs -30%
    sim.set_state(pos)
    win.controller.paused = True
    win.sync_scene()
    frame = frame_of(win)
    stretched, compressed = strain_colours(np.array([0.3, -0.3]))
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


def _key(key):
    from PySide6 import QtCore, QtGui

    return QtGui.QKeyEvent(QtCore.QEvent.Type.KeyPress, key, QtCore.Qt.KeyboardModifier.NoModifier)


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

    for mode in (*PIN_MODES[1:], PIN_MODES[0]):
        qtbot.keyClick(win, Qt.Key.Key_P)
        np.testing.assert_array_equal(sim.pinned, grid.pin_mask(8, 8, mode))
        assert mode in " ".join(win.readout_text())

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
def test_readout_shows_the_state(make_window, qtbot):
    win = make_window(Config(rows=8, cols=6), substeps=7)
    win.start()
    qtbot.waitUntil(lambda: win.frames_drawn >= 10, timeout=10_000)
    text = "\n".join(win.readout_text())
    for part in (
        "backend cpu",
        "threads",
        "grid 8x6",
        "substeps/frame 7",
        "steps/s",
        "FPS",
        "gravity on",
    ):
        assert part in text
    assert win.fps_meter.rate > 0 and win.steps_meter.rate > 0
    win.controller.toggle_pause()
    assert "PAUSED" in "\n".join(win.readout_text())
    win.stop()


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

    win = make_window(Config(rows=8, cols=8), size=(320, 240))
    out = tmp_path / "live.mp4"
    win.toggle_recording(out)
    win.start()
    qtbot.waitUntil(lambda: win.recorder.frames >= 12, timeout=20_000)
    win.stop()
    frames = win.recorder.frames
    win.toggle_recording()
    video = iio.imread(out, index=None)
    assert video.shape[0] == frames
    assert video.shape[1:] == (240, 320, 3)


@pytest.mark.viewer
def test_wheel_zooms_about_the_cursor_and_drag_on_empty_space_pans(make_window, qtbot):
    from PySide6 import QtCore, QtGui
    from PySide6.QtCore import QPoint, QPointF, Qt

    win = make_window(Config(rows=8, cols=8, gravity_enabled=False))
    at = QPointF(150.0, 300.0)
    before = win.screen_to_world(at.x(), at.y())
    half = win.half_height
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
    assert win.half_height < half  # zoomed in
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
        Qt.Key.Key_P,
        Qt.Key.Key_F,
        Qt.Key.Key_B,
        Qt.Key.Key_H,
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
