"""The live window's recording (V): frames handed to a background thread that encodes
them, so the window keeps drawing while the encoder works. No Qt.

Encoding on the GUI thread made each recorded frame wait for H.264 (x264's slow
preset, through a pipe that blocks when the encoder falls behind): at 128^2 the window
fell from 43 to 7 FPS and the cloth to 0.36x real time (benches/results/
viewer-record-2026-12-23.md). The queue is short; when it is full the frame is not
queued and the next one queued stands in for it as often as the video's clock ticked,
so the video still plays in the wall clock's time.
"""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path

import numpy as np

from .recorder import RecordingError, VideoWriter

QUEUE_FRAMES = 8  # frames waiting for the encoder at most (1024x800: 2.5 MB each)
# x264 fast enough to keep up beside the physics on two cores; a file the size of
# `record`'s slow preset is not worth the window's frame rate
LIVE_MP4_OPTIONS = ["-crf", "28", "-preset", "superfast", "-tune", "animation", "-threads", "1"]


class LiveRecorder:
    """VideoWriter's add() on a background thread; ``frames`` counts what was handed
    over (repeats included), the clock the window keeps the video on."""

    def __init__(self, path: str | os.PathLike, fps: float) -> None:
        self._writer = VideoWriter(path, fps, mp4_options=LIVE_MP4_OPTIONS)
        self.path: Path = self._writer.path
        self.fps = self._writer.fps
        self.frames = 0  # handed over, repeats included
        self.dropped = 0  # frames not queued (the encoder behind): a later one repeats
        self.size: tuple[int, int] | None = None
        self._owed = 0  # repeats of dropped frames, added to the next queued one
        self._last: np.ndarray | None = None  # the last frame queued
        self._queue: queue.Queue = queue.Queue(QUEUE_FRAMES)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._encode, name="softbody-recorder")
        self._thread.daemon = True
        self._thread.start()

    def add(self, frame: np.ndarray, repeats: int = 1) -> bool:
        """Queue a copy of ``frame`` to appear ``repeats`` times; False when the queue is
        full (it then counts toward the next frame). A frame of another size than the
        first is a RecordingError here, on the caller's thread."""
        if self._error is not None:
            raise RecordingError(f"the recording failed: {self._error}") from self._error
        h, w = frame.shape[:2]
        if self.size is None:
            self.size = (w, h)
        elif (w, h) != self.size:
            raise RecordingError(
                f"frame {self.frames} is {w}x{h}, the video is {self.size[0]}x{self.size[1]}"
            )
        if repeats < 1:
            return False
        self.frames += repeats
        copy = frame.copy()
        try:
            self._queue.put_nowait((copy, repeats + self._owed))
        except queue.Full:
            self._owed += repeats
            self.dropped += 1
            return False
        self._owed, self._last = 0, copy
        return True

    def _encode(self) -> None:
        while (item := self._queue.get()) is not None:
            frame, repeats = item
            try:
                if self._error is None:
                    for _ in range(repeats):
                        self._writer.add(frame)
            except BaseException as exc:  # raised to the window at its next add or close
                self._error = exc

    def close(self) -> None:
        """Encode what is queued (and the repeats still owed), then close the file."""
        if self._thread is None:
            return
        if self._owed and self._last is not None and self._error is None:
            self._queue.put((self._last, self._owed))  # the dropped frames' time
        self._queue.put(None)
        self._thread.join()
        self._thread = None
        self._writer.close()
        if self._error is not None:
            raise RecordingError(f"the recording failed: {self._error}") from self._error
