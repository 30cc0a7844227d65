// The cloth's drawing in a page, shared by the live widget and the HTML replay.
// Springs are lines coloured by strain as the Qt viewer's shader does (grey at 0, red at
// +scale, blue at -min(scale, 100%)). ClothView keeps the camera and the marks (pins,
// the grab, obstacles) and hands each frame to a painter: cloth_gl.js (WebGL2: only the
// positions go up, each spring's strain is computed in the vertex shader; WebGL1: the
// lines built in JavaScript) or cloth_2d.js (canvas 2D, the lines rasterised in JavaScript).
// "auto" takes WebGL only where it is not a software rasteriser: SwiftShader (headless
// Chromium, a GPU-less server's browser) spent 0.1-0.3 s on a 256x256 cloth's 130,560
// lines, where the 2D painter's own rasteriser takes about 15 ms.
// Pins, the grabbed point and obstacles are drawn by the same context on the same
// canvas: a second canvas above it costs a software compositor about as much again
// per frame.
"use strict";

const FIT_MARGIN = 0.12; // the view leaves this share of free space around the cloth
const FIT_NEAR = 0.03; // ...and grows again once the cloth comes this close to an edge
const CLOTH_RENDERERS = { auto: ["webgl2", "webgl", "2d"], webgl2: ["webgl2", "webgl", "2d"],
  webgl: ["webgl", "2d"], "2d": ["2d"] };

function clothRgb(c) {
  return `rgb(${Math.round(255 * c[0])},${Math.round(255 * c[1])},${Math.round(255 * c[2])})`;
}

function clothStrainRgb(palette, t) {
  // t = strain / scale (compression: / min(scale, 1)); viewer.colours.strain_colours
  const n = palette.neutral, s = palette.stretch, c = palette.compress;
  t = Math.max(-1, Math.min(1, t));
  const up = Math.max(t, 0), down = Math.max(-t, 0);
  return [0, 1, 2].map((i) => n[i] + up * (s[i] - n[i]) + down * (c[i] - n[i]));
}

function clothStrainTerms(f) {
  // strain = length * invRest - restOne (the length itself when rest is 0), then
  // t = strain * (strain > 0 ? invStretch : invCompress): the viewer's uniforms
  const rest = f.rest > 0;
  return { invRest: rest ? 1 / f.rest : 1, restOne: rest ? 1 : 0,
    invStretch: 1 / f.scale, invCompress: 1 / Math.min(f.scale, 1) };
}

class ClothView {
  constructor(host, palette, opts = {}) {
    this.palette = palette;
    this.host = host;
    host.style.position = "relative";
    this.bounds = opts.bounds || null; // [xmin, xmax, ymin, ymax]; null: follow the cloth
    this.fixedBounds = !!opts.bounds;
    this.painter = this._painter(opts.renderer || "auto"); // auto, webgl2, webgl or 2d
    this.mode = this.painter.mode; // "webgl2", "webgl" or "2d": what draws
    this.gl = this.painter.gl || null;
    this.ctx = this.painter.ctx || null;
    this.pinBuffer = new Float32Array(0);
    this.resize();
  }

  _painter(asked) {
    // the first of the renderer's list that works; "auto" refuses software WebGL
    const strict = !(asked in CLOTH_RENDERERS) || asked === "auto";
    for (const kind of CLOTH_RENDERERS[asked] || CLOTH_RENDERERS.auto) {
      this._newCanvas(); // a canvas that held another context cannot give this one
      try {
        if (kind === "2d") return new Cloth2d(this.canvas, this.palette);
        const painter = new ClothGl(this.canvas, this.palette, kind, strict);
        if (painter.gl) return painter;
      } catch (err) {
        console.warn(`softbody: ${kind} unusable:`, err);
      }
    }
    throw new Error("softbody: this page can draw with neither WebGL nor canvas 2D");
  }

