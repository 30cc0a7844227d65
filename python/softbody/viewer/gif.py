"""GIF frames written as they come, small: one fixed palette of the viewer's own colours,
and after the first frame only the rectangle that changed, its unchanged pixels
transparent (a frame of the demo changes about 4% of its pixels). No Qt.

Encoding each frame with its own adaptive palette (what imageio did) made a 15 s demo
13.4 MB; see benches/results/gif-2026-12-23.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

import numpy as np
from PIL import GifImagePlugin, Image

from . import colours

BLEND_LEVELS = (1 / 3, 2 / 3, 1.0)  # an ink over the background: antialiased edges
RAMP_STEPS = 6  # strain colours between grey and full red / full blue
BOX_SHADE = 85 / 255  # the readout's box: black at alpha 170 over the background


def viewer_palette() -> np.ndarray:
    """(n, 3) uint8, n < 256: the background, the readout's box, the inks the viewer
    draws blended over them, a grey ramp (text) and a coarse RGB cube for the rest."""
    bg = np.asarray(colours.BACKGROUND[:3])
    box = bg * BOX_SHADE
    neutral = np.asarray(colours.NEUTRAL_COLOUR)
    inks = [neutral]
    for end in (colours.STRETCH_COLOUR, colours.COMPRESS_COLOUR):
        for t in np.linspace(0, 1, RAMP_STEPS + 1)[1:]:
            inks.append(neutral + t * (np.asarray(end) - neutral))
    for c in (
        colours.PLAIN_COLOUR,
        colours.PIN_COLOUR,
        colours.GRAB_COLOUR,
        colours.OBSTACLE_COLOUR,
    ):
        inks.append(np.asarray(c[:3]))
    rgb = [bg, box, np.asarray(colours.OBSTACLE_FILL[:3])]
    rgb += [base + a * (ink - base) for ink in inks for base in (bg, box) for a in BLEND_LEVELS]
    rgb += [np.full(3, g) for g in np.linspace(0, 1, 12)]
    cube = np.linspace(0, 1, 4)
    rgb += [np.array([r, g, b]) for r in cube for g in cube for b in cube]
    pal = np.unique(np.clip(np.round(np.array(rgb) * 255), 0, 255).astype(np.uint8), axis=0)
    assert len(pal) < 256, len(pal)  # one index is left for "unchanged"
    return pal


class GifWriter:
    """Streams (h, w, 3) uint8 frames into a looping GIF at ``delay_ms`` per frame."""

    def __init__(self, path: str | Path, delay_ms: int) -> None:
        pal = viewer_palette()
        self.transparent = len(pal)  # the index meaning "as in the frame before"
        table = np.zeros((256, 3), np.uint8)
        table[: len(pal)] = pal
        self._table = table.ravel().tolist()
        self._quantiser = Image.new("P", (1, 1))
        self._quantiser.putpalette(pal.ravel().tolist())
        self.delay_ms = int(delay_ms)
        self._fp: BinaryIO | None = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._previous: np.ndarray | None = None

    def add(self, frame: np.ndarray) -> None:
        # nearest palette colour, no dithering: dither noise changes every frame
        q = Image.fromarray(frame).quantize(palette=self._quantiser, dither=Image.Dither.NONE)
        index = np.asarray(q)
        if self._previous is None:
            header, _ = GifImagePlugin.getheader(self._image(index), None, {"loop": 0})
            for chunk in header:
                self._fp.write(chunk)
            self._write(index, (0, 0), transparent=False)
        else:
            changed = index != self._previous
            rows, cols = np.flatnonzero(changed.any(1)), np.flatnonzero(changed.any(0))
            if len(rows) == 0:  # nothing changed: one transparent pixel holds the time
                self._write(np.full((1, 1), self.transparent, np.uint8), (0, 0), True)
            else:
                y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
                part = index[y0:y1, x0:x1].copy()
                part[~changed[y0:y1, x0:x1]] = self.transparent
                self._write(part, (int(x0), int(y0)), True)
        self._previous = index

    append_data = add  # imageio's writer interface, which the MP4 writer has

    def _image(self, index: np.ndarray) -> Image.Image:
        im = Image.fromarray(np.ascontiguousarray(index), "P")
        im.putpalette(self._table)
        return im

    def _write(self, index: np.ndarray, offset: tuple[int, int], transparent: bool) -> None:
        # disposal 1: each frame is drawn over the one before, which stays
        params = {"duration": self.delay_ms, "disposal": 1}
        if transparent:
            params["transparency"] = self.transparent
        for chunk in GifImagePlugin.getdata(self._image(index), offset, **params):
            self._fp.write(chunk)

    def close(self) -> None:
        if self._fp is not None:
            if self._previous is not None:
                self._fp.write(b";")  # the GIF trailer
            self._fp.close()
            self._fp = None
