"""The lab bench (issue 29): pyqtgraph panels beside the cloth's GL window. The plots are
checked against energies computed here from sim.positions and sim.velocities, the
parameter panel against Simulation.with_config, bit for bit."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from softbody import Config, Simulation
from softbody.viewer.controller import Controller

pytest.importorskip("pyqtgraph")
pytestmark = pytest.mark.viewer


def bits(a: np.ndarray) -> np.ndarray:
    return a.view(np.uint32)


def independent(sim) -> dict[str, float]:
    """Energies, largest strain and sag of a cloth with structural springs only, from
    its positions and velocities alone."""
    cfg = sim.config
    p = sim.positions.astype(np.float64)
    v = sim.velocities.astype(np.float64)
    kinetic = 0.5 * cfg.mass * float((v**2).sum())
    spring, largest = 0.0, -np.inf
    for r in range(cfg.rows):
        for c in range(cfg.cols):
            for rr, cc in ((r, c + 1), (r + 1, c)):
                if rr < cfg.rows and cc < cfg.cols:
                    length = float(np.hypot(*(p[rr, cc] - p[r, c])))
                    spring += 0.5 * cfg.spring_coeff * (length - cfg.rest_length) ** 2
                    largest = max(largest, length / cfg.rest_length - 1.0)
    g = cfg.gravity if sim.gravity_enabled else 0.0
    return {
        "kinetic": kinetic,
        "spring": spring,
        "gravitational": cfg.mass * g * float(p[..., 1].sum()),
        "largest_strain": largest,
        "sag": -float(p[..., 1].min()),
    }


@pytest.fixture
def make_bench(gl_env, qtbot, tmp_path):
    import softbody

    if "cpu" not in softbody.available_backends():
        pytest.skip("the CPU engine (softbody._core) is not built")
    from softbody.viewer.labbench import LabBench
    from softbody.viewer.window import ViewerWindow

    benches = []

    def make(cfg=None, substeps=10, panels=True):
        sim = Simulation(cfg or Config(rows=8, cols=8), backend="cpu")
        win = ViewerWindow(Controller(sim, substeps=substeps), gl_renderer=gl_env.renderer)
        bench = LabBench(win, panels=panels, output_dir=tmp_path)
        benches.append(bench)
        bench.resize_cloth(480, 360)
        bench.show()
        qtbot.waitExposed(bench)
        qtbot.waitUntil(lambda: win.frames_drawn > 0, timeout=5000)
        return bench

    yield make
    for bench in benches:
        bench.close()
    # Kept until the session ends: a closed bench collected later, in the middle of the
    # next window's GL set-up, left that window's context not current (a shader failed
    # to link); deleting it outright frees the GL window under its Python wrapper.
    _CLOSED.extend(benches)


_CLOSED: list = []


def test_the_plots_show_the_energies_strain_and_sag_of_the_cloth(make_bench):
    bench = make_bench()
    win, ctl = bench.cloth_window, bench.controller
    expected = []
    for _ in range(12):
        win.advance_frame()
        bench.refresh()
        expected.append(independent(ctl.sim))
    t, _ = bench.plots.curves["kinetic"].getData()  # (t = 0 too, from the first frame)
    np.testing.assert_allclose(t[-12:], [0.1 * (i + 1) for i in range(12)], rtol=1e-9)
    for column in ("kinetic", "spring", "gravitational", "largest_strain", "sag"):
        y = bench.plots.curves[column].getData()[1][-12:]
        want = [e[column] for e in expected]
        np.testing.assert_allclose(y, want, rtol=1e-6, atol=1e-9, err_msg=column)
    assert expected[-1]["kinetic"] > 0 and expected[-1]["spring"] > 0  # it moved
    edges, counts = bench.plots.histogram.getData()
    assert counts.sum() == 2 * 8 * 7  # every spring once
    ctl.reset()  # R: the history starts over
    win.advance_frame()
    bench.refresh()
    assert len(bench.history) == 1


def test_pausing_holds_the_plots_and_they_export_as_csv_and_png(make_bench, tmp_path):
    bench = make_bench()
    win = bench.cloth_window
    for _ in range(3):
        win.advance_frame()
        bench.refresh()
    n = len(bench.history)
    bench.plots.pause_button.click()
    for _ in range(3):
        win.advance_frame()
        bench.refresh()
    assert len(bench.history) == n  # paused: no new samples
    bench.plots.pause_button.click()
    win.advance_frame()
    bench.refresh()
    assert len(bench.history) == n + 1
    rows = list(csv.reader(bench.plots.save_csv(tmp_path / "p.csv").open()))
    assert rows[0] == ["t (s)", "kinetic (J)", "spring (J)", "gravitational (J)"] + [
        "largest_strain",
        "sag (m)",
    ]
    assert len(rows) == n + 2 and float(rows[-1][0]) == pytest.approx(bench.controller.sim.time)
    png = bench.plots.save_png(tmp_path / "p.png")
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(
    ("name", "value", "field"),
    [
        ("spring_coeff", 12.5, {"spring_coeff": 12.5}),
        ("damping_coeff", 0.05, {"damping_coeff": 0.05}),
        ("mass", 0.02, {"mass": 0.02}),
        ("dt", 0.005, {"dt": 0.005}),
        ("gravity", 3.0, {"gravity": 3.0}),
        ("wind_x", 2.0, {"wind_velocity": (2.0, 0.0)}),
        ("wind_drag", 0.01, {"wind_drag": 0.01}),
        ("tear_strain", 0.9, {"tear_strain": 0.9}),
    ],
)
def test_a_panel_change_is_bit_for_bit_with_config(make_bench, name, value, field):
    bench = make_bench()
    win, ctl = bench.cloth_window, bench.controller
    twin = Simulation(ctl.sim.config, backend="cpu")
    for _ in range(5):
        win.advance_frame()
    twin.step(50)
    bench.parameters.set_value(name, value)
    assert bench.parameters.status.text() == ""
    twin = twin.with_config(twin.config.replace(**field))
    assert ctl.sim.config == twin.config
    for _ in range(5):
        win.advance_frame()
    twin.step(50)
    assert ctl.sim.step_count == twin.step_count == 100
    np.testing.assert_array_equal(bits(ctl.sim.positions), bits(twin.positions))
    np.testing.assert_array_equal(bits(ctl.sim.velocities), bits(twin.velocities))


def test_switches_in_the_panel_do_what_their_keys_do(make_bench):
    bench = make_bench()
    ctl, panel = bench.controller, bench.parameters
    panel.set_value("gravity_enabled", False)
    assert ctl.sim.gravity_enabled is False
    panel.set_value("external_magnitude", 0.05)
    assert ctl.sim.external_magnitude == 0.05 and ctl.wind == 0.05
    panel.set_value("pin", "top")
    assert ctl.pin_label == "top" and ctl.sim.pinned[0].all()
    ctl.toggle_gravity()  # a key changes it: the panel follows
    bench.refresh()
    assert panel.value("gravity_enabled") is True


def test_an_unstable_choice_is_refused_with_the_reason_and_springs_back(make_bench):
    bench = make_bench()
    ctl, panel = bench.controller, bench.parameters
    sim = ctl.sim
    panel.set_value("dt", 0.5)
    assert ctl.sim is sim and sim.config.dt == 0.01
    assert panel.value("dt") == 0.01
    text = panel.status.text()
    assert "not changed" in text and "lower spring_coeff or dt" in text


def test_e_shows_and_hides_the_panels(make_bench, qtbot):
    from PySide6.QtCore import Qt

    bench = make_bench(panels=False)
    assert not bench.panels_shown
    qtbot.keyClick(bench.cloth_window, Qt.Key.Key_E)
    assert bench.panels_shown and "panels shown" in bench.controller.message
    qtbot.keyClick(bench.cloth_window, Qt.Key.Key_E)
    assert not bench.panels_shown


def test_view_shows_the_panels_unless_told_and_record_only_when_told():
    from softbody import cli

    parser = cli.build_parser()
    assert parser.parse_args(["view"]).panels is True
    assert parser.parse_args(["view", "--no-panels"]).panels is False
    assert parser.parse_args(["record", "--out", "x.mp4", "--panels"]).panels is True
    assert parser.parse_args(["record", "--out", "x.mp4"]).panels is False
    assert not hasattr(parser.parse_args(["trace", "--out", "x.npz"]), "panels")


def test_the_history_scrolls_over_its_span_and_refuses_a_bad_one():
    from softbody import ConfigError
    from softbody.viewer.history import History

    with pytest.raises(ConfigError, match=r"span=-1 .*simulated seconds > 0"):
        History(span=-1)
    history = History(span=1.0)
    sim = Simulation(Config(rows=4, cols=4), backend="cpu")
    for _ in range(30):
        sim.step(10)
        assert history.sample(sim)
    assert not history.sample(sim)  # the same time twice: one sample
    t = history.column("t")
    assert t[-1] - t[0] <= 1.0 + 1e-9 and t[-1] == pytest.approx(3.0)
