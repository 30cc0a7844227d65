"""How a replay's positions are packed into the page: quantised, delta-coded, deflated.

Each coordinate becomes a uint16 step of the run's bounding box (x and y each over
their own range: 65,535 steps, 1.4 mm on a cloth that swings over 90 m, a strain error
of about 0.3% on springs of 1 m); each frame is stored as its difference from the
frame before, zigzag-coded (0, -1, 1, -2, ... as 0, 1, 2, 3, ...), all x values before
all y values, the low bytes of every value before the high bytes, and the whole
deflated (zlib). A cloth moves little from one frame to the next, so the differences
are small and their high bytes nearly all zero: the demo's 10 s, 30 frames/s 64x64 run
packs to 0.69 MB (0.93 MB as base64 in the page) where float32 would be 9.8 MB. The
page inflates it with the browser's own DecompressionStream("deflate").
"""

from __future__ import annotations

import zlib

import numpy as np

from ..errors import StateError

LEVELS = 65535  # uint16 steps across each axis of the bounding box


def pack_positions(frames: np.ndarray) -> tuple[bytes, list[float]]:
    """float (frames, points, 2) -> (deflated bytes, [xmin, xmax, ymin, ymax])."""
    frames = np.asarray(frames, dtype=np.float64)
    if frames.ndim != 3 or frames.shape[2] != 2 or frames.shape[0] == 0:
        raise StateError(f"positions must be (frames, points, 2), got {frames.shape}")
    if not np.isfinite(frames).all():
        raise StateError("positions must be finite to be packed")
    lo = frames.min(axis=(0, 1))
    hi = frames.max(axis=(0, 1))
    span = np.maximum(hi - lo, 1e-9)
    q = np.rint((frames - lo) / span * LEVELS).astype(np.int32)
    delta = q.copy()
    delta[1:] -= q[:-1]
    delta = (delta + 32768) % 65536 - 32768  # mod 2^16 into int16: the page's sum wraps too
    zigzag = ((delta << 1) ^ (delta >> 31)).astype(np.uint16).transpose(2, 0, 1)  # x, then y
    planes = np.stack([zigzag & 0xFF, zigzag >> 8]).astype(np.uint8)  # low, high
    box = [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])]
    return zlib.compress(planes.tobytes(), 9), box


def unpack_positions(data: bytes, box: list[float], frames: int, points: int) -> np.ndarray:
    """The inverse (what the page does), float32 (frames, points, 2)."""
    planes = np.frombuffer(zlib.decompress(data), np.uint8).reshape(2, 2, frames, points)
    zigzag = planes[0].astype(np.int32) | (planes[1].astype(np.int32) << 8)
    delta = (zigzag >> 1) ^ -(zigzag & 1)
    q = (np.cumsum(delta, axis=1) & 0xFFFF).transpose(1, 2, 0)  # (frames, points, 2)
    lo = np.array([box[0], box[2]])
    span = np.maximum(np.array([box[1], box[3]]) - lo, 1e-9)
    return (lo + q / LEVELS * span).astype(np.float32)


def quantum(box: list[float]) -> float:
    """The largest rounding step of a packed coordinate, in metres."""
    return max(box[1] - box[0], box[3] - box[2]) / LEVELS
