"""The page's scripts (JavaScript), read from the installed package."""

from __future__ import annotations

from importlib import resources

# The cloth's drawing, shared by the widget and the replay: the view, then its painters.
DRAWING = ("cloth.js", "cloth_gl.js", "cloth_2d.js")


def read(name: str) -> str:
    return resources.files(__name__).joinpath(name).read_text(encoding="utf-8")


def drawing() -> str:
    """The drawing's scripts, in order, as one."""
    return "\n".join(read(name) for name in DRAWING)
