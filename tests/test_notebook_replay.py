"""The HTML replay (softbody export-html): packing, errors, and the page in Chromium."""

from __future__ import annotations

import base64
import json
import re
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from browser import CANVAS_PIXELS_JS, chrome
from softbody import Config, ConfigError, StateError
from softbody.notebook import export_html, packing
from softbody.viewer.options import ViewOptions
from softbody.viewer.trace import capture


@pytest.fixture(scope="module")
def trace(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "t.npz"
    capture(Config(rows=32, cols=32), out, ViewOptions(seconds=1.0, fps=30.0))
    return out


def test_packing_round_trip_within_half_a_step():
    rng = np.random.default_rng(1)
    walk = np.cumsum(rng.normal(0, 0.05, size=(40, 100, 2)), axis=0) + [0.0, -3.0]
    walk[7, 3] = (50.0, -80.0)  # one far jump: the difference wraps mod 2^16
    data, box = packing.pack_positions(walk)
    back = packing.unpack_positions(data, box, 40, 100)
    step = np.array([box[1] - box[0], box[3] - box[2]]) / packing.LEVELS
    assert np.all(np.abs(back - walk) <= step / 2 + 1e-5 * np.abs(walk) + 1e-6)


def test_packing_refuses_what_it_cannot_pack():
    with pytest.raises(StateError, match="frames, points, 2"):
        packing.pack_positions(np.zeros((3, 4)))
    with pytest.raises(StateError, match="finite"):
        packing.pack_positions(np.full((2, 3, 2), np.nan))


def test_export_refuses_bad_options(trace, tmp_path):
    with pytest.raises(ConfigError, match="out.*ending in .html"):
        export_html(trace, tmp_path / "run.mp4")
    with pytest.raises(ConfigError, match=r"max_side.*\[2, 1024\]"):
        export_html(trace, tmp_path / "run.html", max_side=1)
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(StateError, match="not a softbody trace"):
        export_html(tmp_path / "junk.npz", tmp_path / "run.html")


def test_page_is_self_contained_and_strides_large_grids(trace, tmp_path):
    page = export_html(trace, tmp_path / "run.html")
    text = page.path.read_text()
    assert page.frames == 30 and page.grid == (32, 32) and page.stride == 1
    assert not re.search(r"""(src|href)\s*=|https?://|import\s*\(""", text)  # no network
    strided = export_html(trace, tmp_path / "small.html", max_side=12)
    assert strided.stride == 3 and strided.grid == (11, 11)
    assert strided.bytes < page.bytes


def test_page_carries_torn_springs_and_obstacles(tmp_path):
    from softbody.viewer.scenes import scene_config

    cfg = scene_config("curtain", {"rows": 12, "cols": 12})
    trace = tmp_path / "curtain.npz"
    capture(cfg, trace, ViewOptions(seconds=0.2, fps=30.0, scenario="curtain"))
    text = export_html(trace, tmp_path / "curtain.html").path.read_text()
    data = json.loads(text.split('type="application/json">')[1].split("</script>")[0])
    assert data["broken"] is not None  # the curtain can tear: each frame's torn springs
    assert len(zlib.decompress(base64.b64decode(data["broken"]))) == data["frames"] * 144
    assert data["obstacles"]["circles"] == [list(c) for c in cfg.circles] != []
    assert data["obstacles"]["floor"] == cfg.floor


def _wait(driver, script: str, timeout: float = 20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for: {script}")


@pytest.mark.browser
@pytest.mark.parametrize("renderer", ["webgl2", "webgl", "2d", "auto"])
def test_replay_draws_the_cloth_and_the_slider_moves_it(trace, tmp_path, renderer):
    page = export_html(trace, tmp_path / "run.html")
    driver = chrome()
    try:
        driver.get(page.path.as_uri() + ("" if renderer == "auto" else f"?renderer={renderer}"))
        root = "document.getElementById('softbody-replay')"
        _wait(driver, f"return {root}.dataset.ready === '1'")
        # each painter of cloth.js, asked by run.html?renderer=...; auto: whichever it takes
        mode = driver.execute_script(f"return {root}.dataset.mode")
        has = "return !!document.createElement('canvas').getContext(arguments[0])"
        if renderer.startswith("webgl") and not driver.execute_script(has, renderer):
            pytest.skip(f"this Chromium has no {renderer} (the 2d case covers the fallback)")
        assert mode == renderer or renderer == "auto" and mode in ("webgl2", "webgl", "2d")
        driver.find_element("css selector", ".play").click()  # pause
        stage = driver.find_element("css selector", "#softbody-replay .stage")
        slider = driver.find_element("css selector", "#softbody-replay .slider")
        slider.send_keys("\ue011")  # Home: the first frame
        _wait(driver, f"return {root}.dataset.frame === '0'")
        first = driver.execute_script(CANVAS_PIXELS_JS, stage)
        # the cloth (a 32x32 grid of lines) lights a fair share of the canvas, not all of it
        assert 0.01 < first["lit"] / first["total"] < 0.6, first["lit"]
        slider.send_keys("\ue010")  # End: the last frame
        _wait(driver, f"return {root}.dataset.frame === '29'")
        last = driver.execute_script(CANVAS_PIXELS_JS, stage)
        moved = np.abs(np.subtract(first["cells"], last["cells"])).sum()
        assert moved > 0.05 * first["lit"], "the cloth did not move between frames 0 and 29"
        logs = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert not logs, logs
    finally:
        driver.quit()
