"""The options of a viewer run (``softbody view``, ``record``, ``trace``): one frozen
dataclass that the command line builds once and the entry points take, its values
checked here (a ConfigError names the field and the allowed range). No Qt.

The limits that depend on the cloth are checked where the cloth is known: the grab
stiffness's stable maximum and the wind's bound by the Controller, the backend by the
Simulation, the scenario by the Scenario.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..config import check_int, check_real
from ..errors import ConfigError
from ..simulation import MAX_THREADS

WINDOW_SIZE = (1024, 800)  # pixels, where no size is given
VIDEO_SIZE = (960, 720)
PANEL_WIDTH = 380  # pixels the lab bench's panels add beside the cloth (even: H.264)
VIDEO_FPS = 30.0  # an MP4's or a trace's frames per second, where none is given
# A GIF stores every pixel it changes at 8 bits, so it is made smaller and slower by
# default (20 fps: a GIF's delays are whole hundredths of a second)
GIF_SIZE = (640, 480)
GIF_FPS = 20.0


@dataclass(frozen=True)
class ViewOptions:
    """How a run is stepped, drawn and recorded; None picks the default named."""

    backend: str = "cpu"  # the engine it starts on
    threads: int | None = None  # CPU worker threads (None: one per core)
    substeps: int | None = None  # steps per frame (None: real time, or time_scale's in a video)
    grab_stiffness: float | None = None  # N/m, the mouse spring (None: the Controller's default)
    wind: float | None = None  # N, the W key's random force (None: the Controller's default)
    strain_scale: float | None = None  # strain drawn fully red or blue (None: follows the cloth)
    all_springs: bool = False  # every spring drawn, however dense
    size: tuple[int, int] | None = None  # pixels (None: WINDOW_SIZE live, VIDEO_SIZE recorded)
    seconds: float = 15.0  # of video or trace
    fps: float | None = None  # video or trace frames per second (None: VIDEO_FPS, a GIF GIF_FPS)
    time_scale: float = 1.0  # the video plays at this times real time
    scenario: str | None = None  # the script (None: none live, the demo recorded)
    # the lab bench's panels (None: the command's default): live, shown at the start (E
    # toggles them; default shown); in a recording, its plots beside the cloth (default
    # none); a trace has none
    panels: bool | None = None

    def __post_init__(self) -> None:
        if self.threads is not None:
            check_int(
                "threads", self.threads, 1, MAX_THREADS, f"None or an integer in [1, {MAX_THREADS}]"
            )
        check_substeps(self.substeps)
        for name, unit in (("grab_stiffness", "N/m"), ("wind", "N")):
            value = getattr(self, name)
            if value is not None:
                allowed = f"None (the default) or a finite number >= 0 ({unit})"
                check_real(name, value, 0.0, math.inf, allowed)
        check_strain_scale(self.strain_scale)
        if self.panels is not None and not isinstance(self.panels, bool):
            raise ConfigError("panels", self.panels, "None (the default), True or False")
        for name in ("seconds", "fps", "time_scale"):
            if name != "fps" or self.fps is not None:
                _check_positive(name, getattr(self, name), "a finite number > 0")

    def video_fps(self, gif: bool = False) -> float:
        """The frame rate asked for, else the default of an MP4 or trace (or a GIF)."""
        if self.fps is not None:
            return float(self.fps)
        return GIF_FPS if gif else VIDEO_FPS

    def video_size(self, gif: bool = False) -> tuple[int, int]:
        """The frame size asked for, else the default of an MP4 (or a GIF)."""
        return self.size or (GIF_SIZE if gif else VIDEO_SIZE)

    def frame_count(self, fps: float | None = None) -> int:
        """round(seconds * fps) frames, at least one (``fps``: the rate a GIF plays)."""
        fps = self.video_fps() if fps is None else fps
        frames = round(self.seconds * fps)
        if frames < 1:
            raise ConfigError("seconds*fps", self.seconds * fps, "at least one frame")
        return frames


def with_fields(options: ViewOptions | None, fields: dict) -> ViewOptions:
    """``options`` (else the defaults) with the fields given as keywords changed: what the
    entry points take, so ``record(cfg, out, seconds=5)`` reads as before."""
    return dataclasses.replace(options or ViewOptions(), **fields)


def check_substeps(substeps: object) -> None:
    if substeps is not None and (
        isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1
    ):
        raise ConfigError("substeps", substeps, "None (real time) or an integer >= 1")


def check_strain_scale(scale: object) -> None:
    if scale is not None:
        _check_positive("strain_scale", scale, "a finite number > 0 (1 = 100% stretch)")


def _check_positive(name: str, value: object, allowed: str) -> None:
    if not check_real(name, value, 0.0, math.inf, allowed) > 0:
        raise ConfigError(name, value, allowed)
