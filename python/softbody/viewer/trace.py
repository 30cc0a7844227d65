"""Run the recording's scene without Qt on any machine, and replay it into a video here.

``softbody trace`` runs the scripted scene through the Controller, as ``softbody
record`` would, on any engine (a GPU machine without display or Qt will do), and
saves what the replay needs to run it again: the configuration, each frame's step
count and inputs (gravity, wind, the mouse's grab), a fingerprint of each frame's
positions (a grid of at most 16 x 16 sample points), and where and how fast it ran
(the device's name, the engine's sustained speed on this grid, each frame's physics
time). A 1024x1024 run's trace is a few hundred kB where its positions would be
gigabytes.

``softbody record --replay`` runs the same steps with the same inputs on the CPU
engine here, checks every frame against the fingerprint (the CUDA engine is
bit-identical to the CPU engine, so they agree exactly), and films it with the
tracing machine's engine, device and speed in the readout.

Several traces of one scene (on different engines) race: each carries its engine's
sustained speed (steps per second of one long step() on that grid), and the
comparison video runs one clock for all of them, the engines' own time slowed down so
the fastest finishes its run as the video ends. At each video frame every panel shows
the frame its engine had reached by then: the slower engine's cloth visibly lags, and
the readout says how much time is shown.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import Config, ConfigError, Simulation, SimulationDiverged, StateError, __version__
from .controller import Controller, Grab, VideoClock
from .engine import EngineInfo, sustained_speed
from .options import ViewOptions, with_fields
from .pacing import Pacer, video_steps
from .recorder import RecordingError
from .scenes import DEFAULT_SCENARIO, Scenario

TRACE_FORMAT = 2
FINGERPRINT_SIDE = 16  # sample points per side of the fingerprint
FINGERPRINT_TOLERANCE_M = 1e-4  # a replay further than this from the trace is refused
REPLAYABLE = ("cpu", "cuda")  # bit-identical engines: the CPU replays them exactly


class TraceDiverged(SimulationDiverged):
    """The traced or recorded run diverged: no file is written."""


def fingerprint_index(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the sample grid (edges included)."""
    r = np.unique(np.linspace(0, rows - 1, min(rows, FINGERPRINT_SIDE)).round().astype(int))
    c = np.unique(np.linspace(0, cols - 1, min(cols, FINGERPRINT_SIDE)).round().astype(int))
    return r, c


@dataclass(frozen=True)
class CaptureResult:
    path: Path
    frames: int
    steps: int
    engine: EngineInfo
    speed: float  # sustained steps/s
    points: int
    dt: float

    def summary(self) -> str:
        return (
            f"wrote {self.path}: {self.frames} frames, {self.steps} steps on the "
            f"{self.engine.label}; engine alone {self.speed:,.0f} steps/s = "
            f"{self.speed * self.points:.3g} point-steps/s ({self.speed * self.dt:,.1f}x real time)"
        )


def capture(
    cfg: Config, out: str | os.PathLike, options: ViewOptions | None = None, **fields
) -> CaptureResult:
    """Run round(seconds * fps) frames of the scenario (else the demo) and save the trace.

    ``options`` (or ViewOptions fields as keywords); those of the drawing (size,
    strain_scale, all_springs) play no part."""
    options = with_fields(options, fields)
    backend, threads, fps = options.backend, options.threads, options.video_fps()
    scenario = options.scenario or DEFAULT_SCENARIO
    path = Path(out)
    if path.suffix != ".npz":
        raise ConfigError("out", str(path), "a file name ending in .npz")
    if backend not in REPLAYABLE:
        raise ConfigError(
            "backend",
            backend,
            f"one of {', '.join(REPLAYABLE)}: a replay re-runs the trace on "
            "the CPU engine, which only the bit-identical engines match",
        )
    frames = options.frame_count()
    sim = Simulation(cfg, backend=backend, threads=threads)
    ctl = Controller(
        sim, grab_stiffness=options.grab_stiffness, wind=options.wind, cpu_threads=threads
    )
    ctl.clock = clock = VideoClock(fps)  # captions last as long as in `record`
    script = Scenario(scenario, ctl, frames)
    rows_i, cols_i = fingerprint_index(*cfg.shape)
    log = _FrameLog(frames, len(rows_i), len(cols_i))
    for i in range(frames):
        clock.frame = i
        script.before_frame(i)
        log.inputs(i, ctl)
        n = options.substeps or video_steps(i, fps, cfg.dt, options.time_scale)
        t0 = time.perf_counter()
        ctl.advance(n)
        log.physics_seconds[i] = time.perf_counter() - t0
        if ctl.diverged:
            raise TraceDiverged(
                ctl.sim.step_count, f"the traced run {ctl.diverged} No trace written."
            )
        log.outputs(i, ctl, rows_i, cols_i)
    speed = sustained_speed(cfg, backend, threads)
    meta = {
        "format": TRACE_FORMAT,
        "config": cfg.to_dict(),
        "engine": ctl.engine.to_dict(),
        "fps": fps,
        "time_scale": options.time_scale,
        "scenario": scenario,
        "grab_stiffness": ctl.grab_stiffness,
        "wind": ctl.wind,
        "speed_steps_per_s": speed,
        "softbody": __version__,
        "fingerprint_rows": rows_i.tolist(),
        "fingerprint_cols": cols_i.tolist(),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, meta=np.array(json.dumps(meta)), **log.arrays())
    return CaptureResult(
        path=path,
        frames=frames,
        steps=int(log.steps.sum()),
        engine=ctl.engine,
        speed=speed,
        points=cfg.points,
        dt=cfg.dt,
    )