  _newCanvas() {
    const canvas = document.createElement("canvas");
    const c = canvas.style;
    c.position = "absolute";
    c.left = c.top = "0";
    c.width = c.height = "100%";
    if (this.canvas) this.canvas.replaceWith(canvas);
    else this.host.appendChild(canvas);
    this.canvas = canvas;
  }

  resize() {
    // The host's size comes from a ResizeObserver: measuring it every frame would force
    // a layout of the whole page (JupyterLab's is large) whenever anything changed.
    if (!this.sizer) {
      this.sizer = new ResizeObserver(() => {
        this.cssSize = null;
      });
      this.sizer.observe(this.host);
    }
    if (!this.cssSize) {
      const r = this.host.getBoundingClientRect();
      this.cssSize = [r.width, r.height];
    }
    const dpr = window.devicePixelRatio || 1;
    this.width = Math.max(1, Math.round(this.cssSize[0] * dpr));
    this.height = Math.max(1, Math.round(this.cssSize[1] * dpr));
    this.dpr = dpr;
    if (this.canvas.width !== this.width) this.canvas.width = this.width;
    if (this.canvas.height !== this.height) this.canvas.height = this.height;
  }

  // --- the camera: world (y up) to canvas pixels (y down), one scale for x and y ---
  _fit(pos) {
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (let i = 0; i < pos.length; i += 2) {
      const x = pos[i], y = pos[i + 1];
      if (x < x0) x0 = x;
      if (x > x1) x1 = x;
      if (y < y0) y0 = y;
      if (y > y1) y1 = y;
    }
    if (!isFinite(x0)) return;
    const b = this.bounds;
    if (b) {
      const mx = FIT_NEAR * (b[1] - b[0]), my = FIT_NEAR * (b[3] - b[2]);
      if (x0 >= b[0] + mx && x1 <= b[1] - mx && y0 >= b[2] + my && y1 <= b[3] - my) return;
    }
    const w = Math.max(x1 - x0, 1e-6), h = Math.max(y1 - y0, 1e-6);
    this.bounds = [
      x0 - FIT_MARGIN * w, x1 + FIT_MARGIN * w, y0 - FIT_MARGIN * h, y1 + FIT_MARGIN * h,
    ];
  }

  _transform() {
    const b = this.bounds || [-1, 1, -1, 1];
    const s = Math.min(this.width / (b[1] - b[0]), this.height / (b[3] - b[2]));
    const cx = (b[0] + b[1]) / 2, cy = (b[2] + b[3]) / 2;
    return { s, cx, cy };
  }

  worldToScreen(x, y) {
    // CSS pixels relative to the host's top left corner
    const t = this._transform();
    return [
      (this.width / 2 + (x - t.cx) * t.s) / this.dpr,
      (this.height / 2 - (y - t.cy) * t.s) / this.dpr,
    ];
  }

  screenToWorld(px, py) {
    const t = this._transform();
    return [t.cx + (px * this.dpr - this.width / 2) / t.s, t.cy - (py * this.dpr - this.height / 2) / t.s];
  }

  pixelsPerMetre() {
    return this._transform().s / this.dpr;
  }

  // --- one frame ---
  // f: {positions: Float32Array(rows*cols*2), rows, cols, rest, scale, pinned, broken,
  //     grab: [row, col, x, y] | null, obstacles: {floor, circles}, plain}
  draw(f) {
    this.resize();
    if (!this.fixedBounds) this._fit(f.positions);
    const t = this._transform();
    this.painter.draw(f, { ...t, width: this.width, height: this.height, dpr: this.dpr },
      this._marks(f));
  }

