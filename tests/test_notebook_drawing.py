"""The page's cloth drawing (notebook/assets/cloth*.js) in headless Chromium, painter by
painter: a stretched spring has the stretch colour, a compressed one the compression
colour, a spring at rest the neutral one, a torn spring is not drawn, plain colouring
is the plain colour; and "auto" refuses software WebGL."""

from __future__ import annotations

import json

import pytest
from browser import chrome
from softbody.notebook import assets, palette
from softbody.viewer import colours

# 2 rows x 3 columns, rest length 1, strain scale 10%:
#   (0,0) -- (1,0) ~~~~~~~~~~ (3,0)      the top right spring: length 2, torn
#     |        |                |        the right column's spring: length 0.5
#   (0,-1) -- (1,-1) -------- (3,-0.5)   the bottom right spring: length 2.06
POSITIONS = [0, 0, 1, 0, 3, 0, 0, -1, 1, -1, 3, -0.5]
BROKEN = [0, 1, 0, 0, 0, 0]  # point (0, 1)'s right spring
BOUNDS = [-1, 4, -2, 1]
# world points on springs, and the colour each should have there
PROBES = {
    "stretched": ((2.0, -0.75), colours.STRETCH_COLOUR),
    "compressed": ((3.0, -0.25), colours.COMPRESS_COLOUR),
    "at rest": ((0.0, -0.5), colours.NEUTRAL_COLOUR),
    "torn": ((2.0, 0.0), colours.BACKGROUND),
}

PAGE = """<!DOCTYPE html><html><body style="margin:0">
<div id="host" style="width:500px;height:300px"></div>
<script>%(drawing)s
const rendererOf = (gl) => {
  const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
  return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : null;
};
window.drawCloth = (renderer, plain) => {
  const host = document.getElementById("host");
  host.innerHTML = "";
  const view = new ClothView(host, %(palette)s, {renderer, bounds: %(bounds)s});
  const frame = (up) => ({positions: new Float32Array(%(positions)s.map(
      (v, i) => v + (i %% 2 ? up : 0))), rows: 2, cols: 3, rest: 1,
    scale: 0.1, pinned: null, broken: new Uint8Array(%(broken)s), grab: null,
    obstacles: {floor: null, circles: []}, plain});
  // a frame before, 0.75 m higher: its stretched spring lay where the torn one is now
  view.draw(frame(0.75));
  view.draw(frame(0));
  const c = document.createElement("canvas");
  c.width = view.canvas.width; c.height = view.canvas.height;
  const ctx = c.getContext("2d");
  ctx.drawImage(view.canvas, 0, 0);
  const probe = ([x, y]) => {  // the pixels within 2 px of a world point
    const [px, py] = view.worldToScreen(x, y).map((v) => Math.round(v * view.dpr));
    const d = ctx.getImageData(px - 2, py - 2, 5, 5).data, out = [];
    for (let i = 0; i < d.length; i += 4) out.push([d[i], d[i + 1], d[i + 2]]);
    return out;
  };
  const probes = {};
  for (const [name, [at]] of Object.entries(%(probes)s)) probes[name] = probe(at);
  const context = (kind, opts) => !!document.createElement("canvas").getContext(kind, opts);
  return {mode: view.mode, probes, has: {webgl2: context("webgl2"), webgl: context("webgl"),
    "2d": true}, renderer: rendererOf(document.createElement("canvas").getContext("webgl2"))};
};
</script></body></html>"""


def _distances(pixels, rgb) -> list[int]:
    """Each pixel's distance (sum of |differences|, 0..765) to ``rgb`` (0..1)."""
    want = [round(255 * c) for c in rgb[:3]]
    return [sum(abs(a - b) for a, b in zip(p, want, strict=True)) for p in pixels]


def _nearest(pixels, rgb) -> int:
    return min(_distances(pixels, rgb))


def _farthest(pixels, rgb) -> int:
    return max(_distances(pixels, rgb))


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    path = tmp_path_factory.mktemp("drawing") / "drawing.html"
    path.write_text(
        PAGE
        % {
            "drawing": assets.drawing(),
            "palette": json.dumps(palette.palette()),
            "bounds": json.dumps(BOUNDS),
            "positions": json.dumps(POSITIONS),
            "broken": json.dumps(BROKEN),
            "probes": json.dumps(PROBES),
        }
    )
    driver = chrome()
    try:
        driver.get(path.as_uri())
        yield driver
    finally:
        driver.quit()


@pytest.mark.browser
@pytest.mark.parametrize("renderer", ["webgl2", "webgl", "2d"])
def test_each_painter_colours_springs_by_strain(page, renderer):
    got = page.execute_script("return drawCloth(arguments[0], false)", renderer)
    if not got["has"][renderer]:
        pytest.skip(f"this Chromium has no {renderer}")
    assert got["mode"] == renderer  # not a fallback: the painter asked for works
    for name in ("stretched", "compressed", "at rest"):
        assert _nearest(got["probes"][name], PROBES[name][1]) < 30, (name, got["probes"][name])
    # nothing drawn there: the torn spring, nor what the frame before drew there
    assert _farthest(got["probes"]["torn"], colours.BACKGROUND) < 30
    # ...and not merely grey lines everywhere: no stretch colour on the spring at rest
    assert _nearest(got["probes"]["at rest"], colours.STRETCH_COLOUR) > 150
    logs = [e for e in page.get_log("browser") if e["level"] == "SEVERE"]
    assert not logs, logs


@pytest.mark.browser
@pytest.mark.parametrize("renderer", ["webgl2", "webgl", "2d"])
def test_plain_colouring_is_the_plain_colour(page, renderer):
    got = page.execute_script("return drawCloth(arguments[0], true)", renderer)
    if not got["has"][renderer]:
        pytest.skip(f"this Chromium has no {renderer}")
    assert got["mode"] == renderer
    for name in ("stretched", "compressed", "at rest"):
        assert _nearest(got["probes"][name], colours.PLAIN_COLOUR) < 30, name
    assert _farthest(got["probes"]["torn"], colours.BACKGROUND) < 30


@pytest.mark.browser
def test_auto_takes_webgl2_only_where_it_is_not_software(page):
    got = page.execute_script("return drawCloth('auto', false)")
    if not got["has"]["webgl2"] or got["renderer"] is None:
        pytest.skip("no WebGL2, or it does not say what renders it")
    # SwiftShader (headless Chromium here) is software: the 2D painter, faster there
    software = any(s in got["renderer"].lower() for s in ("swiftshader", "llvmpipe"))
    assert got["mode"] == ("2d" if software else "webgl2"), (got["mode"], got["renderer"])
    assert _nearest(got["probes"]["stretched"], colours.STRETCH_COLOUR) < 30
