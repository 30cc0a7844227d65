"""The cloth in OpenGL 3.3: springs, pins, the grab, obstacles, and the readout's images.

Made once per GL context (the window's, or the offscreen canvas's); each frame only
the positions are uploaded (rows * cols * 8 bytes) and a few uniforms set. The
springs are static index lists over that one vertex buffer (GL_LINES), one per
family (structural right and down; shear and bend springs where they are on and
drawn). The vertex shader at a spring's first point fetches the other end from the
same buffer (as a buffer texture), so the strain colour costs no CPU work and no
extra upload; the line takes that vertex's colour (``flat``).

Torn springs are left out of the lists: the lists of a family are rebuilt only in a
frame where one of its springs tore (``set_springs`` compares the torn-spring bits
with the last frame's), so a cloth that cannot tear, or is not tearing now, costs
nothing more than before. Obstacles (the floor, circles) are a few dozen vertices:
a filled shape under the cloth, and its outline.

The lines are drawn in chunks with a glFlush between them: a software rasteriser
(Mesa's llvmpipe) then rasterises one chunk on its worker threads while the next is
being set up, which took a 256x256 cloth from 27 to 45 frames/s on a 2-core machine.
"""

from __future__ import annotations

import ctypes

import numpy as np
from OpenGL import GL
from OpenGL.GL import shaders

from . import colours
from .geometry import CIRCLE_SEGMENTS, FAMILIES, circle_outline, family_indices

CHUNK_LINES = 32768  # lines per draw call, flushed between calls (see above)
PIN_SIZE_PX = 7.0
GRAB_SIZE_PX = 9.0
#: Shear and bend springs are drawn this much darker than the structural ones, so
#: the structure still reads through the diagonals.
EXTRA_SPRING_DIM = 0.6
#: A floor's fill reaches this far below the view's bottom edge (world units, scaled
#: by the view's height) so a pan never shows its end.
FLOOR_BELOW_VIEW = 1.0

_SPRINGS_VS = """#version 330 core
layout(location = 0) in vec2 a_position;
uniform samplerBuffer u_positions;
uniform mat4 u_mvp;
uniform int u_neighbour;    // 1: horizontal springs, cols: vertical springs
uniform int u_last;         // rows * cols - 1
uniform float u_inv_rest;   // 1 / rest_length (1 when rest_length is 0 ...)
uniform float u_rest_one;   // 1 (... and 0 then: strain is the length itself)
uniform float u_inv_scale;  // 1 / the strain that gets the full colour
uniform float u_inv_compress;  // 1 / the compression that gets it (at most 100%)
uniform float u_by_strain;  // 1: colour by strain, 0: plain
uniform vec4 u_plain;
uniform vec3 u_neutral;
uniform vec3 u_stretch;
uniform vec3 u_compress;
uniform float u_dim;        // 1 for structural springs, EXTRA_SPRING_DIM for the others
flat out vec4 v_colour;
void main() {
    vec2 q = texelFetch(u_positions, min(gl_VertexID + u_neighbour, u_last)).xy;
    float s = length(q - a_position) * u_inv_rest - u_rest_one;
    float t = clamp(s * (s > 0.0 ? u_inv_scale : u_inv_compress), -1.0, 1.0);
    vec3 c = u_neutral + max(t, 0.0) * (u_stretch - u_neutral)
                       + max(-t, 0.0) * (u_compress - u_neutral);
    v_colour = mix(u_plain, vec4(c, 1.0), u_by_strain) * vec4(vec3(u_dim), 1.0);
    gl_Position = u_mvp * vec4(a_position, 0.0, 1.0);
}
"""
_SPRINGS_FS = """#version 330 core
flat in vec4 v_colour;
out vec4 frag_colour;
void main() { frag_colour = v_colour; }
"""
_MARKER_VS = """#version 330 core
layout(location = 0) in vec2 a_position;
uniform mat4 u_mvp;
uniform float u_point_px;
void main() {
    gl_Position = u_mvp * vec4(a_position, 0.0, 1.0);
    gl_PointSize = u_point_px;
}
"""
_MARKER_FS = """#version 330 core
uniform vec4 u_colour;
uniform float u_round;  // 1 for round points, 0 for lines
out vec4 frag_colour;
void main() {
    if (u_round > 0.5 && length(gl_PointCoord - vec2(0.5)) > 0.5) discard;
    frag_colour = u_colour;
}
"""
_OVERLAY_VS = """#version 330 core
layout(location = 0) in vec2 a_pixel;
layout(location = 1) in vec2 a_uv;
uniform vec2 u_viewport;
out vec2 v_uv;
void main() {
    v_uv = a_uv;
    gl_Position = vec4(2.0 * a_pixel.x / u_viewport.x - 1.0, 1.0 - 2.0 * a_pixel.y / u_viewport.y,
                       0.0, 1.0);
}
"""
_OVERLAY_FS = """#version 330 core
uniform sampler2D u_image;
in vec2 v_uv;
out vec4 frag_colour;
void main() { frag_colour = texture(u_image, v_uv); }
"""


