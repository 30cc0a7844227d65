"""Entry points: the interactive viewer, its frame-rate benchmark, and offscreen recording."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from .. import Config, Simulation
from . import environment
from .controller import Controller
from .scenario import Scenario
from .trace import real_time_substeps

WARMUP_FRAMES = 20


@dataclass(frozen=True)
class BenchmarkResult:
    frames: int
    seconds: float
    steps: int
    points: int
    substeps: int
    backend: str
    threads: int | None
    renderer: str
    physics_ms: float  # mean per frame
    scene_ms: float
    paint_ms: float

    @property
    def fps(self) -> float:
        return self.frames / self.seconds

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.seconds

    def summary(self) -> str:
        return (
            f"{self.frames} frames in {self.seconds:.2f} s: {self.fps:.1f} FPS, "
            f"{self.steps_per_second:.0f} steps/s "
            f"({self.steps_per_second * self.points:.3g} point-steps/s), "
            f"{self.substeps} substeps/frame, backend {self.backend}, threads {self.threads}, "
            f"GL {self.renderer}; per frame ({1e3 / self.fps:.2f} ms): physics "
            f"{self.physics_ms:.2f} ms, scene update {self.scene_ms:.2f} ms, paint calls "
            f"{self.paint_ms:.2f} ms, rest {self.other_ms:.2f} ms (GL finishing, composing and "
            "swapping the window, event loop)"
        )

    @property
    def other_ms(self) -> float:
        return 1e3 / self.fps - self.physics_ms - self.scene_ms - self.paint_ms


@dataclass(frozen=True)
class RecordResult:
    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    substeps: int
    steps: int
    sim_seconds: float
    wall_seconds: float
    backend: str

    def summary(self) -> str:
        speed = self.sim_seconds / (self.frames / self.fps)
        return (
            f"wrote {self.path}: {self.frames} frames, {self.size[0]}x{self.size[1]}, "
            f"{self.fps:g} fps, backend {self.backend}, {self.substeps} steps/frame "
            f"({self.sim_seconds:.2f} simulated s, plays at {speed:.2f}x real time), "
            f"rendered in {self.wall_seconds:.1f} s"
        )


def _start(cfg: Config, backend: str, threads: int | None, **controller_options):
    app = environment.application()
    info = environment.check_opengl()
    sim = Simulation(cfg, backend=backend, threads=threads)
    ctl = Controller(sim, cpu_threads=threads, **controller_options)
    return app, info, ctl


def view(
    cfg: Config,
    *,
    backend: str = "cpu",
    threads: int | None = None,
    substeps: int = 10,
    grab_stiffness: float | None = None,
    wind: float | None = None,
    size: tuple[int, int] = (1024, 800),
    output_dir: str | Path = ".",
    benchmark_frames: int | None = None,
    warmup_frames: int = WARMUP_FRAMES,
    colour_by_strain: bool = True,
) -> BenchmarkResult | None:
    """Open the viewer and run until it is closed, or for benchmark_frames frames."""
    from .window import ViewerWindow

    app, info, ctl = _start(
        cfg, backend, threads, substeps=substeps, grab_stiffness=grab_stiffness, wind=wind
    )
    ctl.colour_by_strain = colour_by_strain
    win = ViewerWindow(ctl, output_dir=output_dir, gl_renderer=info.renderer)
    win.resize(*size)
    bench = _FrameBenchmark(win, warmup_frames, benchmark_frames) if benchmark_frames else None
    win.show()
    win.start()
    app.exec()
    win.stop()
    return bench.result() if bench is not None else None


class _FrameBenchmark:
    """Times `frames` drawn frames after `warmup` ones, then closes the window."""

    def __init__(self, win, warmup: int, frames: int) -> None:

        self.win, self.warmup, self.frames = win, warmup, frames
        self._t0 = self._t1 = 0.0
        self._steps0 = self._steps1 = 0
        self._timings: dict[str, float] = {}
        win.frame_drawn.connect(self._on_frame)

    def _on_frame(self) -> None:
        from PySide6 import QtCore

        n = self.win.frames_drawn
        if n == self.warmup:
            self._t0 = time.perf_counter()
            self._steps0 = self.win.controller.sim.step_count
            self.win.timings.update(physics=0.0, scene=0.0, paint=0.0)
        elif n == self.warmup + self.frames:
            self._t1 = time.perf_counter()
            self._steps1 = self.win.controller.sim.step_count
            self._timings = dict(self.win.timings)
            self.win.stop()
            # not from inside paintGL, which emitted this signal
            QtCore.QTimer.singleShot(0, self.win.close)

    def result(self) -> BenchmarkResult:
        if self._t1 == 0.0:
            raise RuntimeError("the window closed before the benchmark finished")
        ctl = self.win.controller
        ms = {k: 1e3 * v / self.frames for k, v in self._timings.items()}
        return BenchmarkResult(
            frames=self.frames,
            seconds=self._t1 - self._t0,
            steps=self._steps1 - self._steps0,
            points=ctl.sim.config.points,
            substeps=ctl.substeps,
            backend=ctl.sim.backend,
            threads=ctl.sim.threads,
            renderer=self.win.gl_renderer,
            physics_ms=ms["physics"],
            scene_ms=ms["scene"],
            paint_ms=ms["paint"],
        )


def record(
    cfg: Config,
    out: str | Path,
    *,
    seconds: float = 10.0,
    fps: float = 30.0,
    size: tuple[int, int] = (960, 720),
    backend: str = "cpu",
    threads: int | None = None,
    substeps: int | None = None,
    grab_stiffness: float | None = None,
    wind: float | None = None,
    scenario: str = "demo",
) -> RecordResult:
    """Render round(seconds * fps) frames offscreen to an MP4 or GIF with the readout."""
    from .recorder import check_video_path

    path = check_video_path(out)
    frames = round(seconds * fps)
    if frames < 1:
        raise ValueError(f"seconds * fps = {seconds * fps:g} frames: need at least one")
    if substeps is None:
        substeps = real_time_substeps(fps, cfg.dt)
    app, info, ctl = _start(
        cfg, backend, threads, substeps=substeps, grab_stiffness=grab_stiffness, wind=wind
    )
    ctl.message_seconds = math.inf  # captions stay until the next, in simulated time
    script = Scenario(scenario, ctl, frames)
    return _render(app, info, ctl, path, frames, fps, size, script.before_frame)


def record_replay(
    trace_path: str | Path, out: str | Path, *, size: tuple[int, int] = (960, 720)
) -> RecordResult:
    """Render a trace captured by ``softbody trace`` (on any backend, any machine)."""
    from .recorder import check_video_path
    from .trace import ReplayController, Trace

    path = check_video_path(out)
    trace = Trace(trace_path)
    app = environment.application()
    info = environment.check_opengl()
    ctl = ReplayController(trace)
    return _render(app, info, ctl, path, trace.frames, trace.fps, size, lambda i: None)


def _render(app, info, ctl, path, frames, fps, size, before_frame) -> RecordResult:
    from .recorder import VideoWriter, qimage_to_rgb
    from .window import ViewerWindow

    win = ViewerWindow(ctl, gl_renderer=info.renderer)
    win.video_fps = fps
    win.readout_interval_s = 0.0  # every video frame shows its own clock
    win.resize(*size)
    win.fit_to_rest()
    t0 = time.perf_counter()
    with VideoWriter(path, fps, size) as writer:
        for i in range(frames):
            before_frame(i)
            win.advance_frame()
            writer.add(qimage_to_rgb(win.render_frame(), size))
            app.processEvents()
    wall = time.perf_counter() - t0
    win.close()
    sim = ctl.sim
    return RecordResult(
        path=path,
        frames=writer.frames,
        size=size,
        fps=fps,
        substeps=ctl.substeps,
        steps=sim.step_count,
        sim_seconds=sim.time,
        wall_seconds=wall,
        backend=sim.backend,
    )
