"""Capture a run frame by frame without Qt, and replay it into the recorder.

A GPU machine without a display, Qt or Mesa can still make the CUDA video: ``softbody
trace --backend cuda`` runs the same scripted scene as ``softbody record`` through the
same Controller, timing the physics alone, and writes every frame's state to an .npz;
``softbody record --replay TRACE.npz`` then draws those frames here with the readout
(backend, threads, measured steps/s) of the machine that ran them.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import Config, Simulation, __version__
from .controller import Controller, Grab, PhysicsRate
from .scenario import Scenario

TRACE_FORMAT = 1


def real_time_substeps(fps: float, dt: float) -> int:
    """Steps per frame that make a video at fps play the simulation in real time."""
    return max(1, round(1.0 / (fps * dt)))


@dataclass(frozen=True)
class CaptureResult:
    path: Path
    frames: int
    steps: int
    physics_seconds: float
    backend: str
    threads: int | None
    points: int

    def summary(self) -> str:
        rate = self.steps / self.physics_seconds if self.physics_seconds > 0 else 0.0
        return (
            f"wrote {self.path}: {self.frames} frames, {self.steps} steps on {self.backend} "
            f"(threads {self.threads}), physics alone {rate:.0f} steps/s = "
            f"{rate * self.points:.3g} point-steps/s"
        )


def capture(
    cfg: Config,
    out: str | os.PathLike,
    *,
    seconds: float = 10.0,
    fps: float = 30.0,
    backend: str = "cpu",
    threads: int | None = None,
    substeps: int | None = None,
    grab_stiffness: float | None = None,
    wind: float | None = None,
    scenario: str = "demo",
) -> CaptureResult:
    """Run round(seconds * fps) frames of the scenario and save each frame's state."""
    path = Path(out)
    if path.suffix != ".npz":
        raise ValueError(f"out={str(path)!r}: a trace is an .npz file")
    frames = round(seconds * fps)
    if frames < 1:
        raise ValueError(f"seconds * fps = {seconds * fps:g} frames: need at least one")
    if substeps is None:
        substeps = real_time_substeps(fps, cfg.dt)
    sim = Simulation(cfg, backend=backend, threads=threads)
    ctl = Controller(
        sim, substeps=substeps, grab_stiffness=grab_stiffness, wind=wind, cpu_threads=threads
    )
    ctl.message_seconds = math.inf
    script = Scenario(scenario, ctl, frames)
    rows, cols = cfg.shape
    positions = np.empty((frames, rows, cols, 2), np.float32)
    pinned = np.empty((frames, rows, cols), bool)
    step_count = np.empty(frames, np.int64)
    physics_s = np.empty(frames, np.float64)
    gravity = np.empty(frames, bool)
    wind_n = np.empty(frames, np.float64)
    grab = np.full((frames, 4), np.nan)  # row, col, target x, target y
    messages, pin_labels = [], []
    for i in range(frames):
        script.before_frame(i)
        t0 = time.perf_counter()
        ctl.advance()
        physics_s[i] = time.perf_counter() - t0
        s = ctl.sim
        positions[i] = s.positions
        pinned[i] = s.pinned
        step_count[i] = s.step_count
        gravity[i] = s.gravity_enabled
        wind_n[i] = s.external_magnitude
        if ctl.grab is not None:
            grab[i] = (ctl.grab.row, ctl.grab.col, *ctl.grab.target)
        messages.append(ctl.message)
        pin_labels.append(ctl.pin_label)
    meta = {
        "format": TRACE_FORMAT,
        "config": cfg.to_dict(),
        "backend": sim.backend,
        "threads": sim.threads,
        "fps": fps,
        "substeps": substeps,
        "scenario": scenario,
        "grab_stiffness": ctl.grab_stiffness,
        "wind": ctl.wind,
        "host": platform.node(),
        "softbody": __version__,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        meta=np.array(json.dumps(meta)),
        positions=positions,
        pinned=pinned,
        step_count=step_count,
        physics_seconds=physics_s,
        gravity_enabled=gravity,
        external_magnitude=wind_n,
        grab=grab,
        message=np.array(messages, dtype=str),
        pin_label=np.array(pin_labels, dtype=str),
    )
    return CaptureResult(
        path=path,
        frames=frames,
        steps=int(step_count[-1]),
        physics_seconds=float(physics_s.sum()),
        backend=sim.backend,
        threads=sim.threads,
        points=cfg.points,
    )


class Trace:
    """A captured run, loaded."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        with np.load(self.path, allow_pickle=False) as data:
            self.meta = json.loads(str(data["meta"]))
            if self.meta.get("format") != TRACE_FORMAT:
                raise ValueError(
                    f"{path}: trace format {self.meta.get('format')} is not {TRACE_FORMAT}"
                )
            self.arrays = {k: data[k] for k in data.files if k != "meta"}
        self.config = Config(**self.meta["config"])
        self.frames = len(self.arrays["positions"])
        self.fps = float(self.meta["fps"])


class _ReplayState:
    """The read side of a Simulation, frame by frame from a trace (what the window reads)."""

    def __init__(self, trace: Trace) -> None:
        self._t = trace
        self.config = trace.config
        self.shape = trace.config.shape
        self.backend = trace.meta["backend"]
        self.threads = trace.meta["threads"]
        self.index = 0

    def _a(self, name):
        return self._t.arrays[name][self.index]

    @property
    def positions(self) -> np.ndarray:
        return self._a("positions").copy()

    @property
    def pinned(self) -> np.ndarray:
        return self._a("pinned").copy()

    @property
    def step_count(self) -> int:
        return int(self._a("step_count"))

    @property
    def time(self) -> float:
        return self.step_count * self.config.dt

    @property
    def gravity_enabled(self) -> bool:
        return bool(self._a("gravity_enabled"))

    @property
    def external_magnitude(self) -> float:
        return float(self._a("external_magnitude"))


class ReplayController:
    """Stands in for a Controller: each advance() shows the next captured frame."""

    def __init__(self, trace: Trace) -> None:
        self.trace = trace
        self.sim = _ReplayState(trace)
        self.substeps = int(trace.meta["substeps"])
        self.grab_stiffness = float(trace.meta["grab_stiffness"])
        self.wind = float(trace.meta["wind"])
        self.colour_by_strain = True
        self.show_help = False
        self.paused = False
        self.diverged: str | None = None
        self.physics_rate = PhysicsRate()
        host = trace.meta.get("host") or "another machine"
        self.measured_on = f"on {host} while capturing"
        self._started = False

    @property
    def _i(self) -> int:
        return self.sim.index

    @property
    def grab(self) -> Grab | None:
        row, col, x, y = self.trace.arrays["grab"][self._i]
        if np.isnan(row):
            return None
        return Grab(int(row), int(col), (float(x), float(y)))

    @property
    def message(self) -> str:
        return str(self.trace.arrays["message"][self._i])

    @property
    def pin_label(self) -> str:
        return str(self.trace.arrays["pin_label"][self._i])

    def advance(self) -> int:
        """Move to the next frame (the first call shows frame 0); returns its steps."""
        if self._started:
            if self._i + 1 >= self.trace.frames:
                return 0
            self.sim.index += 1
        self._started = True
        a = self.trace.arrays
        i = self._i
        steps = int(a["step_count"][i] - (a["step_count"][i - 1] if i else 0))
        self.physics_rate.add(steps, float(a["physics_seconds"][i]))
        return steps
