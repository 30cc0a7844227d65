"""What a frame costs: the graphics sweep's frame bodies and its lazy link to the viewer.

The viewer (``softbody.viewer``) is imported only when a ``draw`` point runs, so the
harness works on machines without Qt or OpenGL and says why it did not draw.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable

# Names, in order of preference, under which softbody.viewer may offer its offscreen path:
# ``factory(sim, width=..., height=...)`` -> an object whose ``render()`` draws the
# simulation's current state as one frame and returns once the frame is finished.
RENDERER_NAMES = ("OffscreenRenderer", "offscreen_renderer")


def find_offscreen_renderer() -> tuple[Callable | None, str | None]:
    """(factory, None) when the viewer offers an offscreen path, else (None, reason)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    try:
        viewer = importlib.import_module("softbody.viewer")
    except Exception as exc:  # noqa: BLE001 - ImportError, or Qt failing as it loads
        return None, (
            f"the viewer did not import ({type(exc).__name__}: {exc}); "
            "install it with pip install 'softbody[viewer]'"
        )
    for name in RENDERER_NAMES:
        factory = getattr(viewer, name, None)
        if factory is not None:
            return factory, None
    return None, f"softbody.viewer offers no offscreen render path (none of {RENDERER_NAMES})"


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
