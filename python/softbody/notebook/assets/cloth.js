// The cloth's drawing in a page, shared by the live widget and the HTML replay.
// Springs are lines coloured by strain as the Qt viewer's shader does (grey at 0, red at
// +scale, blue at -scale), drawn with WebGL where the page has it, else canvas 2D with
// the springs binned into a few colours (one path per bin keeps 2D usable at 256x256).
// Pins, the grabbed point and obstacles are drawn by the same context on the same
// canvas: a second canvas above it costs a software compositor (headless Chromium,
// a GPU-less server's browser) about as much again per frame.
"use strict";

const CLOTH_BINS = 33; // colour bins of the 2D fallback (odd: one bin is exactly grey)
const FIT_MARGIN = 0.12; // the view leaves this share of free space around the cloth
const FIT_NEAR = 0.03; // ...and grows again once the cloth comes this close to an edge

function clothRgb(c) {
  return `rgb(${Math.round(255 * c[0])},${Math.round(255 * c[1])},${Math.round(255 * c[2])})`;
}

function clothStrainRgb(palette, t) {
  // t = strain / scale; what viewer.colours.strain_colours computes.
  const n = palette.neutral, s = palette.stretch, c = palette.compress;
  t = Math.max(-1, Math.min(1, t));
  const up = Math.max(t, 0), down = Math.max(-t, 0);
  return [0, 1, 2].map((i) => n[i] + up * (s[i] - n[i]) + down * (c[i] - n[i]));
}

class ClothView {
  constructor(host, palette, opts = {}) {
    this.palette = palette;
    this.host = host;
    host.style.position = "relative";
    this.canvas = document.createElement("canvas");
    const c = this.canvas.style;
    c.position = "absolute";
    c.left = c.top = "0";
    c.width = c.height = "100%";
    host.appendChild(this.canvas);
    this.bounds = opts.bounds || null; // [xmin, xmax, ymin, ymax]; null: follow the cloth
    this.fixedBounds = !!opts.bounds;
    this.gl = opts.force2d ? null : this._initGl();
    this.ctx = this.gl ? null : this.canvas.getContext("2d");
    this.mode = this.gl ? "webgl" : "2d";
    this.strainBuffer = null;
    this.resize();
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
    const lines = this._springs(f);
    const marks = this._marks(f);
    if (this.gl) this._drawGl(lines, marks);
    else this._draw2d(lines, marks);
  }

  _springs(f) {
    // x0 y0 t x1 y1 t per spring: t = strain / scale (0 when coloured plain)
    const { rows, cols, positions: p, broken } = f;
    const n = rows * (cols - 1) + (rows - 1) * cols;
    if (!this.strainBuffer || this.strainBuffer.length < n * 6) {
      this.strainBuffer = new Float32Array(n * 6);
    }
    const out = this.strainBuffer;
    const inv = f.plain ? 0 : 1 / (f.scale * f.rest);
    const rest = f.rest;
    let k = 0;
    const put = (a, b) => {
      const ax = p[2 * a], ay = p[2 * a + 1], bx = p[2 * b], by = p[2 * b + 1];
      const t = (Math.hypot(bx - ax, by - ay) - rest) * inv;
      out[k] = ax; out[k + 1] = ay; out[k + 2] = t;
      out[k + 3] = bx; out[k + 4] = by; out[k + 5] = t;
      k += 6;
    };
    for (let r = 0; r < rows; r++) {
      for (let c = 0; c < cols; c++) {
        const i = r * cols + c;
        const bits = broken ? broken[i] : 0;
        if (c + 1 < cols && !(bits & 1)) put(i, i + 1);
        if (r + 1 < rows && !(bits & 2)) put(i, i + cols);
      }
    }
    return { data: out, count: k / 6 };
  }

