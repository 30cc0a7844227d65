// ClothView's WebGL painters (see cloth.js). WebGL2: each frame uploads only the
// positions (an RG32F texture, rows x cols) and the torn-spring bits (R8UI); the vertex
// shader finds its spring from gl_VertexID (the horizontal springs row by row, then the
// vertical ones), fetches both ends and computes the strain colour, as the Qt viewer's
// shader does. WebGL1 (no texelFetch): the lines and their strains are built here.
// Pins, the grab and obstacles: a few dozen vertices, one small GLSL 100 program.
"use strict";

const CLOTH_SPRINGS_VS = `#version 300 es
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp usampler2D;
uniform sampler2D pos;  // x, y of point (col, row)
uniform usampler2D torn;  // bit 1: its right spring is torn, bit 2: its down spring
uniform bool hasTorn;
uniform int cols;
uniform int across;  // rows * (cols - 1): the horizontal springs, numbered first
uniform vec4 xf;  // world to clip space: (pos - xf.zw) * xf.xy
uniform float invRest, restOne, invStretch, invCompress;
uniform bool plain;
uniform vec4 plainColour;
uniform vec3 neutral, stretch, compress;
flat out vec4 colour;
void main() {
  int s = gl_VertexID >> 1;
  ivec2 a, d;
  uint bit;
  if (s < across) { a = ivec2(s % (cols - 1), s / (cols - 1)); d = ivec2(1, 0); bit = 1u; }
  else { s -= across; a = ivec2(s % cols, s / cols); d = ivec2(0, 1); bit = 2u; }
  if (hasTorn && (texelFetch(torn, a, 0).r & bit) != 0u) {
    gl_Position = vec4(2.0, 2.0, 0.0, 1.0);  // both ends outside: clipped away
    return;
  }
  vec2 p = texelFetch(pos, a, 0).xy, q = texelFetch(pos, a + d, 0).xy;
  float strain = length(q - p) * invRest - restOne;
  float t = clamp(strain * (strain > 0.0 ? invStretch : invCompress), -1.0, 1.0);
  vec3 c = neutral + max(t, 0.0) * (stretch - neutral) + max(-t, 0.0) * (compress - neutral);
  colour = plain ? plainColour : vec4(c, 1.0);
  gl_Position = vec4((((gl_VertexID & 1) == 1 ? q : p) - xf.zw) * xf.xy, 0.0, 1.0);
}`;
const CLOTH_SPRINGS_FS = `#version 300 es
precision mediump float;
flat in vec4 colour;
out vec4 fragColour;
void main() { fragColour = colour; }`;
// colour.a < 0: the strain colour of t (WebGL1's springs); else colour itself
const CLOTH_MARKS_VS = `attribute vec2 pos; attribute float t; uniform vec4 xf;
  uniform float size; varying float vt;
  void main() { vt = t; gl_PointSize = size;
    gl_Position = vec4((pos - xf.zw) * xf.xy, 0.0, 1.0); }`;
const CLOTH_MARKS_FS = `precision mediump float; varying float vt; uniform vec4 colour;
  uniform float round; uniform vec3 neutral; uniform vec3 stretch; uniform vec3 compress;
  void main() {
    if (round > 0.5 && length(gl_PointCoord - 0.5) > 0.5) discard;
    if (colour.a >= 0.0) { gl_FragColor = colour; return; }
    float t = clamp(vt, -1.0, 1.0);
    gl_FragColor = vec4(neutral + max(t, 0.0) * (stretch - neutral)
                                + max(-t, 0.0) * (compress - neutral), 1.0); }`;

// WebGL drawn by the CPU. Headless Chromium's SwiftShader does not set
// failIfMajorPerformanceCaveat; its renderer's name says what it is.
const CLOTH_SOFTWARE_GL = /swiftshader|llvmpipe|softpipe|lavapipe|software|basic render/i;

function clothSoftwareGl(gl) {
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const name = info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  return CLOTH_SOFTWARE_GL.test(String(name));
}

