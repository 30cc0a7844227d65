// ClothView's canvas-2D painter (see cloth.js): where WebGL is missing or a software
// rasteriser. The springs are rasterised here, 1 px lines as GL_LINES draws them, into
// one ImageData kept from frame to frame, coloured from a 256-entry table of the strain
// colours; a stroked path per spring (or per colour) cost canvas 2D several times as
// much at 256x256. Pins, the grab and obstacles are canvas 2D paths on top.
"use strict";

const CLOTH_LEVELS = 255; // t in [-1, 1] -> table entry round((t + 1) * CLOTH_LEVELS / 2)
const CLOTH_LITTLE_ENDIAN = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;

function clothPixel(c) {
  // an RGB(A) 0..1 colour as one Uint32 of ImageData (RGBA bytes in memory order)
  const [r, g, b] = [0, 1, 2].map((i) => Math.round(255 * Math.max(0, Math.min(1, c[i]))));
  return CLOTH_LITTLE_ENDIAN
    ? ((255 << 24) | (b << 16) | (g << 8) | r) >>> 0
    : ((r << 24) | (g << 16) | (b << 8) | 255) >>> 0;
}

class Cloth2d {
  constructor(canvas, palette) {
    this.palette = palette;
    this.mode = "2d";
    this.ctx = canvas.getContext("2d");
    if (!this.ctx) throw new Error("no canvas 2D context");
    this.table = new Uint32Array(CLOTH_LEVELS + 1);
    for (let i = 0; i <= CLOTH_LEVELS; i++) {
      this.table[i] = clothPixel(clothStrainRgb(palette, (2 * i) / CLOTH_LEVELS - 1));
    }
    this.plain = clothPixel(palette.plain);
    this.background = clothPixel(palette.background);
    this.image = null;
    this.screen = new Float32Array(0); // the points in canvas pixels
  }

  draw(f, xf, marks) {
    // Only the cloth's bounding box of the image is cleared and put (a 64x64 cloth
    // covers a fraction of the canvas); a fill clears the rest.
    const W = xf.width, H = xf.height, ctx = this.ctx;
    if (!this.image || this.image.width !== W || this.image.height !== H) {
      this.image = ctx.createImageData(W, H);
      this.pixels = new Uint32Array(this.image.data.buffer);
      this.pixels.fill(this.background);
      this.drawn = null;
    }
    const old = this.drawn; // [x0, y0, x1, y1): the image's pixels the last frame drew
    for (let y = old ? old[1] : 0; old && y < old[3]; y++) {
      this.pixels.fill(this.background, y * W + old[0], y * W + old[2]);
    }
    const box = (this.drawn = this._springs(f, xf));
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = clothRgb(this.palette.background);
    ctx.fillRect(0, 0, W, H);
    if (box) ctx.putImageData(this.image, 0, 0, box[0], box[1], box[2] - box[0], box[3] - box[1]);
    this._marks(marks, xf);
  }

