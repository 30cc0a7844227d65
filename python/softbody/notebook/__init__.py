"""The cloth in a browser: a live notebook widget and a self-contained HTML replay.

``show(sim)`` returns a widget (anywidget; ``pip install softbody[notebook]``) that
steps ``sim`` in real time while a page shows it; ``export_html(trace, out)`` writes a
page that plays a trace recorded with ``softbody trace``. Both draw with the same
script (``assets/cloth*.js``) in the viewer's strain colours. Importing this package
imports neither anywidget nor the engine's replay.
"""

from __future__ import annotations

__all__ = ["export_html", "show"]


def show(sim, **options):
    """A live widget of ``sim`` (see :class:`softbody.notebook.widget.ClothWidget`)."""
    try:
        from .widget import ClothWidget
    except ImportError as exc:
        if "anywidget" not in str(exc) and "traitlets" not in str(exc):
            raise
        raise ImportError(
            f"softbody.show needs anywidget ({exc}): pip install 'softbody[notebook]'"
        ) from exc

    return ClothWidget(sim, **options)


def export_html(trace, out, **options):
    """Write a page playing a trace (see :func:`softbody.notebook.replay.export_html`)."""
    from .replay import export_html as _export

    return _export(trace, out, **options)
