"""The graphics sweep's frame bodies and its lazy link to the viewer, imported only when a
``draw`` point runs: without Qt or OpenGL the harness still runs and says why it did not."""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable

from ..errors import ConfigError


class EglLineRenderer:
    """The viewer's per-frame OpenGL work where Qt cannot run (a GPU server: EGL, no X):
    the positions copied to the host into one vertex buffer, every spring drawn as a line,
    the framebuffer read back to finish the frame. No strain colours or text readout."""

    VERTEX = """#version 330
    uniform vec4 fit;  // x scale, y scale, x offset, y offset
    in vec2 in_pos;
    void main() { gl_Position = vec4(in_pos * fit.xy + fit.zw, 0.0, 1.0); }
    """
    FRAGMENT = """#version 330
    uniform vec4 line_colour;
    out vec4 colour;
    void main() { colour = line_colour; }
    """
    FILL = 0.9  # the share of the frame's width and height the fitted cloth fills

    def __init__(self, sim, width: int, height: int) -> None:
        import moderngl
        import numpy as np

        from softbody.grid import spring_pairs
        from softbody.viewer import colours

        self._np, self._lines, self._sim = np, moderngl.LINES, sim
        self._ctx = _egl_context()
        self.gl_renderer = f"{self._ctx.info['GL_RENDERER']} (EGL, no Qt)"
        rows, cols = sim.shape
        self._prog = self._ctx.program(vertex_shader=self.VERTEX, fragment_shader=self.FRAGMENT)
        self._vbo = self._ctx.buffer(reserve=rows * cols * 8, dynamic=True)
        self._ibo = self._ctx.buffer(spring_pairs(rows, cols).astype(np.uint32).tobytes())
        self._vao = self._ctx.vertex_array(
            self._prog, [(self._vbo, "2f", "in_pos")], index_buffer=self._ibo, index_element_size=4
        )
        self._fbo = self._ctx.simple_framebuffer((width, height))
        self._prog["line_colour"].value = colours.PLAIN_COLOUR  # type: ignore[union-attr]
        self._background = colours.BACKGROUND

    def render(self):
        """Draw the current state; returns the frame, (height, width, 4) uint8 RGBA."""
        pos = self._sim.positions
        lo, hi = pos.reshape(-1, 2).min(axis=0), pos.reshape(-1, 2).max(axis=0)
        scale = 2 * self.FILL / self._np.maximum(hi - lo, 1e-6)
        offset = -self.FILL - lo * scale
        self._prog["fit"].value = (*scale.tolist(), *offset.tolist())
        self._vbo.write(pos)
        self._fbo.use()
        self._fbo.clear(*self._background)
        self._vao.render(self._lines)
        w, h = self._fbo.size
        return self._np.frombuffer(self._fbo.read(components=4), self._np.uint8).reshape(h, w, 4)

    def close(self) -> None:
        self._ctx.release()


def _egl_context():
    import moderngl

    # moderngl's stub types each keyword setting as a dict
    return moderngl.create_standalone_context(backend="egl")  # type: ignore[arg-type]


def _egl_renderer() -> tuple[Callable | None, str | None]:
    try:
        _egl_context().release()
    except Exception as exc:  # noqa: BLE001 - no moderngl, no EGL: the reason is reported
        return None, f"no EGL either ({type(exc).__name__}: {exc})"
    return EglLineRenderer, None


def find_offscreen_renderer() -> tuple[Callable | None, str | None]:
    """(factory, None) where a frame can be drawn offscreen here, else (None, reason): the
    viewer's own frame (``softbody.viewer.app.FrameRenderer``, as ``softbody view`` draws
    it) where Qt and OpenGL work, else the same GL work through EGL."""
    factory, reason = _viewer_renderer()
    if factory is None:
        factory, egl_reason = _egl_renderer()
        reason = None if factory else f"{reason}; {egl_reason}"
    return factory, reason


def _viewer_renderer() -> tuple[Callable | None, str | None]:
    """The viewer's own offscreen frame, or the reason it cannot draw here."""
    if not any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")):
        os.environ["QT_QPA_PLATFORM"] = "offscreen"  # set before Qt loads
    try:
        environment = importlib.import_module("softbody.viewer.environment")
        environment.application()  # shares GL contexts, so every point's window draws
        environment.check_opengl()
        app = importlib.import_module("softbody.viewer.app")
        importlib.import_module("softbody.viewer.window")
    except Exception as exc:  # noqa: BLE001 - ImportError, no display, no OpenGL: all say why
        return None, (
            f"the viewer cannot draw here ({type(exc).__name__}: {exc}); it needs "
            "pip install 'softbody[viewer]' and OpenGL on a display or under xvfb-run"
        )
    return app.FrameRenderer, None


def frame_function(sim, substeps: int, mode: str, renderer=None) -> Callable[[int], None]:
    """``run(n)``: n frames of ``substeps`` steps, each followed by what ``mode`` draws:
    nothing, the host copy every viewer makes, or ``renderer``'s frame."""
    if mode not in ("physics", "readback", "draw") or (mode == "draw" and renderer is None):
        raise ConfigError("mode", mode, "physics, readback, or draw with a renderer")
    after = {"readback": lambda: sim.positions, "draw": getattr(renderer, "render", None)}.get(mode)

    def run(n: int) -> None:
        for _ in range(n):
            sim.step(substeps)
            if after is not None:
                after()

    return run