class _FrameLog:
    """Per-frame arrays of a trace: the inputs before, the results after each frame."""

    def __init__(self, frames: int, fr: int, fc: int) -> None:
        self.steps = np.zeros(frames, np.int64)
        self.physics_seconds = np.zeros(frames, np.float64)
        self.gravity_enabled = np.zeros(frames, bool)
        self.external_magnitude = np.zeros(frames, np.float64)
        self.grab = np.full((frames, 4), np.nan)  # row, col, target x, target y
        self.pin_label = [""] * frames
        self.message = [""] * frames
        self.fingerprint = np.zeros((frames, fr, fc, 2), np.float32)

    def inputs(self, i: int, ctl: Controller) -> None:
        s = ctl.sim
        self.gravity_enabled[i] = s.gravity_enabled
        self.external_magnitude[i] = s.external_magnitude
        if ctl.grab is not None:
            self.grab[i] = (ctl.grab.row, ctl.grab.col, *ctl.grab.target)
        self.pin_label[i] = ctl.pin_label

    def outputs(self, i: int, ctl: Controller, rows_i, cols_i) -> None:
        self.steps[i] = ctl.steps_last_frame
        self.message[i] = ctl.message
        self.fingerprint[i] = ctl.sim.positions[np.ix_(rows_i, cols_i)]

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "steps": self.steps,
            "physics_seconds": self.physics_seconds,
            "gravity_enabled": self.gravity_enabled,
            "external_magnitude": self.external_magnitude,
            "grab": self.grab,
            "pin_label": np.array(self.pin_label, dtype=str),
            "message": np.array(self.message, dtype=str),
            "fingerprint": self.fingerprint,
        }


