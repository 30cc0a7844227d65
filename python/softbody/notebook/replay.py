"""A trace as one self-contained HTML page that plays it: ``export_html``.

A trace holds each frame's inputs and a fingerprint, not its positions, so the trace is
run again here on the CPU engine (``ReplayController``, each frame checked against the
fingerprint, as ``softbody record --replay`` does) and every frame's positions are kept,
packed (see :mod:`.packing`), and written into the page with the drawing's script. The
page needs no network and no server: any browser with DecompressionStream opens it
(Chromium 80+, Firefox 113+, Safari 16.4+).
"""

from __future__ import annotations

import base64
import html
import json
import os
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..viewer import readout
from ..viewer.trace import ReplayController, Trace
from . import assets, packing, palette

DEFAULT_MAX_SIDE = 128  # a larger grid is drawn every k-th row and column
MAX_SIDE_RANGE = (2, 1024)


@dataclass(frozen=True)
class ReplayPage:
    path: Path
    frames: int
    grid: tuple[int, int]  # the grid the page draws (every ``stride``-th point)
    stride: int
    bytes: int
    position_bytes: int  # of which the packed positions, base64 included
    quantum_m: float  # the packed positions' rounding step

    def summary(self) -> str:
        drawn = "" if self.stride == 1 else f" (every {self.stride}th point)"
        return (
            f"wrote {self.path}: {self.frames} frames of a {self.grid[0]}x{self.grid[1]} "
            f"grid{drawn}, {self.bytes / 1e3:,.0f} kB ({self.position_bytes / 1e3:,.0f} kB of "
            f"positions, quantised to {self.quantum_m * 1e3:.2g} mm)"
        )


def export_html(
    trace: str | os.PathLike,
    out: str | os.PathLike,
    *,
    max_side: int = DEFAULT_MAX_SIDE,
    threads: int | None = None,
) -> ReplayPage:
    """Write ``out`` (.html), a page playing the trace file ``trace`` (.npz).

    ``max_side``: a grid with more rows or columns than this is drawn every k-th row
    and column (the page holds every frame's positions in memory)."""
    path = Path(out)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ConfigError("out", str(path), "a file name ending in .html")
    lo, hi = MAX_SIDE_RANGE
    if type(max_side) is not int or not lo <= max_side <= hi:
        raise ConfigError("max_side", max_side, f"an integer in [{lo}, {hi}]")
    loaded = Trace(trace)
    data, stride = _frames(loaded, max_side, threads)
    page = _page(data, title=f"softbody replay · {loaded.path.name}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return ReplayPage(
        path=path,
        frames=data["frames"],
        grid=(data["rows"], data["cols"]),
        stride=stride,
        bytes=path.stat().st_size,
        position_bytes=len(data["positions"]),
        quantum_m=packing.quantum(data["box"]),
    )


def _frames(trace: Trace, max_side: int, threads: int | None) -> tuple[dict, int]:
    """Re-run the trace and collect what the page shows of each frame."""
    cfg = trace.config
    stride = max(1, -(-max(cfg.rows, cfg.cols) // max_side))
    ctl = ReplayController(trace, threads=threads)
    follower = palette.ScaleFollower()
    positions, pinned, broken, meta = [], [], [], []
    sub = (slice(None, None, stride), slice(None, None, stride))
    for _ in range(trace.frames):
        ctl.advance()
        sim = ctl.sim
        p = sim.positions
        torn = sim.broken_springs if stride == 1 else None
        positions.append(p[sub].reshape(-1, 2))
        pinned.append(sim.pinned[sub].astype(np.uint8).ravel())
        if torn is not None:
            broken.append(torn.ravel())
        scale = follower.update(p, cfg.rest_length, sim.broken_springs)
        grab = None
        if ctl.grab is not None:
            g = ctl.grab
            grab = [round(g.row / stride), round(g.col / stride), *g.target]
        meta.append(
            {
                "t": sim.time,
                "gravity": sim.gravity_enabled,
                "wind": sim.external_magnitude,
                "pins": ctl.pin_label,
                "message": html.escape(ctl.message),
                "scale": scale,
                "scale_label": follower.label(),
                "compress_label": follower.compress_label(),
                "grab": grab,
            }
        )
    rows, cols = len(range(0, cfg.rows, stride)), len(range(0, cfg.cols, stride))
    packed, box = packing.pack_positions(np.stack(positions))
    where = f", measured on {ctl.measured_on}" if ctl.measured_on else ""
    grid_line = readout.engine_line(ctl)
    if stride > 1:
        grid_line += f" (drawn: every {stride}th point, {rows}×{cols})"
    data = {
        "frames": trace.frames,
        "fps": trace.fps,
        "rows": rows,
        "cols": cols,
        "points": rows * cols,
        "rest": cfg.rest_length * stride,
        "box": box,
        "view": _view(box),
        "aspect": 0.75,
        "positions": base64.b64encode(packed).decode("ascii"),
        "pinned": _deflated(pinned),
        "broken": _deflated(broken) if broken else None,
        "obstacles": palette.obstacles(cfg),
        "palette": palette.palette(),
        "lines": [html.escape(grid_line), html.escape(readout.speed_line(ctl, where))],
        "meta": meta,
    }
    return data, stride


def _view(box: list[float]) -> list[float]:
    """The whole run's bounds with a margin: the replay's camera stays put."""
    x0, x1, y0, y1 = box
    mx, my = 0.08 * max(x1 - x0, 1e-6), 0.08 * max(y1 - y0, 1e-6)
    return [x0 - mx, x1 + mx, y0 - my, y1 + my]


def _deflated(arrays: list[np.ndarray]) -> str:
    return base64.b64encode(zlib.compress(np.concatenate(arrays).tobytes(), 9)).decode("ascii")


def _page(data: dict, title: str) -> str:
    # "</" inside the JSON would end the script element early
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    script = assets.drawing() + "\n" + assets.read("replay.js")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>body {{ margin: 0; background: #121419; }} #softbody-replay {{ max-width: 960px;
margin: 0 auto; padding: 8px; }}</style></head>
<body><div id="softbody-replay"></div>
<script id="softbody-replay-data" type="application/json">{payload}</script>
<script>
{script}
softbodyReplay(document.getElementById("softbody-replay"),
  JSON.parse(document.getElementById("softbody-replay-data").textContent));
</script></body></html>
"""