def _program(vs: str, fs: str):
    return shaders.compileProgram(
        shaders.compileShader(vs, GL.GL_VERTEX_SHADER),
        shaders.compileShader(fs, GL.GL_FRAGMENT_SHADER),
        validate=False,
    )


class _Uniforms:
    """A program's uniform locations, looked up once."""

    def __init__(self, program, names: str) -> None:
        for name in names.split():
            setattr(self, name, GL.glGetUniformLocation(program, f"u_{name}"))


class ClothRenderer:
    """GL objects for a rows x cols cloth; call every method with its context current."""

    def __init__(self, rows: int, cols: int, rest_length: float) -> None:
        self.rows, self.cols = rows, cols
        n = rows * cols
        self._springs = _program(_SPRINGS_VS, _SPRINGS_FS)
        self._su = _Uniforms(
            self._springs,
            "positions mvp neighbour last inv_rest rest_one inv_scale inv_compress by_strain "
            "plain neutral stretch compress dim",
        )
        self._markers = _program(_MARKER_VS, _MARKER_FS)
        self._mu = _Uniforms(self._markers, "mvp point_px colour round")
        self._overlay = _program(_OVERLAY_VS, _OVERLAY_FS)
        self._ou = _Uniforms(self._overlay, "viewport image")
        self.rest_length = rest_length

        # positions: one vertex buffer, also read as a buffer texture by the shader
        self._vao = GL.glGenVertexArrays(1)
        GL.glBindVertexArray(self._vao)
        self._vbo = GL.glGenBuffers(1)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._vbo)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, n * 8, None, GL.GL_STREAM_DRAW)
        GL.glEnableVertexAttribArray(0)
        GL.glVertexAttribPointer(0, 2, GL.GL_FLOAT, False, 0, None)
        self._tex = GL.glGenTextures(1)
        GL.glBindTexture(GL.GL_TEXTURE_BUFFER, self._tex)
        GL.glTexBuffer(GL.GL_TEXTURE_BUFFER, GL.GL_RG32F, self._vbo)
        self._ibo = GL.glGenBuffers(1)
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, self._ibo)
        self.strides = (0, 0)
        self.kinds: frozenset[str] = frozenset()
        self.segments_drawn = 0  # springs in the lists drawn each frame
        self._broken: np.ndarray | None = None
        self._family_lists: dict[str, np.ndarray] = {}  # family name -> its index list
        self._lists: list[tuple] = []
        self.set_springs(frozenset({"structural"}), 1, 1)

        # pins: their own index list over the same vertices, rebuilt when the mask changes
        self._pin_vao = GL.glGenVertexArrays(1)
        GL.glBindVertexArray(self._pin_vao)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._vbo)
        GL.glEnableVertexAttribArray(0)
        GL.glVertexAttribPointer(0, 2, GL.GL_FLOAT, False, 0, None)
        self._pin_ibo = GL.glGenBuffers(1)
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, self._pin_ibo)
        self._pin_mask: np.ndarray | None = None
        self._pin_count = 0

        # the grab: the held point and the cursor
        self._grab_xy = np.zeros((2, 2), np.float32)
        self._grab_on = False
        self._grab_vao = GL.glGenVertexArrays(1)
        GL.glBindVertexArray(self._grab_vao)
        self._grab_vbo = GL.glGenBuffers(1)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._grab_vbo)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, self._grab_xy.nbytes, None, GL.GL_DYNAMIC_DRAW)
        GL.glEnableVertexAttribArray(0)
        GL.glVertexAttribPointer(0, 2, GL.GL_FLOAT, False, 0, None)

        # overlay images: one textured quad each, in pixels
        self._quad = np.zeros((4, 4), np.float32)  # x, y, u, v
        self._quad_vao = GL.glGenVertexArrays(1)
        GL.glBindVertexArray(self._quad_vao)
        self._quad_vbo = GL.glGenBuffers(1)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._quad_vbo)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, self._quad.nbytes, None, GL.GL_DYNAMIC_DRAW)
        GL.glEnableVertexAttribArray(0)
        GL.glVertexAttribPointer(0, 2, GL.GL_FLOAT, False, 16, None)
        GL.glEnableVertexAttribArray(1)
        GL.glVertexAttribPointer(1, 2, GL.GL_FLOAT, False, 16, ctypes.c_void_p(8))
        self._textures: dict[int, tuple[int, int, int]] = {}  # cacheKey -> (tex, w, h)

        # obstacles: each circle's outline, then the floor's quad (4 vertices, per frame)
        self._obstacle_vao = GL.glGenVertexArrays(1)
        GL.glBindVertexArray(self._obstacle_vao)
        self._obstacle_vbo = GL.glGenBuffers(1)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._obstacle_vbo)
        GL.glEnableVertexAttribArray(0)
        GL.glVertexAttribPointer(0, 2, GL.GL_FLOAT, False, 0, None)
        self.obstacles: tuple = ((), None)  # (circles, floor) being drawn
        self._floor_quad = np.zeros((4, 2), np.float32)
        self.set_obstacles((), None)
        GL.glBindVertexArray(0)

    # --- per frame ------------------------------------------------------------------
    def set_strides(self, row_stride: int, col_stride: int) -> None:
        """Draw the horizontal springs of every row_stride-th row and the vertical ones
        of every col_stride-th column (1, 1: every spring)."""
        self.set_springs(self.kinds, row_stride, col_stride, self._broken)

    def set_springs(
        self,
        kinds: frozenset[str],
        row_stride: int = 1,
        col_stride: int = 1,
        broken: np.ndarray | None = None,
    ) -> None:
        """Which springs to draw: the families of these kinds ("structural", "shear",
        "bend"), the strides (see family_indices), and without the torn ones (``broken``:
        Simulation.broken_springs, or None when nothing can tear). Only what changed
        since the last call is rebuilt; a call that changes nothing costs a comparison."""
        strides = (row_stride, col_stride)
        old = self._broken
        same_bits = (old is None and broken is None) or (
            old is not None and broken is not None and np.array_equal(old, broken)
        )
        if kinds == self.kinds and strides == self.strides and same_bits:
            return
        if strides != self.strides:
            self._family_lists.clear()
        elif not same_bits:  # only the families with a spring that changed
            if old is None or broken is None:
                self._family_lists.clear()
            else:
                changed = int(np.bitwise_or.reduce(old ^ broken, axis=None))
                for f in FAMILIES:
                    if changed & f.bit:
                        self._family_lists.pop(f.name, None)
        self.kinds, self.strides = frozenset(kinds), strides
        self._broken = None if broken is None else broken.copy()
        self._upload_lists()

    def _upload_lists(self) -> None:
        parts, self._lists, first = [], [], 0
        for f in FAMILIES:
            if f.kind not in self.kinds:
                continue
            idx = self._family_lists.get(f.name)
            if idx is None:
                idx = family_indices(self.rows, self.cols, f, *self.strides, self._broken)
                self._family_lists[f.name] = idx
            rest = self.rest_length * f.rest_factor
            inv_rest, rest_one = (1.0 / rest, 1.0) if rest > 0 else (1.0, 0.0)
            dim = 1.0 if f.kind == "structural" else EXTRA_SPRING_DIM
            self._lists.append((f.neighbour(self.cols), first, len(idx), inv_rest, rest_one, dim))
            parts.append(idx)
            first += len(idx)
        self.segments_drawn = first // 2
        both = np.concatenate(parts) if parts else np.zeros(0, np.uint32)
        GL.glBindVertexArray(self._vao)
        data = both if len(both) else None
        GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, max(both.nbytes, 4), data, GL.GL_STATIC_DRAW)
        GL.glBindVertexArray(0)

    def set_obstacles(self, circles, floor: float | None) -> None:
        """The circles ((x, y, radius), ...) and floor height (or None) to draw."""
        if (tuple(circles), floor) == self.obstacles:
            return
        self.obstacles = (tuple(circles), floor)
        outlines = [circle_outline(*c) for c in circles]
        data = np.concatenate([*outlines, self._floor_quad]).astype(np.float32)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._obstacle_vbo)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, data.nbytes, data, GL.GL_DYNAMIC_DRAW)

    def _set_floor_quad(self, view_rect) -> None:
        """The floor's quad across the view: its top edge at the floor, the rest below."""
        left, right, bottom, top = view_rect
        floor = self.obstacles[1]
        below = min(bottom, floor) - FLOOR_BELOW_VIEW * (top - bottom)
        q = self._floor_quad
        q[:] = ((left, floor), (right, floor), (left, below), (right, below))
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._obstacle_vbo)
        offset = len(self.obstacles[0]) * CIRCLE_SEGMENTS * 8
        GL.glBufferSubData(GL.GL_ARRAY_BUFFER, offset, q.nbytes, q)

    def set_positions(self, positions: np.ndarray) -> None:
        """Upload (rows, cols, 2) float32 positions."""
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._vbo)
        GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, positions.nbytes, positions)

    def set_pins(self, pinned: np.ndarray) -> None:
        if self._pin_mask is not None and np.array_equal(pinned, self._pin_mask):
            return
        self._pin_mask = pinned.copy()
        idx = np.flatnonzero(pinned.ravel()).astype(np.uint32)
        self._pin_count = len(idx)
        GL.glBindVertexArray(self._pin_vao)
        GL.glBufferData(
            GL.GL_ELEMENT_ARRAY_BUFFER,
            max(idx.nbytes, 4),
            idx if len(idx) else None,
            GL.GL_DYNAMIC_DRAW,
        )
        GL.glBindVertexArray(0)

    def set_grab(self, point: tuple[float, float] | None, target=None) -> None:
        self._grab_on = point is not None
        if self._grab_on:
            self._grab_xy[0] = point
            self._grab_xy[1] = target
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._grab_vbo)
            GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, self._grab_xy.nbytes, self._grab_xy)

    def draw(
        self,
        mvp: np.ndarray,
        viewport: tuple[int, int],
        *,
        strain_scale: float,
        by_strain: bool,
        overlays=(),
        dpr: float = 1.0,
        origin: tuple[int, int] = (0, 0),
        view_rect: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Clear and draw the frame into the bound framebuffer: a w x h viewport (device
        pixels) whose bottom-left corner is at ``origin``; overlays: (QImage, x, y),
        x and y in device pixels from the viewport's top-left; ``view_rect``: the world
        rectangle shown (left, right, bottom, top), which a floor spans."""
        w, h = viewport
        GL.glViewport(*origin, w, h)
        GL.glEnable(GL.GL_SCISSOR_TEST)  # the clear stays inside the viewport
        GL.glScissor(*origin, w, h)
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glDisable(GL.GL_BLEND)
        GL.glClearColor(*colours.BACKGROUND)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT)
        self._draw_obstacles(mvp, view_rect)
        self._draw_springs(mvp, strain_scale, by_strain)
        self._draw_markers(mvp, dpr)
        self._draw_overlays(overlays, w, h)
        GL.glDisable(GL.GL_SCISSOR_TEST)
        GL.glBindVertexArray(0)
        GL.glUseProgram(0)

    def _draw_springs(self, mvp, strain_scale: float, by_strain: bool) -> None:
        u = self._su
        GL.glUseProgram(self._springs)
        GL.glUniformMatrix4fv(u.mvp, 1, False, mvp)
        GL.glUniform1i(u.last, self.rows * self.cols - 1)
        GL.glUniform1f(u.inv_scale, 1.0 / strain_scale)
        GL.glUniform1f(u.inv_compress, 1.0 / min(strain_scale, colours.MAX_COMPRESSION))
        GL.glUniform1f(u.by_strain, 1.0 if by_strain else 0.0)
        GL.glUniform4f(u.plain, *colours.PLAIN_COLOUR)
        GL.glUniform3f(u.neutral, *colours.NEUTRAL_COLOUR)
        GL.glUniform3f(u.stretch, *colours.STRETCH_COLOUR)
        GL.glUniform3f(u.compress, *colours.COMPRESS_COLOUR)
        GL.glActiveTexture(GL.GL_TEXTURE0)
        GL.glBindTexture(GL.GL_TEXTURE_BUFFER, self._tex)
        GL.glUniform1i(u.positions, 0)
        GL.glBindVertexArray(self._vao)
        for neighbour, first, count, inv_rest, rest_one, dim in self._lists:
            GL.glUniform1i(u.neighbour, neighbour)
            GL.glUniform1f(u.inv_rest, inv_rest)
            GL.glUniform1f(u.rest_one, rest_one)
            GL.glUniform1f(u.dim, dim)
            for start in range(0, count, 2 * CHUNK_LINES):
                n = min(2 * CHUNK_LINES, count - start)
                offset = ctypes.c_void_p(4 * (first + start))
                GL.glDrawElements(GL.GL_LINES, n, GL.GL_UNSIGNED_INT, offset)
                GL.glFlush()

    def _draw_obstacles(self, mvp, view_rect) -> None:
        circles, floor = self.obstacles
        if not circles and (floor is None or view_rect is None):
            return
        u = self._mu
        GL.glUseProgram(self._markers)
        GL.glUniformMatrix4fv(u.mvp, 1, False, mvp)
        GL.glUniform1f(u.round, 0.0)
        GL.glBindVertexArray(self._obstacle_vao)
        n = CIRCLE_SEGMENTS
        if floor is not None and view_rect is not None:
            self._set_floor_quad(view_rect)
            GL.glUniform4f(u.colour, *colours.OBSTACLE_FILL)
            GL.glDrawArrays(GL.GL_TRIANGLE_STRIP, len(circles) * n, 4)
            GL.glUniform4f(u.colour, *colours.OBSTACLE_COLOUR)
            GL.glDrawArrays(GL.GL_LINES, len(circles) * n, 2)
        for i in range(len(circles)):
            GL.glUniform4f(u.colour, *colours.OBSTACLE_FILL)
            GL.glDrawArrays(GL.GL_TRIANGLE_FAN, i * n, n)  # a circle is convex
            GL.glUniform4f(u.colour, *colours.OBSTACLE_COLOUR)
            GL.glDrawArrays(GL.GL_LINE_LOOP, i * n, n)

    def _draw_markers(self, mvp, dpr: float) -> None:
        if not (self._pin_count or self._grab_on):
            return
        u = self._mu
        GL.glUseProgram(self._markers)
        GL.glEnable(GL.GL_PROGRAM_POINT_SIZE)
        GL.glUniformMatrix4fv(u.mvp, 1, False, mvp)
        if self._grab_on:
            GL.glBindVertexArray(self._grab_vao)
            GL.glUniform4f(u.colour, *colours.GRAB_COLOUR)
            GL.glUniform1f(u.round, 0.0)
            GL.glDrawArrays(GL.GL_LINES, 0, 2)
            GL.glUniform1f(u.round, 1.0)
            GL.glUniform1f(u.point_px, GRAB_SIZE_PX * dpr)
            GL.glDrawArrays(GL.GL_POINTS, 1, 1)
        if self._pin_count:
            GL.glBindVertexArray(self._pin_vao)
            GL.glUniform4f(u.colour, *colours.PIN_COLOUR)
            GL.glUniform1f(u.round, 1.0)
            GL.glUniform1f(u.point_px, PIN_SIZE_PX * dpr)
            GL.glDrawElements(GL.GL_POINTS, self._pin_count, GL.GL_UNSIGNED_INT, None)
        GL.glDisable(GL.GL_PROGRAM_POINT_SIZE)

    def _draw_overlays(self, overlays, w: int, h: int) -> None:
        if not overlays:
            return
        GL.glUseProgram(self._overlay)
        GL.glEnable(GL.GL_BLEND)
        GL.glBlendFunc(GL.GL_ONE, GL.GL_ONE_MINUS_SRC_ALPHA)  # premultiplied images
        GL.glUniform2f(self._ou.viewport, float(w), float(h))
        GL.glUniform1i(self._ou.image, 0)
        GL.glActiveTexture(GL.GL_TEXTURE0)
        GL.glBindVertexArray(self._quad_vao)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._quad_vbo)
        for image, x, y in overlays:
            tex, iw, ih = self._texture(image)
            q = self._quad
            q[:, 0] = (x, x + iw, x, x + iw)
            q[:, 1] = (y, y, y + ih, y + ih)
            q[:, 2] = (0.0, 1.0, 0.0, 1.0)
            q[:, 3] = (0.0, 0.0, 1.0, 1.0)
            GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, q.nbytes, q)
            GL.glBindTexture(GL.GL_TEXTURE_2D, tex)
            GL.glDrawArrays(GL.GL_TRIANGLE_STRIP, 0, 4)
        GL.glDisable(GL.GL_BLEND)

    def _texture(self, image) -> tuple[int, int, int]:
        """The GL texture of a QImage, uploaded once per distinct image."""
        from PySide6 import QtGui

        key = image.cacheKey()
        hit = self._textures.get(key)
        if hit is not None:
            return hit
        if len(self._textures) > 8:  # readouts change; keep only the recent ones
            GL.glDeleteTextures([t for t, _, _ in self._textures.values()])
            self._textures.clear()
        img = image.convertToFormat(QtGui.QImage.Format.Format_RGBA8888_Premultiplied)
        w, h = img.width(), img.height()
        data = np.frombuffer(img.constBits(), np.uint8, count=img.bytesPerLine() * h)
        data = np.ascontiguousarray(data.reshape(h, img.bytesPerLine())[:, : 4 * w])
        tex = GL.glGenTextures(1)
        GL.glBindTexture(GL.GL_TEXTURE_2D, tex)
        for param in (GL.GL_TEXTURE_MIN_FILTER, GL.GL_TEXTURE_MAG_FILTER):
            GL.glTexParameteri(GL.GL_TEXTURE_2D, param, GL.GL_NEAREST)
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 4)
        GL.glTexImage2D(
            GL.GL_TEXTURE_2D, 0, GL.GL_RGBA8, w, h, 0, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, data
        )
        self._textures[key] = (tex, w, h)
        return tex, w, h

    # --- reading back ---------------------------------------------------------------
    def read_rgb(self, w: int, h: int, out: np.ndarray | None = None, y0: int = 0) -> np.ndarray:
        """w x h pixels of the bound framebuffer from row y0 (counted from the bottom)
        as uint8 (h, w, 3), top row first."""
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        raw = GL.glReadPixels(0, y0, w, h, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        flipped = np.frombuffer(raw, np.uint8).reshape(h, w, 3)[::-1]
        if out is None:
            return flipped.copy()
        np.copyto(out, flipped)
        return out

    def release(self) -> None:
        GL.glDeleteTextures([self._tex, *(t for t, _, _ in self._textures.values())])
        buffers = [self._vbo, self._ibo, self._pin_ibo, self._grab_vbo, self._quad_vbo]
        GL.glDeleteBuffers(6, [*buffers, self._obstacle_vbo])
        arrays = [self._vao, self._pin_vao, self._grab_vao, self._quad_vao, self._obstacle_vao]
        GL.glDeleteVertexArrays(5, arrays)
        for program in (self._springs, self._markers, self._overlay):
            GL.glDeleteProgram(program)
        self._textures.clear()