class Trace:
    """A captured run, loaded and checked."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        try:
            with np.load(self.path, allow_pickle=False) as data:
                self.meta = json.loads(str(data["meta"]))
                self.arrays = {k: data[k] for k in data.files if k != "meta"}
        except (OSError, ValueError, KeyError, EOFError) as exc:
            if isinstance(exc, FileNotFoundError):
                raise
            raise StateError(f"{self.path} is not a softbody trace: {exc}") from None
        if self.meta.get("format") != TRACE_FORMAT:
            raise StateError(
                f"{self.path}: trace format {self.meta.get('format')} is not {TRACE_FORMAT} "
                "(trace it again with this version)"
            )
        self.config = Config(**self.meta["config"])
        self.frames = len(self.arrays["steps"])
        self.fps = float(self.meta["fps"])
        self.engine = EngineInfo.from_dict(self.meta["engine"])


class ReplayController(Controller):
    """Re-runs a trace on the CPU engine here, one traced frame per advance(), each
    checked against the trace's fingerprint; the readout shows the tracing machine's
    engine and speed."""

    def __init__(self, trace: Trace, threads: int | None = None) -> None:
        meta = trace.meta
        sim = Simulation(trace.config, backend="cpu", threads=threads)
        super().__init__(
            sim,
            grab_stiffness=meta["grab_stiffness"],
            wind=meta["wind"],
            pacer=Pacer(trace.config.dt, substeps=1),
        )
        self.trace = trace
        self._engine = trace.engine
        self.measured_on = trace.engine.host or "the tracing machine"
        self.sustained_speed = float(meta["speed_steps_per_s"])
        self.index = -1
        self.max_deviation = 0.0
        self._rows = np.asarray(meta["fingerprint_rows"])
        self._cols = np.asarray(meta["fingerprint_cols"])

    @property
    def message(self) -> str:
        return str(self.trace.arrays["message"][self.index]) if self.index >= 0 else ""

    def advance(self, steps: int | None = None) -> int:
        """The next traced frame (the first call runs frame 0); 0 past the end."""
        a = self.trace.arrays
        i = self.index + 1
        if i >= self.trace.frames:
            self.steps_last_frame = 0
            return 0
        self.index = i
        self._apply_inputs(i)
        done = super().advance(int(a["steps"][i]))
        if self.diverged:
            raise StateError(f"the replay stopped at frame {i}: {self.diverged}")
        got = self.sim.positions[np.ix_(self._rows, self._cols)]
        deviation = float(np.max(np.abs(got.astype(np.float64) - a["fingerprint"][i])))
        self.max_deviation = max(self.max_deviation, deviation)
        if not deviation <= FINGERPRINT_TOLERANCE_M:
            raise StateError(
                f"the replay of {self.trace.path} left the traced run at frame {i}: positions "
                f"differ by {deviation:.3g} m (> {FINGERPRINT_TOLERANCE_M:g}); was it traced "
                "with another softbody version?"
            )
        return done

    def _apply_inputs(self, i: int) -> None:
        a = self.trace.arrays
        sim = self.sim
        label = str(a["pin_label"][i])
        if label != self.pin_label and label in ("corners", "top", "none"):
            self.set_pin_mode(label)
        sim.gravity_enabled = bool(a["gravity_enabled"][i])
        sim.external_magnitude = float(a["external_magnitude"][i])
        row, col, x, y = a["grab"][i]
        if np.isnan(row):
            self.release()
        elif self.grab is None or (self.grab.row, self.grab.col) != (int(row), int(col)):
            self.grab_point(int(row), int(col), (float(x), float(y)))
        else:
            self.grab = Grab(int(row), int(col), (float(x), float(y)))


class Race:
    """The replays of traces of one scene, advanced on one clock."""

    def __init__(self, traces: list[Trace]) -> None:
        first = traces[0]
        for t in traces[1:]:
            same = t.config == first.config and np.array_equal(
                t.arrays["steps"], first.arrays["steps"]
            )
            if not same or t.fps != first.fps:
                raise RecordingError(
                    f"{t.path} and {first.path} are not traces of one scene (grid, steps per "
                    "frame and frame rate must match): trace both with the same options"
                )
        speeds = [float(t.meta["speed_steps_per_s"]) for t in traces]
        if min(speeds) <= 0:
            raise RecordingError("a trace has no measured engine speed to race with")
        self.controllers = [ReplayController(t) for t in traces]
        self.frames = first.frames
        self.fps = first.fps
        self._speeds = speeds
        self._ends = np.cumsum(first.arrays["steps"])  # steps done after each frame
        video_s = self.frames / self.fps
        engine_s = self._ends[-1] / max(speeds)  # the fastest engine's time for the run
        self.slowdown = video_s / engine_s  # video seconds per second of the engines
        title = f"started together · 1 s of video = {_duration(1 / self.slowdown)} of the engines'"
        self.title = title

    def before_frame(self, i: int) -> None:
        """Advance every replay to where its engine was at the end of video frame i."""
        engine_s = (i + 1) / self.fps / self.slowdown
        for ctl, speed in zip(self.controllers, self._speeds, strict=True):
            reached = int(np.searchsorted(self._ends, speed * engine_s * (1 + 1e-9), "right"))
            while ctl.index + 1 < min(reached, self.frames):
                ctl.advance()


def _duration(seconds: float) -> str:
    if seconds >= 1:
        return f"{seconds:.3g} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.3g} ms"
    return f"{seconds * 1e6:.3g} µs"