class ClothGl {
  // kind: "webgl2" or "webgl"; strict: no software WebGL (gl is null then)
  constructor(canvas, palette, kind, strict) {
    this.palette = palette;
    this.mode = kind;
    let gl = canvas.getContext(kind, { antialias: false, preserveDrawingBuffer: true,
      failIfMajorPerformanceCaveat: strict });
    if (gl && strict && clothSoftwareGl(gl)) {
      gl.getExtension("WEBGL_lose_context")?.loseContext(); // its memory, now
      gl = null;
    }
    this.gl = gl;
    if (!gl) return;
    this.marks = this._program(CLOTH_MARKS_VS, CLOTH_MARKS_FS,
      ["xf", "size", "colour", "round", "neutral", "stretch", "compress"]);
    this.marks.pos = gl.getAttribLocation(this.marks.prog, "pos");
    this.marks.t = gl.getAttribLocation(this.marks.prog, "t");
    gl.useProgram(this.marks.prog);
    for (const name of ["neutral", "stretch", "compress"]) {
      gl.uniform3fv(this.marks[name], palette[name].slice(0, 3));
    }
    this.vbo = gl.createBuffer();
    this.markVbo = gl.createBuffer();
    this.lines = new Float32Array(0);
    this.xf = new Float32Array(4);
    if (kind === "webgl2") this._initSprings2();
  }

