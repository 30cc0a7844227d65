"""What the window, the offscreen canvas and the readout read from whatever runs the
frames: the live Controller, or a ReplayController re-running a trace."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from .. import Simulation
from .engine import EngineInfo
from .pacing import Pacer


@dataclass
class Grab:
    """A point held by the mouse: pulled toward target by F = k (target - p)."""

    row: int
    col: int
    target: tuple[float, float]


@runtime_checkable
class FrameSource(Protocol):
    """One frame of physics per ``advance()``, and what the readout says about it."""

    sim: Simulation  # the state drawn (a replay re-runs the trace here)
    pacer: Pacer  # how many steps a frame runs
    grab: Grab | None
    paused: bool
    diverged: str | None  # why the run stopped, once it has
    pin_label: str
    steps_last_frame: int
    measured_on: str  # '' live; for a replay, the machine whose timings are shown
    colour_by_strain: bool
    show_help: bool
    grab_stiffness: float  # N/m
    wind: float  # N, the W key's random force

    @property
    def engine(self) -> EngineInfo:
        """Where the physics ran (the tracing machine's, for a replay)."""
        ...

    @property
    def engine_speed(self) -> float:
        """Steps per second of the physics alone, lately (0 when nothing ran)."""
        ...

    @property
    def physics_ms(self) -> float:
        """Milliseconds of physics per frame, lately."""
        ...

    @property
    def message(self) -> str:
        """A caption for now ('' for none)."""
        ...

    def advance(self) -> int:
        """Run one frame of physics; returns the steps taken."""
        ...
