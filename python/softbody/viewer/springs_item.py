"""One GL item that draws every spring as a line, coloured by its strain in the shader.

Like pyqtgraph's ``GLLinePlotItem(mode='lines')`` (one ``GL_LINES`` draw call for the
whole cloth, data replaced with ``setData`` each frame), but leaner where a software
rasteriser feels it: 2D positions instead of 3D, one float of strain per vertex instead
of four of colour (the shader maps strain to colour, mirroring
:func:`softbody.viewer.geometry.strain_colours`), and no blending. On Mesa's llvmpipe
that halves the bytes uploaded per frame and saves the CPU-side colour computation.
"""

from __future__ import annotations

import numpy as np
from OpenGL import GL
from OpenGL.GL import shaders
from pyqtgraph.opengl import GLGraphicsItem
from PySide6 import QtGui, QtOpenGL

from .geometry import (
    COMPRESS_COLOUR,
    NEUTRAL_COLOUR,
    PLAIN_COLOUR,
    STRAIN_FULL_SCALE,
    STRETCH_COLOUR,
)

OPAQUE_FLAT = {GL.GL_DEPTH_TEST: False, GL.GL_BLEND: False, GL.GL_CULL_FACE: False}

_VERTEX_BODY = """
uniform mat4 u_mvp;
uniform float u_by_strain;
uniform float u_inv_full_scale;
uniform vec4 u_plain;
uniform vec3 u_neutral;
uniform vec3 u_stretch;
uniform vec3 u_compress;
void main() {
    float t = clamp(a_strain * u_inv_full_scale, -1.0, 1.0);
    vec3 c = u_neutral + max(t, 0.0) * (u_stretch - u_neutral)
                       + max(-t, 0.0) * (u_compress - u_neutral);
    v_color = mix(u_plain, vec4(c, 1.0), u_by_strain);
    gl_Position = u_mvp * vec4(a_position, 0.0, 1.0);
}
"""
_SHADERS = {
    # GLSL 1.20 (OpenGL 2.1, the oldest pyqtgraph supports) and GLSL 1.40 (3.1+)
    "legacy": (
        "#version 120\nattribute vec2 a_position;\nattribute float a_strain;\n"
        "varying vec4 v_color;\n" + _VERTEX_BODY,
        "#version 120\nvarying vec4 v_color;\nvoid main() { gl_FragColor = v_color; }\n",
    ),
    "core": (
        "#version 140\nin vec2 a_position;\nin float a_strain;\nout vec4 v_color;\n" + _VERTEX_BODY,
        "#version 140\nin vec4 v_color;\nout vec4 frag_color;\n"
        "void main() { frag_color = v_color; }\n",
    ),
    "es3": (
        "#version 300 es\nin vec2 a_position;\nin float a_strain;\nout vec4 v_color;\n"
        + _VERTEX_BODY,
        "#version 300 es\nprecision mediump float;\nin vec4 v_color;\nout vec4 frag_color;\n"
        "void main() { frag_color = v_color; }\n",
    ),
}
_LOC_POSITION, _LOC_STRAIN = 0, 1


