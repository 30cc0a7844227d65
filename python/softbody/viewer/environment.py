"""Can a Qt + OpenGL window start here? Clear errors that say how to fix it when not.

Qt aborts the whole process (no exception) when its platform plugin cannot load, so
the cheap checks run *before* any QApplication exists: Python packages, a display,
and the shared libraries the xcb plugin needs. OpenGL is probed once the application
exists, with an offscreen context.
"""

from __future__ import annotations

import ctypes.util
import importlib.util
import os
import sys
from dataclasses import dataclass

from ..errors import SoftbodyError

XVFB_HINT = (
    "run it under a virtual X server: "
    "xvfb-run -a -s '-screen 0 1280x1024x24' softbody view "
    "(Debian/Ubuntu: sudo scripts/ci_viewer_deps.sh installs Xvfb, Mesa and Qt's libraries)"
)
MESA_HINT = (
    "install an OpenGL driver: on Debian/Ubuntu "
    "sudo apt-get install libgl1 libglx-mesa0 libgl1-mesa-dri libegl1 "
    "(Mesa's llvmpipe software renderer is enough), or sudo scripts/ci_viewer_deps.sh"
)
PIP_HINT = "pip install 'softbody[viewer]'"

# shared library (as ctypes.util.find_library names it) -> Debian/Ubuntu package
XCB_LIBRARIES = {
    "GL": "libgl1",
    "EGL": "libegl1",
    "xkbcommon": "libxkbcommon0",
    "xkbcommon-x11": "libxkbcommon-x11-0",
    "X11-xcb": "libx11-xcb1",
    "xcb-cursor": "libxcb-cursor0",
    "xcb-icccm": "libxcb-icccm4",
    "xcb-image": "libxcb-image0",
    "xcb-keysyms": "libxcb-keysyms1",
    "xcb-randr": "libxcb-randr0",
    "xcb-render-util": "libxcb-render-util0",
    "xcb-shape": "libxcb-shape0",
    "xcb-xfixes": "libxcb-xfixes0",
    "fontconfig": "libfontconfig1",
    "dbus-1": "libdbus-1-3",
}
PYTHON_PACKAGES = {"PySide6": "PySide6-Essentials", "OpenGL": "PyOpenGL"}
MIN_GL_VERSION = (3, 3)  # the renderer's shaders are GLSL 3.30 core


class ViewerUnavailableError(SoftbodyError, RuntimeError):
    """The viewer cannot start here; the message says why and how to fix it."""


@dataclass(frozen=True)
class GLInfo:
    renderer: str
    version: str


def check_environment() -> None:
    """Everything that can be checked without starting Qt; raises ViewerUnavailableError."""
    missing = [pip for mod, pip in PYTHON_PACKAGES.items() if importlib.util.find_spec(mod) is None]
    if missing:
        raise ViewerUnavailableError(
            f"the viewer needs {', '.join(missing)}, which is not installed: {PIP_HINT}"
        )
    if not sys.platform.startswith("linux"):
        return
    platform = os.environ.get("QT_QPA_PLATFORM", "")
    if platform not in ("", "xcb"):
        return  # the user chose a platform (offscreen, wayland, eglfs...) on purpose
    if platform == "" and os.environ.get("WAYLAND_DISPLAY"):
        # Qt 6 picks Wayland, whose OpenGL is EGL; PyOpenGL must be told before import
        if "OpenGL" not in sys.modules:
            os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        return
    if not os.environ.get("DISPLAY"):
        raise ViewerUnavailableError(f"no display: DISPLAY is not set. To {XVFB_HINT}")
    absent = [pkg for lib, pkg in XCB_LIBRARIES.items() if ctypes.util.find_library(lib) is None]
    if absent:
        raise ViewerUnavailableError(
            "Qt's xcb platform plugin cannot load: missing system libraries. Install them: "
            f"sudo apt-get install {' '.join(absent)} (or sudo scripts/ci_viewer_deps.sh)"
        )


def application():
    """The one QApplication (created on first use), after check_environment()."""
    check_environment()
    from PySide6 import QtCore, QtGui, QtWidgets

    app = QtWidgets.QApplication.instance()
    if app is None:
        # Qt waits this many ms before serving a window's update request (default 5):
        # a whole frame's budget at 200 FPS, and a third of one at 60
        os.environ.setdefault("QT_QPA_UPDATE_IDLE_TIME", "0")
        fmt = QtGui.QSurfaceFormat()
        fmt.setVersion(*MIN_GL_VERSION)
        fmt.setProfile(QtGui.QSurfaceFormat.OpenGLContextProfile.CoreProfile)
        fmt.setDepthBufferSize(0)
        fmt.setSwapInterval(1)  # vsync where the display has it; Xvfb has none
        QtGui.QSurfaceFormat.setDefaultFormat(fmt)
        # windows and offscreen canvases share textures and buffers
        QtCore.QCoreApplication.setAttribute(QtCore.Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
        app = QtWidgets.QApplication(sys.argv[:1])
        app.setApplicationName("softbody")
    return app


def check_opengl() -> GLInfo:
    """Make an offscreen OpenGL context and read its renderer; raises when none works."""
    from OpenGL import GL
    from PySide6 import QtGui

    ctx = QtGui.QOpenGLContext()
    if not ctx.create():
        raise ViewerUnavailableError(
            f"OpenGL is not available: no context could be made. To fix, {MESA_HINT}"
        )
    surface = QtGui.QOffscreenSurface()
    surface.setFormat(ctx.format())
    surface.create()
    try:
        if not ctx.makeCurrent(surface):
            raise ViewerUnavailableError(
                f"OpenGL is not available: the context cannot be made current. To fix, {MESA_HINT}"
            )
        renderer = _gl_string(GL, GL.GL_RENDERER)
        version = _gl_string(GL, GL.GL_VERSION)
        _check_pyopengl_sees(ctx)
        ctx.doneCurrent()
    finally:
        surface.destroy()
    fmt = ctx.format()
    if ctx.isOpenGLES() or (fmt.majorVersion(), fmt.minorVersion()) < MIN_GL_VERSION:
        raise ViewerUnavailableError(
            f"OpenGL {version} ({renderer}) is too old: the viewer needs "
            f"{MIN_GL_VERSION[0]}.{MIN_GL_VERSION[1]} or newer. To fix, {MESA_HINT}"
        )
    return GLInfo(renderer=renderer, version=version)


def _check_pyopengl_sees(ctx) -> None:
    """PyOpenGL finds the current context through GLX or EGL; it must be Qt's kind."""
    from OpenGL import platform as gl_platform

    try:
        current = gl_platform.PLATFORM.GetCurrentContext()
    except Exception:  # any failure means the same: PyOpenGL cannot see it
        current = None
    if not current:
        chosen = os.environ.get("PYOPENGL_PLATFORM", "")
        other = "glx" if chosen == "egl" else "egl"
        raise ViewerUnavailableError(
            f"Qt's OpenGL context is invisible to PyOpenGL (using "
            f"{type(gl_platform.PLATFORM).__name__}): Qt made it through the other "
            f"interface (EGL on Wayland or on an X server without GLX). "
            f"Set PYOPENGL_PLATFORM={other} and run again."
        )


def _gl_string(GL, name) -> str:
    raw = GL.glGetString(name)
    return raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)
