"""Frames to video files: MP4 (H.264 through imageio-ffmpeg) or GIF (gif.py), chosen by
extension."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import SoftbodyError

VIDEO_SUFFIXES = (".mp4", ".gif")
# H.264 at constant quality: flat-coloured line art needs far fewer bits than the
# fixed-quantiser default (1-2 Mbit/s for the 960x720 demo instead of 5)
MP4_OPTIONS = ["-crf", "28", "-preset", "slow", "-tune", "animation"]


class RecordingError(SoftbodyError, ValueError):
    """A bad recording request (file type, size, frame rate)."""


def gif_fps(fps: float) -> float:
    """The GIF frame rate nearest fps: GIF delays are whole hundredths of a second, so
    30 fps cannot be (a 3/100 s delay plays at 33.3)."""
    return 100.0 / max(1, round(100.0 / fps))


def check_video_path(path: str | os.PathLike) -> Path:
    p = Path(path)
    if p.suffix.lower() not in VIDEO_SUFFIXES:
        raise RecordingError(
            f"out={str(p)!r}: the file type is chosen by its extension, one of "
            f"{', '.join(VIDEO_SUFFIXES)}"
        )
    return p


def parse_size(text: str) -> tuple[int, int]:
    """'960x720' -> (960, 720); both even (H.264's yuv420p needs it) and 16..8192."""
    try:
        w_text, h_text = text.lower().split("x")
        w, h = int(w_text), int(h_text)
    except ValueError:
        raise RecordingError(f"size={text!r}: expected WIDTHxHEIGHT, e.g. 960x720") from None
    for name, v in (("width", w), ("height", h)):
        if not 16 <= v <= 8192 or v % 2:
            raise RecordingError(f"size={text!r}: {name} must be an even number in [16, 8192]")
    return w, h


class VideoWriter:
    """Appends equally sized RGB uint8 frames (h, w, 3) to an MP4 or GIF file.

    The first frame fixes the size unless one is given; later frames of another size
    are an error (the caller scales them). Frames are written as they come, so long
    recordings do not collect in memory.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        fps: float,
        size: tuple[int, int] | None = None,
        *,
        mp4_options: list[str] | None = None,
    ):
        self.path = check_video_path(path)
        if not (0 < float(fps) <= 240):
            raise RecordingError(f"fps={fps!r}: expected a frame rate in (0, 240]")
        self.fps = float(fps)
        self.size = size
        self.frames = 0
        gif = self.path.suffix.lower() == ".gif"
        if gif and abs(gif_fps(self.fps) - self.fps) > 1e-9:
            raise RecordingError(
                f"fps={fps:g}: a GIF's frame delays are whole hundredths of a second, so it "
                f"plays at 100/n fps (nearest: {gif_fps(self.fps):.4g})"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if gif:
            from .gif import GifWriter  # Pillow, only when a GIF is written

            # whole milliseconds: a GIF stores hundredths, 29.999 ms would become 2/100 s
            self._writer = GifWriter(self.path, delay_ms=10 * round(100.0 / self.fps))
        else:
            import imageio.v2 as imageio

            self._writer = imageio.get_writer(
                self.path,
                format="FFMPEG",
                mode="I",
                fps=self.fps,
                codec="libx264",
                quality=None,
                output_params=MP4_OPTIONS if mp4_options is None else mp4_options,
                pixelformat="yuv420p",
                macro_block_size=1,
                ffmpeg_log_level="error",
            )

    def add(self, frame: np.ndarray) -> None:
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise RecordingError(
                f"a frame must be uint8 (h, w, 3), got {frame.dtype} {frame.shape}"
            )
        h, w = frame.shape[:2]
        if self.size is None:
            if self.path.suffix.lower() == ".mp4" and (w % 2 or h % 2):
                raise RecordingError(f"an MP4 frame needs even width and height, got {w}x{h}")
            self.size = (w, h)
        if (w, h) != self.size:
            raise RecordingError(
                f"frame {self.frames} is {w}x{h}, the video is {self.size[0]}x{self.size[1]}"
            )
        self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