  _program(vs, fs, uniforms) {
    const gl = this.gl;
    const compile = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl.VERTEX_SHADER, vs));
    gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    const out = { prog };
    for (const name of uniforms) out[name] = gl.getUniformLocation(prog, name);
    return out;
  }

  _initSprings2() {
    const gl = this.gl, pal = this.palette;
    this.springs = this._program(CLOTH_SPRINGS_VS, CLOTH_SPRINGS_FS, ["pos", "torn",
      "hasTorn", "cols", "across", "xf", "invRest", "restOne", "invStretch", "invCompress",
      "plain", "plainColour", "neutral", "stretch", "compress"]);
    const u = this.springs;
    gl.useProgram(u.prog);
    gl.uniform1i(u.pos, 0);
    gl.uniform1i(u.torn, 1);
    gl.uniform4fv(u.plainColour, pal.plain.slice(0, 4));
    for (const name of ["neutral", "stretch", "compress"]) {
      gl.uniform3fv(u[name], pal[name].slice(0, 3));
    }
    this.vao = gl.createVertexArray(); // none of its attributes on: the shader needs none
    this.posTex = this._texture();
    this.tornTex = this._texture();
    this.shape = null; // [rows, cols] the textures were made for
    this.maxSide = gl.getParameter(gl.MAX_TEXTURE_SIZE);
  }

  _texture() {
    const gl = this.gl, tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, tex);
    // texelFetch ignores filtering, but a float texture with a filtering (or mipmapped)
    // minification filter is incomplete and reads as zeros
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    return tex;
  }

  draw(f, xf, marks) {
    const gl = this.gl, bg = this.palette.background;
    gl.viewport(0, 0, xf.width, xf.height);
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    this.xf.set([(2 * xf.s) / xf.width, (2 * xf.s) / xf.height, xf.cx, xf.cy]);
    // a grid wider than the largest texture: WebGL1's way, in this WebGL2 context
    const fits = this.mode === "webgl2" && Math.max(f.rows, f.cols) <= this.maxSide;
    if (fits) this._springs2(f);
    else this._springs1(f);
    this._marks(marks, xf.dpr);
  }

  _springs2(f) {
    const gl = this.gl, u = this.springs, { rows, cols } = f;
    const fresh = !this.shape || this.shape[0] !== rows || this.shape[1] !== cols;
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.tornTex);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    if (fresh) gl.texImage2D(gl.TEXTURE_2D, 0, gl.R8UI, cols, rows, 0, gl.RED_INTEGER, gl.UNSIGNED_BYTE, null);
    if (f.broken) {
      gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, cols, rows, gl.RED_INTEGER, gl.UNSIGNED_BYTE, f.broken);
    }
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.posTex);
    if (fresh) gl.texImage2D(gl.TEXTURE_2D, 0, gl.RG32F, cols, rows, 0, gl.RG, gl.FLOAT, null);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, cols, rows, gl.RG, gl.FLOAT, f.positions);
    this.shape = [rows, cols];
    gl.useProgram(u.prog);
    const k = clothStrainTerms(f);
    gl.uniform1i(u.hasTorn, f.broken ? 1 : 0);
    gl.uniform1i(u.cols, cols);
    gl.uniform1i(u.across, rows * (cols - 1));
    gl.uniform4fv(u.xf, this.xf);
    gl.uniform1f(u.invRest, k.invRest);
    gl.uniform1f(u.restOne, k.restOne);
    gl.uniform1f(u.invStretch, k.invStretch);
    gl.uniform1f(u.invCompress, k.invCompress);
    gl.uniform1i(u.plain, f.plain ? 1 : 0);
    gl.disable(gl.BLEND);
    gl.bindVertexArray(this.vao);
    gl.drawArrays(gl.LINES, 0, 2 * (rows * (cols - 1) + (rows - 1) * cols));
    gl.bindVertexArray(null);
  }

  _springs1(f) {
    // x0 y0 t x1 y1 t per spring, into one array kept from frame to frame
    const { rows, cols, positions: p, broken } = f;
    const n = rows * (cols - 1) + (rows - 1) * cols;
    if (this.lines.length < n * 6) this.lines = new Float32Array(n * 6);
    const out = this.lines, k = clothStrainTerms(f);
    let j = 0;
    for (let r = 0; r < rows; r++) {
      for (let c = 0; c < cols; c++) {
        const i = r * cols + c, bits = broken ? broken[i] : 0;
        for (let dir = 1; dir <= 2; dir++) {
          if (dir === 1 ? c + 1 >= cols : r + 1 >= rows) continue;
          if (bits & dir) continue;
          const b = dir === 1 ? i + 1 : i + cols;
          const ax = p[2 * i], ay = p[2 * i + 1], bx = p[2 * b], by = p[2 * b + 1];
          const dx = bx - ax, dy = by - ay;
          const s = Math.sqrt(dx * dx + dy * dy) * k.invRest - k.restOne;
          const t = s * (s > 0 ? k.invStretch : k.invCompress);
          out[j] = ax; out[j + 1] = ay; out[j + 2] = t;
          out[j + 3] = bx; out[j + 4] = by; out[j + 5] = t;
          j += 6;
        }
      }
    }
    const plain = f.plain ? this.palette.plain : null;
    this._lines(out.subarray(0, j), "lines", plain || [0, 0, 0, -1], 1);
  }

  _marks(marks, dpr) {
    // [mode, colour, point size (CSS px), x y 0 triples]
    for (const [mode, colour, size, data] of marks) {
      if (data.length) this._lines(data, mode, colour, size * dpr);
    }
  }

  _lines(data, mode, colour, size) {
    const gl = this.gl, u = this.marks;
    gl.useProgram(u.prog);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    gl.uniform4fv(u.xf, this.xf);
    gl.bindBuffer(gl.ARRAY_BUFFER, mode === "lines" && colour[3] < 0 ? this.vbo : this.markVbo);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STREAM_DRAW);
    gl.enableVertexAttribArray(u.pos);
    gl.vertexAttribPointer(u.pos, 2, gl.FLOAT, false, 12, 0);
    gl.enableVertexAttribArray(u.t);
    gl.vertexAttribPointer(u.t, 1, gl.FLOAT, false, 12, 8);
    gl.uniform4f(u.colour, colour[0], colour[1], colour[2], colour[3] ?? 1);
    gl.uniform1f(u.size, size);
    gl.uniform1f(u.round, mode === "points" ? 1 : 0);
    const glMode = { points: gl.POINTS, lines: gl.LINES, strip: gl.LINE_STRIP }[mode];
    gl.drawArrays(glMode, 0, data.length / 3);
  }
}