  _springs(f, xf) {
    const { rows, cols, positions: p, broken } = f;
    const n = rows * cols;
    if (this.screen.length < 2 * n) this.screen = new Float32Array(2 * n);
    const q = this.screen, W2 = xf.width / 2, H2 = xf.height / 2;
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let i = 0; i < n; i++) {
      const x = (q[2 * i] = W2 + (p[2 * i] - xf.cx) * xf.s);
      const y = (q[2 * i + 1] = H2 - (p[2 * i + 1] - xf.cy) * xf.s);
      if (x < x0) x0 = x;
      if (x > x1) x1 = x;
      if (y < y0) y0 = y;
      if (y > y1) y1 = y;
    }
    const k = clothStrainTerms(f), table = this.table, half = CLOTH_LEVELS / 2;
    const plain = f.plain ? this.plain : 0;
    for (let r = 0; r < rows; r++) {
      for (let c = 0; c < cols; c++) {
        const i = r * cols + c, bits = broken ? broken[i] : 0;
        for (let dir = 1; dir <= 2; dir++) {
          if (dir === 1 ? c + 1 >= cols : r + 1 >= rows) continue;
          if (bits & dir) continue;
          const b = dir === 1 ? i + 1 : i + cols;
          let colour = plain;
          if (!plain) {
            const dx = p[2 * b] - p[2 * i], dy = p[2 * b + 1] - p[2 * i + 1];
            const s = Math.sqrt(dx * dx + dy * dy) * k.invRest - k.restOne;
            const t = s * (s > 0 ? k.invStretch : k.invCompress);
            colour = table[Math.round((Math.max(-1, Math.min(1, t)) + 1) * half)];
          }
          this._line(q[2 * i], q[2 * i + 1], q[2 * b], q[2 * b + 1], colour, xf.width, xf.height);
        }
      }
    }
    // the lines' pixels lie in the points' box (NaN points draw nothing), give or take
    // a pixel (float32 rounding of the screen coordinates), clipped to the canvas
    const box = [Math.max(0, Math.floor(x0) - 1), Math.max(0, Math.floor(y0) - 1),
      Math.min(xf.width, Math.floor(x1) + 2), Math.min(xf.height, Math.floor(y1) + 2)];
    return box[0] < box[2] && box[1] < box[3] ? box : null;
  }

  _line(x0, y0, x1, y1, colour, W, H) {
    // the pixels a DDA steps through from (x0, y0) to (x1, y1), clipped to the canvas
    const xm = W - 1e-3, ym = H - 1e-3;
    if (!(x0 >= 0 && x0 <= xm && y0 >= 0 && y0 <= ym && x1 >= 0 && x1 <= xm && y1 >= 0 && y1 <= ym)) {
      // Liang-Barsky; NaN fails every comparison and is dropped
      let a = 0, b = 1;
      const dx = x1 - x0, dy = y1 - y0;
      const edges = [-dx, x0, dx, xm - x0, -dy, y0, dy, ym - y0];
      for (let e = 0; e < 8; e += 2) {
        const pe = edges[e], qe = edges[e + 1];
        if (pe === 0) {
          if (!(qe >= 0)) return;
        } else {
          const r = qe / pe;
          if (pe < 0) a = Math.max(a, r);
          else b = Math.min(b, r);
        }
      }
      if (!(a <= b)) return;
      [x0, y0, x1, y1] = [x0 + a * dx, y0 + a * dy, x0 + b * dx, y0 + b * dy];
    }
    const dx = x1 - x0, dy = y1 - y0;
    const steps = Math.ceil(Math.max(Math.abs(dx), Math.abs(dy)));
    const px = this.pixels;
    if (steps === 0) {
      px[(y0 | 0) * W + (x0 | 0)] = colour;
      return;
    }
    const ix = dx / steps, iy = dy / steps;
    for (let j = 0; j <= steps; j++) px[((y0 + j * iy) | 0) * W + ((x0 + j * ix) | 0)] = colour;
  }

  _marks(marks, xf) {
    const ctx = this.ctx, dpr = xf.dpr;
    const W2 = xf.width / 2, H2 = xf.height / 2;
    const X = (x) => W2 + (x - xf.cx) * xf.s, Y = (y) => H2 - (y - xf.cy) * xf.s;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    for (const [mode, colour, size, d] of marks) {
      ctx.fillStyle = ctx.strokeStyle = clothRgb(colour);
      ctx.lineWidth = 1.5 * dpr;
      ctx.beginPath();
      for (let k = 0; k < d.length; k += 3) {
        if (mode === "points") {
          ctx.moveTo(X(d[k]) + (size * dpr) / 2, Y(d[k + 1]));
          ctx.arc(X(d[k]), Y(d[k + 1]), (size * dpr) / 2, 0, 2 * Math.PI);
        } else if (mode === "lines" ? k % 6 === 0 : k === 0) ctx.moveTo(X(d[k]), Y(d[k + 1]));
        else ctx.lineTo(X(d[k]), Y(d[k + 1]));
      }
      if (mode === "points") ctx.fill();
      else ctx.stroke();
    }
  }
}
