"""What a frame costs: the graphics sweep's frame bodies and its lazy link to the viewer.

The viewer (``softbody.viewer``) is imported only when a ``draw`` point runs, so the
harness works on machines without Qt or OpenGL and says why it did not draw.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable

# A name under which softbody.viewer may offer its own offscreen path:
# ``factory(sim, width=..., height=...)`` -> an object whose ``render()`` draws the
# simulation's current state as one frame and returns once the frame is finished.
# Without it, the viewer's window is driven as its video recorder drives it.
RENDERER_NAMES = ("OffscreenRenderer", "offscreen_renderer")


class ViewerFrameRenderer:
    """One frame as the viewer's recorder makes it, without a window on screen.

    ``render()`` puts the simulation's positions into the viewer's GL items (springs as
    lines, coloured by strain) and paints them into the window's framebuffer, which is
    read back (``grabFramebuffer``: ``width * height * 4`` bytes), so the frame is
    finished when it returns.
    """

    def __init__(self, sim, width: int, height: int) -> None:
        from softbody.viewer import environment
        from softbody.viewer.controller import Controller
        from softbody.viewer.window import ViewerWindow

        self._app = environment.application()
        self.gl_renderer = environment.check_opengl().renderer
        self._win = ViewerWindow(Controller(sim), gl_renderer=self.gl_renderer)
        self._win.resize(width, height)
        self._win.fit_to_rest()

    def render(self) -> None:
        self._win.sync_scene()
        self._win.render_frame()
        self._app.processEvents()

    def close(self) -> None:
        self._win.close()
        self._win.deleteLater()
        self._app.processEvents()


def find_offscreen_renderer() -> tuple[Callable | None, str | None]:
    """(factory, None) when the viewer can draw offscreen here, else (None, reason).

    Without a display, Qt's ``offscreen`` platform is tried (set before Qt loads).
    """
    if not any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")):
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    try:
        viewer = importlib.import_module("softbody.viewer")
        for name in RENDERER_NAMES:
            factory = getattr(viewer, name, None)
            if factory is not None:
                return factory, None
        environment = importlib.import_module("softbody.viewer.environment")
        environment.application()  # shares GL contexts, so every point's window draws
        environment.check_opengl()
        importlib.import_module("softbody.viewer.window")
    except Exception as exc:  # noqa: BLE001 - ImportError, no display, no OpenGL: all say why
        return None, (
            f"the viewer cannot draw here ({type(exc).__name__}: {exc}); it needs "
            "pip install 'softbody[viewer]' and OpenGL on a display or under xvfb-run"
        )
    return ViewerFrameRenderer, None


def close_renderer(renderer) -> None:
    close = getattr(renderer, "close", None)
    if close is not None:
        close()


def frame_function(sim, substeps: int, mode: str, renderer=None) -> Callable[[int], None]:
    """``run(n)``: n frames of ``substeps`` steps, each followed by what ``mode`` draws."""
    if mode == "physics":

        def run(n: int) -> None:
            for _ in range(n):
                sim.step(substeps)

    elif mode == "readback":

        def run(n: int) -> None:
            for _ in range(n):
                sim.step(substeps)
                sim.positions  # noqa: B018 - the host copy every viewer makes

    elif mode == "draw":
        if renderer is None:
            raise ValueError("mode 'draw' needs a renderer")

        def run(n: int) -> None:
            for _ in range(n):
                sim.step(substeps)
                renderer.render()

    else:
        raise ValueError(f"mode={mode!r} is not one of physics, readback, draw")
    return run