  _initGl() {
    const gl = this.canvas.getContext("webgl", { antialias: false, preserveDrawingBuffer: true });
    if (!gl) return null;
    // colour.a < 0: the strain colour of t; else colour itself (pins, obstacles, grab)
    const vs = `attribute vec2 pos; attribute float t; uniform vec4 xf; uniform float size;
      varying float vt;
      void main() { vt = t; gl_PointSize = size;
        gl_Position = vec4((pos - xf.zw) * xf.xy, 0.0, 1.0); }`;
    const fs = `precision mediump float; varying float vt; uniform vec4 colour;
      uniform float round; uniform vec3 neutral; uniform vec3 stretch; uniform vec3 compress;
      void main() {
        if (round > 0.5 && length(gl_PointCoord - 0.5) > 0.5) discard;
        if (colour.a >= 0.0) { gl_FragColor = colour; return; }
        float t = clamp(vt, -1.0, 1.0);
        gl_FragColor = vec4(neutral + max(t, 0.0) * (stretch - neutral)
                                    + max(-t, 0.0) * (compress - neutral), 1.0); }`;
    const compile = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    try {
      const prog = gl.createProgram();
      gl.attachShader(prog, compile(gl.VERTEX_SHADER, vs));
      gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, fs));
      gl.linkProgram(prog);
      if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
      this.prog = prog;
      this.loc = {
        pos: gl.getAttribLocation(prog, "pos"),
        t: gl.getAttribLocation(prog, "t"),
        xf: gl.getUniformLocation(prog, "xf"),
        size: gl.getUniformLocation(prog, "size"),
        colour: gl.getUniformLocation(prog, "colour"),
        round: gl.getUniformLocation(prog, "round"),
      };
      this.vbo = gl.createBuffer();
      this.markVbo = gl.createBuffer();
      gl.useProgram(prog);
      for (const name of ["neutral", "stretch", "compress"]) {
        gl.uniform3fv(gl.getUniformLocation(prog, name), this.palette[name].slice(0, 3));
      }
      return gl;
    } catch (err) {
      console.warn("softbody: WebGL unusable, drawing with canvas 2D:", err);
      return null;
    }
  }

  _drawGl(lines, marks) {
    const gl = this.gl, loc = this.loc;
    const bg = this.palette.background;
    gl.viewport(0, 0, this.width, this.height);
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    const t = this._transform();
    gl.useProgram(this.prog);
    gl.uniform4f(loc.xf, (2 * t.s) / this.width, (2 * t.s) / this.height, t.cx, t.cy);
    const bind = (vbo, data) => {
      gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STREAM_DRAW);
      gl.enableVertexAttribArray(loc.pos);
      gl.vertexAttribPointer(loc.pos, 2, gl.FLOAT, false, 12, 0);
      gl.enableVertexAttribArray(loc.t);
      gl.vertexAttribPointer(loc.t, 1, gl.FLOAT, false, 12, 8);
    };
    gl.uniform1f(loc.round, 0);
    gl.uniform1f(loc.size, 1);
    bind(this.vbo, lines.data.subarray(0, lines.count * 6));
    gl.uniform4f(loc.colour, 0, 0, 0, -1);
    gl.drawArrays(gl.LINES, 0, lines.count * 2);
    // the marks: [mode, colour, point size, Float32Array of x y 0 triples]
    for (const [mode, colour, size, data] of marks) {
      if (!data.length) continue;
      bind(this.markVbo, data);
      gl.uniform4f(loc.colour, colour[0], colour[1], colour[2], colour[3] ?? 1);
      gl.uniform1f(loc.size, size * this.dpr);
      gl.uniform1f(loc.round, mode === "points" ? 1 : 0);
      const glMode = { points: gl.POINTS, lines: gl.LINES, strip: gl.LINE_STRIP }[mode];
      gl.drawArrays(glMode, 0, data.length / 3);
    }
  }

  _draw2d(lines, marks) {
    const ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = clothRgb(this.palette.background);
    ctx.fillRect(0, 0, this.width, this.height);
    const t = this._transform();
    const W2 = this.width / 2, H2 = this.height / 2;
    const d = lines.data;
    const paths = [];
    for (let b = 0; b < CLOTH_BINS; b++) paths.push(new Path2D());
    const half = (CLOTH_BINS - 1) / 2;
    for (let k = 0; k < lines.count * 6; k += 6) {
      const tt = Math.max(-1, Math.min(1, d[k + 2]));
      const path = paths[Math.round((tt + 1) * half)];
      path.moveTo(W2 + (d[k] - t.cx) * t.s, H2 - (d[k + 1] - t.cy) * t.s);
      path.lineTo(W2 + (d[k + 3] - t.cx) * t.s, H2 - (d[k + 4] - t.cy) * t.s);
    }
    ctx.lineWidth = Math.max(1, this.dpr);
    for (let b = 0; b < CLOTH_BINS; b++) {
      ctx.strokeStyle = clothRgb(clothStrainRgb(this.palette, b / half - 1));
      ctx.stroke(paths[b]);
    }
    const X = (x) => W2 + (x - t.cx) * t.s, Y = (y) => H2 - (y - t.cy) * t.s;
    for (const [mode, colour, size, d] of marks) {
      ctx.fillStyle = ctx.strokeStyle = clothRgb(colour);
      ctx.lineWidth = 1.5 * this.dpr;
      ctx.beginPath();
      for (let k = 0; k < d.length; k += 3) {
        if (mode === "points") {
          ctx.moveTo(X(d[k]) + (size * this.dpr) / 2, Y(d[k + 1]));
          ctx.arc(X(d[k]), Y(d[k + 1]), (size * this.dpr) / 2, 0, 2 * Math.PI);
        } else if (mode === "lines" ? k % 6 === 0 : k === 0) ctx.moveTo(X(d[k]), Y(d[k + 1]));
        else ctx.lineTo(X(d[k]), Y(d[k + 1]));
      }
      if (mode === "points") ctx.fill();
      else ctx.stroke();
    }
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
      const d = new Float32Array(3 * n);
      for (let i = 0, k = 0; i < f.pinned.length; i++) {
        if (!f.pinned[i]) continue;
        d[k] = p[2 * i];
        d[k + 1] = p[2 * i + 1];
        k += 3;
      }
      out.push(["points", pal.pin, dot, d]);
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

// 'strain -5% [blue .. grey .. red] +5% (auto scale)': the spring colours' key, as HTML.
function clothLegend(palette, label, auto) {
  const stops = [];
  for (let i = 0; i <= 8; i++) {
    stops.push(`${clothRgb(clothStrainRgb(palette, -1 + i / 4))} ${(100 * i) / 8}%`);
  }
  return (
    `<span>strain&nbsp;&nbsp;-${label}&nbsp;</span>` +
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
