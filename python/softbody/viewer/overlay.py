"""The readout, its colour legend and the help, painted into images (Qt's raster engine).

Text is drawn once per change into a QImage that the renderer keeps as a texture,
far cheaper per frame on a software rasteriser than glyphs through GL. The font
scales with the window, so the readout keeps its few lines at 480x400 and at 4K.
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui

from . import colours
from .readout import Readout

MIN_FONT_PX, MAX_FONT_PX = 9, 17
FONT_PX_PER_WIDTH = 1 / 80  # the font's pixel size per pixel of window width...
FONT_PX_PER_HEIGHT = 1 / 52  # ...or of height, whichever is smaller
BOX_ALPHA = 170
TEXT = QtGui.QColor(235, 235, 235)
ALERT = QtGui.QColor(255, 110, 90)
LEGEND_STEPS = 24


def font_px(width: int, height: int) -> int:
    size = min(width * FONT_PX_PER_WIDTH, height * FONT_PX_PER_HEIGHT)
    return int(max(MIN_FONT_PX, min(MAX_FONT_PX, round(size))))


def _font(px: int, monospace: bool = False) -> QtGui.QFont:
    font = QtGui.QFont("monospace") if monospace else QtGui.QFont()
    font.setStyleHint(
        QtGui.QFont.StyleHint.TypeWriter if monospace else QtGui.QFont.StyleHint.SansSerif
    )
    font.setPixelSize(px)
    return font


def _qcolour(rgb) -> QtGui.QColor:
    return QtGui.QColor.fromRgbF(*rgb[:3])


class TextPainter:
    """Images of text boxes for a window of a given size, cached by content."""

    def __init__(self) -> None:
        self._cache: dict[tuple, QtGui.QImage] = {}

    def readout(self, r: Readout, width: int, height: int, dpr: float = 1.0) -> QtGui.QImage:
        legend = (
            (r.legend.compress_label(), r.legend.label(), r.legend.mode())
            if r.legend is not None
            else None
        )
        key = ("readout", tuple(r.lines), r.alert, legend, width, height, dpr)
        return self._cached(
            key, lambda: self._box(r.lines, r.alert, legend, width, height, dpr, False)
        )

    def help(self, lines: list[str], width: int, height: int, dpr: float = 1.0) -> QtGui.QImage:
        key = ("help", tuple(lines), width, height, dpr)
        # monospace: the help's columns line up
        return self._cached(key, lambda: self._box(lines, "", None, width, height, dpr, True))

    def _cached(self, key, make) -> QtGui.QImage:
        img = self._cache.get(key)
        if img is None:
            if len(self._cache) > 16:
                self._cache.clear()
            img = self._cache[key] = make()
        return img

    def _box(self, lines, alert, legend, width, height, dpr, mono) -> QtGui.QImage:
        font = _font(font_px(width, height), mono)
        fm = QtGui.QFontMetrics(font)
        limit = max(width - 4 * fm.height(), 80)
        rows = [(part, False) for line in lines for part in _wrap(line, fm, limit)]
        rows += [(part, True) for part in _wrap(alert, fm, limit)] if alert else []
        pad = fm.height() // 2
        line_h = fm.lineSpacing()
        legend_h = line_h + pad if legend else 0
        text_w = max((fm.horizontalAdvance(t) for t, _ in rows), default=0)
        legend_w = self._legend_width(fm) if legend else 0
        w = max(text_w, legend_w) + 2 * pad
        h = line_h * len(rows) + legend_h + 2 * pad
        img = QtGui.QImage(
            int(w * dpr), int(h * dpr), QtGui.QImage.Format.Format_ARGB32_Premultiplied
        )
        img.setDevicePixelRatio(dpr)
        img.fill(QtGui.QColor(0, 0, 0, BOX_ALPHA))
        p = QtGui.QPainter(img)
        try:
            p.setRenderHint(QtGui.QPainter.RenderHint.TextAntialiasing, True)
            p.setFont(font)
            for i, (text, warn) in enumerate(rows):
                p.setPen(ALERT if warn else TEXT)
                p.drawText(pad, pad + fm.ascent() + i * line_h, text)
            if legend:
                self._legend(p, fm, pad, pad + len(rows) * line_h + pad // 2, *legend)
        finally:
            p.end()
        return img

    @staticmethod
    def _legend_width(fm: QtGui.QFontMetrics) -> int:
        return (
            fm.horizontalAdvance("strain  -100% ")
            + 10 * fm.height()
            + fm.horizontalAdvance(" +500%  (auto, grows with the cloth)")
        )

    @staticmethod
    def _legend(
        p: QtGui.QPainter, fm, x: int, y: int, compress: str, stretch: str, mode: str
    ) -> None:
        """'strain -5% [blue .. grey .. red] +5% (auto ...)': the spring colours' key."""
        p.setPen(TEXT)
        base = y + fm.ascent()
        left = f"strain  -{compress} "
        p.drawText(x, base, left)
        bx = x + fm.horizontalAdvance(left)
        bw, bh = 10 * fm.height(), max(fm.ascent() - 2, 4)
        by = base - bh
        for i in range(LEGEND_STEPS):
            t = -1.0 + 2.0 * (i + 0.5) / LEGEND_STEPS
            rgb = colours.strain_colours([t], 1.0)[0]
            x0 = bx + bw * i // LEGEND_STEPS
            x1 = bx + bw * (i + 1) // LEGEND_STEPS
            p.fillRect(QtCore.QRect(x0, by, x1 - x0, bh), _qcolour(rgb))
        p.drawText(bx + bw, base, f" +{stretch}  ({mode})")


def _wrap(line: str, fm: QtGui.QFontMetrics, limit: int) -> list[str]:
    if fm.horizontalAdvance(line) <= limit:
        return [line]
    out: list[str] = []
    current = ""
    for word in line.split(" "):
        trial = f"{current} {word}" if current else word
        if current and fm.horizontalAdvance(trial) > limit:
            out.append(current)
            current = "  " + word
        else:
            current = trial
    out.append(current)
    return out
