// The cloth's drawing in a page, shared by the live widget and the HTML replay.
// Springs are lines coloured by strain as the Qt viewer's shader does (grey at 0, red at
// +scale, blue at -scale), drawn with WebGL where the page has it, else canvas 2D with
// the springs binned into a few colours (one path per bin keeps 2D usable at 256x256).
// Pins, the grabbed point and obstacles go on a 2D overlay canvas above.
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
    this.overlay = document.createElement("canvas");
    for (const c of [this.canvas, this.overlay]) {
      c.style.position = "absolute";
      c.style.left = "0";
      c.style.top = "0";
      c.style.width = "100%";
      c.style.height = "100%";
      host.appendChild(c);
    }
    this.overlay.style.pointerEvents = "none";
    this.bounds = opts.bounds || null; // [xmin, xmax, ymin, ymax]; null: follow the cloth
    this.fixedBounds = !!opts.bounds;
    this.gl = opts.force2d ? null : this._initGl();
    this.ctx = this.gl ? null : this.canvas.getContext("2d");
    this.mode = this.gl ? "webgl" : "2d";
    this.strainBuffer = null;
    this.resize();
  }

  resize() {
    const r = this.host.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    this.width = Math.max(1, Math.round(r.width * dpr));
    this.height = Math.max(1, Math.round(r.height * dpr));
    this.dpr = dpr;
    for (const c of [this.canvas, this.overlay]) {
      if (c.width !== this.width) c.width = this.width;
      if (c.height !== this.height) c.height = this.height;
    }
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
    if (this.gl) this._drawGl(lines, f);
    else this._draw2d(lines, f);
    this._drawOverlay(f);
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
    const gl = this.canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
    if (!gl) return null;
    const vs = `attribute vec2 pos; attribute float t; uniform vec4 xf; varying float vt;
      void main() { vt = t; gl_Position = vec4((pos - xf.zw) * xf.xy, 0.0, 1.0); }`;
    const fs = `precision mediump float; varying float vt;
      uniform vec3 neutral; uniform vec3 stretch; uniform vec3 compress;
      void main() { float t = clamp(vt, -1.0, 1.0);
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
      };
      this.vbo = gl.createBuffer();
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

  _drawGl(lines, f) {
    const gl = this.gl;
    const bg = this.palette.background;
    gl.viewport(0, 0, this.width, this.height);
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    const t = this._transform();
    gl.useProgram(this.prog);
    gl.uniform4f(this.loc.xf, (2 * t.s) / this.width, (2 * t.s) / this.height, t.cx, t.cy);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.vbo);
    gl.bufferData(gl.ARRAY_BUFFER, lines.data.subarray(0, lines.count * 6), gl.STREAM_DRAW);
    gl.enableVertexAttribArray(this.loc.pos);
    gl.vertexAttribPointer(this.loc.pos, 2, gl.FLOAT, false, 12, 0);
    gl.enableVertexAttribArray(this.loc.t);
    gl.vertexAttribPointer(this.loc.t, 1, gl.FLOAT, false, 12, 8);
    gl.drawArrays(gl.LINES, 0, lines.count * 2);
  }

  _draw2d(lines, f) {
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
  }

  _drawOverlay(f) {
    const ctx = this.overlay.getContext("2d");
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, this.width, this.height);
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    const ppm = this.pixelsPerMetre();
    const ob = f.obstacles || {};
    ctx.lineWidth = 2;
    ctx.strokeStyle = clothRgb(this.palette.obstacle);
    ctx.fillStyle = "rgba(38, 31, 51, 0.35)"; // OBSTACLE_FILL, translucent over the springs
    for (const [x, y, r] of ob.circles || []) {
      const [sx, sy] = this.worldToScreen(x, y);
      ctx.beginPath();
      ctx.arc(sx, sy, r * ppm, 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
    }
    if (ob.floor !== null && ob.floor !== undefined) {
      const [, sy] = this.worldToScreen(0, ob.floor);
      ctx.fillRect(0, sy, this.width, this.height);
      ctx.beginPath();
      ctx.moveTo(0, sy);
      ctx.lineTo(this.width / this.dpr, sy);
      ctx.stroke();
    }
    const p = f.positions;
    const dot = Math.max(2, Math.min(5, 0.3 * f.rest * ppm));
    if (f.pinned) {
      ctx.fillStyle = clothRgb(this.palette.pin);
      ctx.beginPath();
      for (let i = 0; i < f.pinned.length; i++) {
        if (!f.pinned[i]) continue;
        const [sx, sy] = this.worldToScreen(p[2 * i], p[2 * i + 1]);
        ctx.moveTo(sx + dot, sy);
        ctx.arc(sx, sy, dot, 0, 2 * Math.PI);
      }
      ctx.fill();
    }
    if (f.grab) {
      const [row, col, x, y] = f.grab;
      const i = row * f.cols + col;
      const [px, py] = this.worldToScreen(p[2 * i], p[2 * i + 1]);
      const [tx, ty] = this.worldToScreen(x, y);
      ctx.strokeStyle = ctx.fillStyle = clothRgb(this.palette.grab);
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.moveTo(px, py);
      ctx.lineTo(tx, ty);
      ctx.stroke();
      ctx.beginPath();
      ctx.arc(px, py, dot + 2, 0, 2 * Math.PI);
      ctx.fill();
    }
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
