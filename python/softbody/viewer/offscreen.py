"""Frames drawn without a window: a GL context on an offscreen surface, a framebuffer
of the video's size, and the same Stage as the window (``softbody record``). Several
sources are drawn side by side, one panel each (a comparison of engines)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from OpenGL import GL
from PySide6 import QtGui, QtOpenGL

from .colours import BACKGROUND
from .controller import FrameSource
from .stage import Stage


class OffscreenCanvas:
    """Renders FrameSources' frames, side by side, to uint8 (h, w, 3) arrays."""

    def __init__(
        self,
        sources: FrameSource | Sequence[FrameSource],
        size: tuple[int, int],
        *,
        video_fps: float | None = None,
        strain_scale: float | None = None,
        all_springs: bool = False,
    ) -> None:
        from .environment import ViewerUnavailableError

        if not isinstance(sources, Sequence):
            sources = [sources]
        self.width, self.height = size
        n = len(sources)
        each = self.width // n
        self.panels = [(i * each, each) for i in range(n)]  # x, width: all alike
        self.stages = [Stage(s, video_fps=video_fps, strain_scale=strain_scale) for s in sources]
        for stage in self.stages[1:]:  # one scale for all panels, so the cloths compare
            stage.camera = self.stages[0].camera
        self._context = QtGui.QOpenGLContext()
        self._context.setShareContext(QtGui.QOpenGLContext.globalShareContext())
        self._surface = QtGui.QOffscreenSurface()
        if not self._context.create():
            raise ViewerUnavailableError("no OpenGL context for offscreen drawing")
        self._surface.setFormat(self._context.format())
        self._surface.create()
        if not self._context.makeCurrent(self._surface):
            raise ViewerUnavailableError("the offscreen OpenGL context cannot be made current")
        self._fbo = QtOpenGL.QOpenGLFramebufferObject(self.width, self.height)
        for stage, (_, w) in zip(self.stages, self.panels, strict=True):
            stage.all_springs = all_springs
            stage.initialize_gl()
            stage.sync(refresh=True)
            stage.fit_to_rest(w, self.height)
        self._frame = np.empty((self.height, self.width, 3), np.uint8)
        self._context.doneCurrent()

    @property
    def stage(self) -> Stage:
        return self.stages[0]

    def render(self) -> np.ndarray:
        """Draw the sources' current states; returns the frame (reused between calls)."""
        self._context.makeCurrent(self._surface)
        try:
            self._fbo.bind()
            GL.glViewport(0, 0, self.width, self.height)
            GL.glClearColor(*BACKGROUND)
            GL.glClear(GL.GL_COLOR_BUFFER_BIT)  # panels leave no column undrawn
            for stage, (x, w) in zip(self.stages, self.panels, strict=True):
                stage.video_frames += 1
                stage.sync(refresh=True)
                stage.paint(w, self.height, origin=(x, 0))
            self.stage.renderer.read_rgb(self.width, self.height, self._frame)
            self._fbo.release()
        finally:
            self._context.doneCurrent()
        return self._frame

    def close(self) -> None:
        if self._context is None:
            return
        self._context.makeCurrent(self._surface)
        for stage in self.stages:
            if stage.renderer is not None:
                stage.renderer.release()
                stage.renderer = None
        self._fbo = None
        self._context.doneCurrent()
        self._surface.destroy()
        self._context = None
