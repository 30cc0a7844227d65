"""Where a frame of the page's cloth drawing (notebook/assets/cloth.js) spends its time,
in headless Chromium, without JupyterLab or a kernel: a synthetic swinging cloth drawn
FRAMES times per grid size and renderer, each of ClothView's steps timed in the page
(JavaScript), then reading a pixel back timed (the wait for the GPU process,
SwiftShader here, to rasterise), then the frame rate of drawing once per animation frame.

Usage: python scripts/cloth_draw_profile.py [--rev REV] [SIDE ...]   (default 64 128 256)
--rev: the drawing as it was at git revision REV (to compare with an earlier one).
Needs what the browser tests need (selenium, Debian's chromium and chromium-driver).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "python"))

from browser import chrome  # noqa: E402
from softbody.notebook import assets, palette  # noqa: E402

FRAMES = 60
RATE_S = 3.0
# the drawing's steps, timed where the page has them (older versions lack some)
STEPS = [
    "ClothView._fit",
    "ClothView._marks",
    "ClothView._springs",
    "ClothView._drawGl",
    "ClothView._draw2d",
    "ClothGl._springs2",
    "ClothGl._springs1",
    "ClothGl._marks",
    "Cloth2d._springs",
    "Cloth2d._marks",
]

PAGE = """<!DOCTYPE html><html><body style="margin:0">
<div id="host" style="width:944px;height:480px"></div>
<script>%(cloth)s
const SIDE = %(side)d, RENDERER = "%(renderer)s", STEPS = %(steps)s;
const times = {};
const classes = {ClothView, ClothGl: typeof ClothGl === "undefined" ? null : ClothGl,
  Cloth2d: typeof Cloth2d === "undefined" ? null : Cloth2d};
for (const name of STEPS) {
  const [cls, method] = name.split("."), proto = classes[cls] && classes[cls].prototype;
  const f = proto && proto[method];
  if (!f) continue;
  proto[method] = function (...a) {
    const t0 = performance.now();
    const r = f.apply(this, a);
    times[name] = (times[name] || 0) + performance.now() - t0;
    return r;
  };
}
const opts = {renderer: RENDERER, force2d: RENDERER === "2d"};  // (force2d: before 2b70af7)
const view = new ClothView(document.getElementById("host"), %(palette)s, opts);
const pos = new Float32Array(SIDE * SIDE * 2), pinned = new Uint8Array(SIDE * SIDE);
pinned[0] = pinned[SIDE - 1] = 1;
function frame(k) {  // a cloth hanging from two corners, waving
  for (let r = 0; r < SIDE; r++) for (let c = 0; c < SIDE; c++) {
    const i = r * SIDE + c, w = 0.3 * Math.sin(0.2 * k + 0.1 * r + 0.05 * c);
    pos[2 * i] = c * (1 + 0.1 * w); pos[2 * i + 1] = -r * (1 - 0.1 * w);
  }
  return {positions: pos, rows: SIDE, cols: SIDE, rest: 1, scale: 0.05, pinned,
    broken: null, grab: [SIDE - 1, SIDE >> 1, 0, 0], obstacles: {floor: null, circles: []},
    plain: false};
}
const gl = view.gl, px = new Uint8Array(4);  // (view.gl, view.ctx: what draws)
function sync() {  // reading a pixel back waits for the drawing to be done
  if (gl) gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
  else view.ctx.getImageData(0, 0, 1, 1);
}
function profile(n) {
  const fr = [];
  for (let k = 0; k < n; k++) fr.push(frame(k)); // (positions shared: built once each)
  for (const key in times) delete times[key];
  let draw = 0, finish = 0;
  for (let k = 0; k < n; k++) {
    frame(k);
    const t0 = performance.now();
    view.draw(fr[k]);
    const t1 = performance.now();
    sync();
    finish += performance.now() - t1;
    draw += t1 - t0;
  }
  const out = {mode: view.mode, draw: draw / n, finish: finish / n};
  for (const key in times) out[key] = times[key] / n;
  return out;
}
function rate(seconds) {
  return new Promise((done) => {
    let k = 0, t0 = null, start = null;
    const tick = (now) => {
      if (start === null) start = now;
      if (t0 === null && now - start > 1000) { t0 = now; k = 0; } // settled
      view.draw(frame(k++));
      if (t0 === null) { requestAnimationFrame(tick); return; }
      if (now - t0 < 1000 * seconds) requestAnimationFrame(tick);
      else done((k - 1) / ((now - t0) / 1000));
    };
    requestAnimationFrame(tick);
  });
}
window.runProfile = async (n, seconds) => {
  profile(5); // warm up (shader compile, JIT)
  const out = profile(n);
  out.fps = await rate(seconds);
  return out;
};
</script></body></html>"""


def drawing(rev: str | None) -> str:
    if rev is None:
        return assets.drawing()
    parts = []
    for name in assets.DRAWING:
        path = f"{rev}:python/softbody/notebook/assets/{name}"
        got = subprocess.run(["git", "show", path], cwd=ROOT, capture_output=True, text=True)
        parts.append(got.stdout)  # (empty where that revision had no such file)
    return "\n".join(parts)


def main(sides: list[int], rev: str | None) -> None:
    cloth = drawing(rev)
    renderers = ["webgl2", "webgl", "2d"] if "class ClothGl" in cloth else ["webgl", "2d"]
    driver = chrome()
    rows = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for side in sides:
                for renderer in renderers:
                    page = Path(tmp) / f"p{side}{renderer}.html"
                    page.write_text(
                        PAGE
                        % {
                            "cloth": cloth,
                            "side": side,
                            "renderer": renderer,
                            "steps": json.dumps(STEPS),
                            "palette": json.dumps(palette.palette()),
                        }
                    )
                    driver.get(page.as_uri())
                    time.sleep(0.5)
                    out = driver.execute_async_script(
                        "window.runProfile(arguments[0], arguments[1]).then(arguments[2])",
                        FRAMES,
                        RATE_S,
                    )
                    rows.append((side, renderer, out))
                    print(side, renderer, json.dumps(out), flush=True)
    finally:
        driver.quit()
    print(f"\ndrawing: {rev or 'this checkout'}")
    print(
        "| grid | asked | drew with | JS per frame (ms) | of which | read-back wait (ms) | frames/s |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for side, renderer, out in rows:
        steps = ", ".join(f"{k} {out[k]:.1f}" for k in STEPS if k in out)
        print(
            f"| {side}² | {renderer} | {out['mode']} | {out['draw']:.1f} | {steps} | "
            f"{out['finish']:.1f} | {out['fps']:.1f} |"
        )


if __name__ == "__main__":
    args = sys.argv[1:]
    rev = None
    if args[:1] == ["--rev"]:
        rev, args = args[1], args[2:]
    main([int(a) for a in args] or [64, 128, 256], rev)
