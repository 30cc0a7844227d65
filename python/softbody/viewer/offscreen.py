"""Frames drawn without a window: a GL context on an offscreen surface, a framebuffer
of the video's size, and the same Stage as the window (for ``softbody record``)."""

from __future__ import annotations

import numpy as np
from PySide6 import QtGui, QtOpenGL

from .source import FrameSource
from .stage import Stage


class OffscreenCanvas:
    """Renders a FrameSource's frames to uint8 (h, w, 3) arrays of a fixed size."""

    def __init__(
        self,
        source: FrameSource,
        size: tuple[int, int],
        *,
        video_fps: float | None = None,
        strain_scale: float | None = None,
        all_springs: bool = False,
    ) -> None:
        from .environment import ViewerUnavailableError

        self.width, self.height = size
        self.stage = Stage(source, video_fps=video_fps, strain_scale=strain_scale)
        self.stage.all_springs = all_springs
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
        self.stage.initialize_gl()
        self.stage.sync(refresh=True)
        self.stage.fit_to_rest(self.width, self.height)
        self._frame = np.empty((self.height, self.width, 3), np.uint8)
        self._context.doneCurrent()

    def render(self) -> np.ndarray:
        """Draw the source's current state; returns the frame (reused between calls)."""
        self._context.makeCurrent(self._surface)
        try:
            self._fbo.bind()
            self.stage.video_frames += 1
            self.stage.sync(refresh=True)
            self.stage.paint(self.width, self.height)
            self.stage.renderer.read_rgb(self.width, self.height, self._frame)
            self._fbo.release()
        finally:
            self._context.doneCurrent()
        return self._frame

    def close(self) -> None:
        if self._context is None:
            return
        self._context.makeCurrent(self._surface)
        if self.stage.renderer is not None:
            self.stage.renderer.release()
            self.stage.renderer = None
        self._fbo = None
        self._context.doneCurrent()
        self._surface.destroy()
        self._context = None