class SpringLinesItem(GLGraphicsItem.GLGraphicsItem):
    """Line segments from consecutive vertex pairs; colour plain or by per-vertex strain."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        self.setGLOptions(OPAQUE_FLAT)
        self.width = float(width)
        self.colour_by_strain = True
        self.plain_colour = tuple(PLAIN_COLOUR)
        self._pos: np.ndarray | None = None
        self._strain: np.ndarray | None = None
        self._dirty_pos = self._dirty_strain = False
        self._program = None
        self._vbo_pos = QtOpenGL.QOpenGLBuffer(QtOpenGL.QOpenGLBuffer.Type.VertexBuffer)
        self._vbo_strain = QtOpenGL.QOpenGLBuffer(QtOpenGL.QOpenGLBuffer.Type.VertexBuffer)
        for vbo in (self._vbo_pos, self._vbo_strain):
            vbo.setUsagePattern(QtOpenGL.QOpenGLBuffer.UsagePattern.StreamDraw)

    def setData(self, pos=None, strain=None, colour_by_strain: bool | None = None) -> None:  # noqa: N802
        """pos: float32 (2k, 2) segment ends; strain: float32 (2k,) (needed when colouring)."""
        if pos is not None:
            self._pos = np.ascontiguousarray(pos, dtype=np.float32)
            self._dirty_pos = True
        if strain is not None:
            self._strain = np.ascontiguousarray(strain, dtype=np.float32)
            self._dirty_strain = True
        if colour_by_strain is not None:
            self.colour_by_strain = bool(colour_by_strain)
        self.update()

    # --- GL ----------------------------------------------------------------------
    def _compile(self):
        ctx = QtGui.QOpenGLContext.currentContext()
        fmt = ctx.format()
        if ctx.isOpenGLES():
            kind = "es3"
        else:
            kind = "core" if (fmt.majorVersion(), fmt.minorVersion()) >= (3, 1) else "legacy"
        vs, fs = _SHADERS[kind]
        program = shaders.compileProgram(
            shaders.compileShader(vs, GL.GL_VERTEX_SHADER),
            shaders.compileShader(fs, GL.GL_FRAGMENT_SHADER),
            validate=False,
        )
        GL.glBindAttribLocation(program, _LOC_POSITION, "a_position")
        GL.glBindAttribLocation(program, _LOC_STRAIN, "a_strain")
        GL.glLinkProgram(program)
        return program

    @staticmethod
    def _upload(vbo, arr: np.ndarray) -> None:
        if not vbo.isCreated():
            vbo.create()
        vbo.bind()
        if vbo.size() != arr.nbytes:
            vbo.allocate(arr, arr.nbytes)
        else:
            vbo.write(0, arr, arr.nbytes)
        vbo.release()

    def paint(self) -> None:
        if self._pos is None or len(self._pos) == 0:
            return
        self.setupGLState()
        if self._program is None:
            self._program = self._compile()
        by_strain = self.colour_by_strain and self._strain is not None
        if self._dirty_pos:
            self._upload(self._vbo_pos, self._pos)
            self._dirty_pos = False
        if by_strain and self._dirty_strain:
            self._upload(self._vbo_strain, self._strain)
            self._dirty_strain = False

        mvp = np.array(self.mvpMatrix().data(), dtype=np.float32)
        GL.glUseProgram(self._program)
        try:
            loc = GL.glGetUniformLocation
            p = self._program
            GL.glUniformMatrix4fv(loc(p, "u_mvp"), 1, False, mvp)
            GL.glUniform1f(loc(p, "u_by_strain"), 1.0 if by_strain else 0.0)
            GL.glUniform1f(loc(p, "u_inv_full_scale"), 1.0 / STRAIN_FULL_SCALE)
            GL.glUniform4f(loc(p, "u_plain"), *self.plain_colour)
            GL.glUniform3f(loc(p, "u_neutral"), *NEUTRAL_COLOUR)
            GL.glUniform3f(loc(p, "u_stretch"), *STRETCH_COLOUR)
            GL.glUniform3f(loc(p, "u_compress"), *COMPRESS_COLOUR)

            self._vbo_pos.bind()
            GL.glVertexAttribPointer(_LOC_POSITION, 2, GL.GL_FLOAT, False, 0, None)
            self._vbo_pos.release()
            GL.glEnableVertexAttribArray(_LOC_POSITION)
            if by_strain:
                self._vbo_strain.bind()
                GL.glVertexAttribPointer(_LOC_STRAIN, 1, GL.GL_FLOAT, False, 0, None)
                self._vbo_strain.release()
                GL.glEnableVertexAttribArray(_LOC_STRAIN)
            else:
                GL.glVertexAttrib1f(_LOC_STRAIN, 0.0)
            if self.width != 1.0:
                GL.glLineWidth(self.width)
            GL.glDrawArrays(GL.GL_LINES, 0, len(self._pos))
            GL.glDisableVertexAttribArray(_LOC_POSITION)
            if by_strain:
                GL.glDisableVertexAttribArray(_LOC_STRAIN)
            if self.width != 1.0:
                GL.glLineWidth(1.0)
        finally:
            GL.glUseProgram(0)