  _marks(f) {
    // [mode, colour, point size (CSS px), x y 0 triples] for obstacles, pins and the grab
    const pal = this.palette, p = f.positions, out = [];
    const ppm = this.pixelsPerMetre();
    const ob = f.obstacles || {};
    for (const [x, y, r] of ob.circles || []) {
      const n = 64, d = new Float32Array(3 * (n + 1));
      for (let k = 0; k <= n; k++) {
        d[3 * k] = x + r * Math.cos((2 * Math.PI * k) / n);
        d[3 * k + 1] = y + r * Math.sin((2 * Math.PI * k) / n);
      }
      out.push(["strip", pal.obstacle, 1, d]);
    }
    if (ob.floor !== null && ob.floor !== undefined) {
      const b = this.bounds || [-1e3, 1e3];
      const w = b[1] - b[0];
      out.push(["strip", pal.obstacle, 1, new Float32Array([b[0] - w, ob.floor, 0, b[1] + w, ob.floor, 0])]);
    }
    const dot = Math.max(3, Math.min(9, 0.6 * f.rest * ppm));
    if (f.pinned) {
      let n = 0;
      for (let i = 0; i < f.pinned.length; i++) n += f.pinned[i] ? 1 : 0;
      if (this.pinBuffer.length < 3 * n) this.pinBuffer = new Float32Array(3 * n);
      const d = this.pinBuffer; // reused: a frame's pins are drawn before the next one's
      for (let i = 0, k = 0; i < f.pinned.length; i++) {
        if (!f.pinned[i]) continue;
        d[k] = p[2 * i];
        d[k + 1] = p[2 * i + 1];
        d[k + 2] = 0;
        k += 3;
      }
      out.push(["points", pal.pin, dot, d.subarray(0, 3 * n)]);
    }
    if (f.grab) {
      const [row, col, x, y] = f.grab;
      const i = row * f.cols + col;
      out.push(["lines", pal.grab, 1, new Float32Array([p[2 * i], p[2 * i + 1], 0, x, y, 0])]);
      out.push(["points", pal.grab, dot + 4, new Float32Array([p[2 * i], p[2 * i + 1], 0])]);
    }
    return out;
  }
}

// The readout's words: rewritten at most 10 times a second (as the Qt viewer's), each
// rewrite being a layout and a repaint of the box.
const READOUT_REFRESH_MS = 100;

class ClothReadout {
  constructor(el) {
    this.el = el;
    this.html = "";
    this.at = -Infinity;
  }

  set(html, now = false) {
    const t = performance.now();
    if (html === this.html || (!now && t - this.at < READOUT_REFRESH_MS)) return;
    this.el.innerHTML = this.html = html;
    this.at = t;
  }
}

// 'strain -5% [blue .. grey .. red] +5% (auto scale)': the spring colours' key, as HTML
// (compressLabel: the blue end, min(scale, 100%)).
function clothLegend(palette, label, auto, compressLabel = label) {
  const stops = [];
  for (let i = 0; i <= 8; i++) {
    stops.push(`${clothRgb(clothStrainRgb(palette, -1 + i / 4))} ${(100 * i) / 8}%`);
  }
  return (
    `<span>strain&nbsp;&nbsp;-${compressLabel}&nbsp;</span>` +
    `<span style="display:inline-block;width:8em;height:0.7em;vertical-align:middle;` +
    `background:linear-gradient(to right, ${stops.join(", ")})"></span>` +
    `<span>&nbsp;+${label}&nbsp;&nbsp;(${auto ? "auto" : "fixed"} scale)</span>`
  );
}

const CLOTH_STYLE = `
.softbody-cloth { font: 12px/1.35 system-ui, sans-serif; color: #ebebeb; user-select: none; }
.softbody-cloth .stage { width: 100%; background: #121419; outline: none; }
.softbody-cloth .readout { position: absolute; left: 6px; top: 6px; padding: 4px 7px;
  background: rgba(0, 0, 0, 0.66); pointer-events: none; white-space: pre-wrap; max-width: 96%; }
.softbody-cloth .alert { color: #ff6e5a; }
.softbody-cloth .caption { color: #ffe28a; }
.softbody-cloth .controls { display: flex; gap: 8px; align-items: center; padding: 4px 0; }
.softbody-cloth .controls input[type=range] { flex: 1; }
`;
