"""The interactive OpenGL viewer and video recorder (PySide6 + PyOpenGL).

Importing this package does not start or even import Qt; ``softbody view`` and
``softbody record`` (see :mod:`softbody.viewer.cli`) or :func:`view` / :func:`record`
do, with a :class:`ViewOptions` (or its fields as keywords). Everything here drives a
:class:`softbody.Simulation`; no backend is touched.
"""

from __future__ import annotations

from .environment import ViewerUnavailableError
from .options import ViewOptions

__all__ = ["ViewOptions", "ViewerUnavailableError", "record", "view"]


def view(*args, **kwargs):
    """Open the interactive viewer (see :func:`softbody.viewer.app.view`)."""
    from .app import view as _view

    return _view(*args, **kwargs)


def record(*args, **kwargs):
    """Render a run to MP4/GIF (see :func:`softbody.viewer.app.record`)."""
    from .app import record as _record

    return _record(*args, **kwargs)
