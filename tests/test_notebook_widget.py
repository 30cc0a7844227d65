"""The live widget: its Python side alone, then in a real JupyterLab with headless Chromium
(the cloth appears, runs in real time, a drag pulls the grabbed point, G stops gravity,
widget.pause() from another cell stops it)."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
import softbody
from softbody import Config, ConfigError, Simulation

pytest.importorskip("anywidget", reason="anywidget not installed (pip install softbody[notebook])")

from browser import CANVAS_PIXELS_JS, chrome  # noqa: E402
from notebook_server import (  # noqa: E402
    jupyter_lab,
    open_notebook,
    run_cell,
    state,
    wait_for,
    widget_of,
    write_notebook,
)

GRID = 32
STATE = "arguments[0].querySelector('.softbody-state').dataset"  # the widget's, in the page


class Sent(list):
    """What the widget sent to its page (frames), kept instead of sent."""

    def __call__(self, content, buffers=None):
        self.append((content, buffers))


@pytest.fixture
def widget():
    w = softbody.show(Simulation(Config(rows=16, cols=16)))
    w.send = Sent()
    yield w
    w.close()


def test_sim_show_is_softbody_show():
    sim = Simulation(Config(rows=4, cols=4))
    w = sim.show(height=300)
    try:
        from softbody.notebook.widget import ClothWidget

        assert isinstance(w, ClothWidget) and w.sim is sim
    finally:
        w.close()


def test_bad_arguments_name_the_field():
    with pytest.raises(ConfigError, match="sim.*softbody.Simulation"):
        softbody.show("not a simulation")
    with pytest.raises(ConfigError, match=r"height.*\[120, 4000\]"):
        softbody.show(Simulation(Config(rows=4, cols=4)), height=50)
    with pytest.raises(ConfigError, match="renderer.*auto, webgl2, webgl, 2d"):
        softbody.show(Simulation(Config(rows=4, cols=4)), renderer="vulkan")


def test_no_page_no_stepping_and_frames_follow_the_page(widget):
    time.sleep(0.3)
    assert widget.sim.step_count == 0 and not widget.send  # nobody watches: it waits
    widget._on_msg(widget, {"type": "view", "id": "a", "fps": 20, "received": 0}, [])
    time.sleep(0.5)
    assert widget.sim.step_count > 0
    frames = [c for c, _ in widget.send if c["type"] == "frame"]
    # at most the page's 20 frames/s, and a few ahead of the 0 it has received
    assert 1 <= len(frames) <= 8, len(frames)
    content, buffers = widget.send[-1]
    positions = np.frombuffer(bytes(buffers[0]), np.float32).reshape(16, 16, 2)  # no JSON
    assert positions[0, 15, 0] == pytest.approx(15.0, abs=0.1)  # the pinned top right corner
    assert content["t"] > 0 and content["rows"] == content["cols"] == 16
    assert len(bytes(buffers[1])) == 16 * 16  # the pin mask, one byte a point
    label, auto, compress = content["legend"]  # the blue end: min(scale, 100%)
    assert auto and compress in (label, "100%")


def test_a_still_cloth_is_sent_once_a_second(widget):
    widget.pause()
    widget._on_msg(widget, {"type": "view", "id": "a", "fps": 30, "received": 0}, [])
    time.sleep(0.5)
    assert len(widget.send) == 1  # paused: the first frame, then nothing new to show
    widget._on_msg(widget, {"type": "key", "key": "g"}, [])  # ...until something changes
    time.sleep(0.3)
    assert len(widget.send) == 2 and widget.send[-1][0]["gravity"] is False


def test_keys_and_python_controls(widget):
    widget._on_msg(widget, {"type": "key", "key": "G"}, [])
    assert widget.sim.gravity_enabled is False
    widget._on_msg(widget, {"type": "key", "key": "p"}, [])
    assert widget.controller.pin_label == "top"
    widget._on_msg(widget, {"type": "grab", "x": 15.0, "y": -15.0, "radius": 1.0}, [])
    assert (widget.controller.grab.row, widget.controller.grab.col) == (15, 15)
    widget._on_msg(widget, {"type": "drag", "x": "nan", "y": 3}, [])  # junk: 0, not NaN
    assert widget.controller.grab.target == (0.0, 3.0)
    widget._on_msg(widget, {"type": "release"}, [])
    assert widget.controller.grab is None
    widget.pause()
    assert widget.paused
    widget.resume()
    assert not widget.paused
    widget.close()
    assert not widget.running


NOTEBOOK = [
    f"import softbody\nsim = softbody.Simulation(softbody.Config(rows={GRID}, cols={GRID}))\n"
    "w = softbody.show(sim, height=440)\nw",
    "w.pause()",
]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    write_notebook(root / "cloth.ipynb", NOTEBOOK)
    with jupyter_lab(root) as url:
        driver = chrome()
        try:
            open_notebook(driver, url, "cloth.ipynb")
            run_cell(driver, 0)
            yield driver, widget_of(driver)
        finally:
            driver.quit()


@pytest.mark.browser
@pytest.mark.slow
def test_the_cloth_appears_and_runs_in_real_time(lab):
    driver, el = lab
    stage = el.find_element("css selector", ".stage")
    pixels = driver.execute_script(CANVAS_PIXELS_JS, stage)
    assert 0.01 < pixels["lit"] / pixels["total"] < 0.6, pixels["lit"]
    time.sleep(1.0)  # past the start
    a = state(el)
    time.sleep(3.0)
    b = state(el)
    simulated = float(b["t"]) - float(a["t"])
    wall = float(b["wall"]) - float(a["wall"])  # the kernel's clock when each frame left
    assert wall > 2.5
    assert abs(simulated / wall - 1.0) < 0.10, (simulated, wall)
    assert float(b["fps"]) > 0


def _click_far_from_cloth(driver, stage) -> None:
    """Focus the drawing (for keys) with a click in its bottom left corner, where no
    point is (it grabs nothing)."""
    from selenium.webdriver.common.action_chains import ActionChains

    w, h = stage.size["width"], stage.size["height"]
    ActionChains(driver).move_to_element_with_offset(
        stage, -int(w * 0.45), int(h * 0.45)
    ).click().perform()


@pytest.mark.browser
@pytest.mark.slow
def test_a_drag_pulls_the_grabbed_point_towards_the_pointer(lab):
    from selenium.webdriver.common.action_chains import ActionChains

    driver, el = lab
    stage = el.find_element("css selector", ".stage")
    # Space first, so the press lands on the point (a swinging cloth's points move
    # several pixels between asking where one is and pressing there); Space again,
    # holding it, lets the pull act.
    _click_far_from_cloth(driver, stage)
    ActionChains(driver).send_keys(" ").perform()
    wait_for(driver, f"return {STATE}.paused === '1'", 10, el)
    row, col = GRID - 1, GRID // 2  # the bottom edge's middle point
    point = driver.execute_script(
        "return arguments[0].softbodyPoint(arguments[1], arguments[2])", el, row, col
    )
    rect = driver.execute_script("return arguments[0].getBoundingClientRect().toJSON()", stage)
    # ActionChains offsets are from the element's centre
    dx = point["page"][0] - (rect["left"] + rect["width"] / 2)
    dy = point["page"][1] - (rect["top"] + rect["height"] / 2)
    chain = ActionChains(driver, duration=50).move_to_element_with_offset(
        stage, round(dx), round(dy)
    )
    chain.click_and_hold().send_keys(" ")
    for _ in range(6):
        chain.move_by_offset(-25, -12)  # up and to the left, 150 px by 72 px
    chain.perform()
    try:
        wait_for(driver, f"return {STATE}.grabTarget && {STATE}.paused === '0'", 10, el)
        time.sleep(1.5)  # the pull acts
        s = state(el)
        px, py = map(float, s["grabPoint"].split(","))
        tx, ty = map(float, s["grabTarget"].split(","))
        sx, sy = point["world"]
        start_gap = math.hypot(tx - sx, ty - sy)
        assert start_gap > 3.0  # metres: the pointer went well away from the point
        assert math.hypot(tx - px, ty - py) < 0.5 * start_gap, (point, s)
        shots = os.environ.get("SOFTBODY_SCREENSHOTS")
        if shots:
            driver.save_screenshot(str(Path(shots) / "widget.png"))
    finally:
        ActionChains(driver).release().perform()
    wait_for(driver, f"return !{STATE}.grabTarget", 10, el)


@pytest.mark.browser
@pytest.mark.slow
def test_g_stops_gravity_and_pause_from_another_cell(lab):
    from selenium.webdriver.common.action_chains import ActionChains

    driver, el = lab
    stage = el.find_element("css selector", ".stage")
    assert state(el)["gravity"] == "on"
    _click_far_from_cloth(driver, stage)
    ActionChains(driver).send_keys("g").perform()
    wait_for(driver, f"return {STATE}.gravity === 'off'", 10, el)
    assert "gravity off" in el.find_element("css selector", ".readout").text
    # B is the viewer's next engine; in JupyterLab's command mode it would insert a cell
    cells = "return window.jupyterapp.shell.currentWidget.content.widgets.length"
    before = driver.execute_script(cells)
    ActionChains(driver).send_keys("b").perform()
    time.sleep(0.5)
    assert driver.execute_script(cells) == before, "JupyterLab took the widget's key"
    run_cell(driver, 1)  # w.pause()
    wait_for(driver, f"return {STATE}.paused === '1'", 20, el)
    t = state(el)["t"]
    time.sleep(0.5)
    assert state(el)["t"] == t
