"""The viewer's colours and strain scale, handed to the page's drawing as JSON.

One source for the Qt viewer, the widget and the replay: the page computes a spring's
colour the way ``viewer.colours.strain_colours`` does, from these constants.
"""

from __future__ import annotations

import numpy as np

from ..viewer import colours


def palette() -> dict:
    """Colours (0..1 RGB(A) lists) the page's drawing uses."""
    return {
        "background": list(colours.BACKGROUND),
        "neutral": list(colours.NEUTRAL_COLOUR),
        "stretch": list(colours.STRETCH_COLOUR),
        "compress": list(colours.COMPRESS_COLOUR),
        "plain": list(colours.PLAIN_COLOUR),
        "pin": list(colours.PIN_COLOUR),
        "grab": list(colours.GRAB_COLOUR),
        "obstacle": list(colours.OBSTACLE_COLOUR),
        "obstacle_fill": list(colours.OBSTACLE_FILL),
    }


def obstacles(config) -> dict:
    """The floor's height (or None) and the circles (x, y, radius) of a Config."""
    return {"floor": config.floor, "circles": [list(c) for c in config.circles]}


class ScaleFollower:
    """The strain scale the legend shows, following the cloth as the viewer's does."""

    def __init__(self, fixed: float | None = None) -> None:
        self.scale = colours.StrainScale(fixed)

    def update(self, positions: np.ndarray, rest_length: float, broken=None) -> float:
        strains = colours.sample_strains(positions, rest_length, broken)
        return self.scale.update(strains)

    def label(self) -> str:
        return self.scale.label()

    def compress_label(self) -> str:
        return self.scale.compress_label()
