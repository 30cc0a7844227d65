"""Entry points: the interactive viewer, its frame-rate benchmark, and video recording."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

from .. import Config, Simulation, SimulationDiverged
from . import environment
from .controller import Controller, VideoClock
from .environment import ViewerUnavailableError
from .framerate import FrameSpan
from .options import WINDOW_SIZE, ViewOptions, with_fields
from .pacing import video_steps
from .recorder import RecordingError, check_video_path, gif_fps
from .scenes import DEFAULT_SCENARIO, Scenario
from .trace import TraceDiverged

WARMUP_FRAMES = 20
FRAME_TIMEOUT_MS = 10_000  # the bench's frame must be swapped within this
BENCHMARK_SUBSTEPS = 10  # `view --benchmark-frames` steps per frame unless told


@dataclass(frozen=True)
class BenchmarkResult:
    span: FrameSpan
    steps: int
    points: int
    substeps: int
    engine: str
    renderer: str
    size: tuple[int, int]
    panels: str = "no panels"  # the lab bench's panels: 'panels shown' / 'panels hidden'

    def summary(self) -> str:
        s = self.span
        ms = s.phase_ms
        rate = self.steps / s.seconds
        return (
            f"{s.frames} frames in {s.seconds:.2f} s: {s.fps:.1f} FPS, window "
            f"{self.size[0]}x{self.size[1]} ({self.panels}), {self.substeps} steps/frame "
            f"({rate:.0f} steps/s, {rate * self.points:.3g} point-steps/s), {self.engine}, "
            f"GL {self.renderer}; per frame ({1e3 / s.fps:.2f} ms): physics "
            f"{ms['physics']:.2f} ms, scene update {ms['scene']:.2f} ms, paint calls "
            f"{ms['paint']:.2f} ms, rest {s.other_ms:.2f} ms (GL finishing, swap, event loop)"
        )


@dataclass(frozen=True)
class RecordResult:
    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    steps: int
    sim_seconds: float
    wall_seconds: float
    engine: str
    note: str = ""

    def summary(self) -> str:
        speed = self.sim_seconds / (self.frames / self.fps)
        mbit = 8e-6 * self.path.stat().st_size / (self.frames / self.fps)
        return (
            f"wrote {self.path}: {self.frames} frames, {self.size[0]}x{self.size[1]}, "
            f"{self.fps:.4g} fps ({mbit:.2f} Mbit/s), {self.steps} steps on the {self.engine} "
            f"({self.sim_seconds:.2f} simulated s: plays at {speed:.2f}x real time), "
            f"rendered in {self.wall_seconds:.1f} s{self.note}"
        )


def _controller(cfg: Config, options: ViewOptions, substeps: int | None = None) -> Controller:
    """The controller of a new simulation (bad options fail here, before Qt starts),
    then the display checked, then the engine's speed measured. ``substeps`` fixes the
    pacer's steps; a video's frames pass their own steps to advance()."""
    sim = Simulation(cfg, backend=options.backend, threads=options.threads)
    ctl = Controller(
        sim,
        substeps=substeps,
        grab_stiffness=options.grab_stiffness,
        wind=options.wind,
        cpu_threads=options.threads,
    )
    environment.application()
    environment.check_opengl()
    ctl.measure_speed()  # the readout's "engine alone", before the first frame
    return ctl


def view(
    cfg: Config,
    options: ViewOptions | None = None,
    *,
    output_dir: str | Path = ".",
    benchmark_frames: int | None = None,
    warmup_frames: int = WARMUP_FRAMES,
    **fields,
) -> BenchmarkResult | None:
    """Open the viewer and run until it is closed; or, with benchmark_frames, time that
    many frames (of ``substeps``, default 10, steps each) as fast as they draw.

    ``options`` (or ViewOptions fields as keywords): the engine, steps and drawing;
    its ``scenario`` is a scene's script to play live (its events that need no mouse).
    """
    from .window import MAX_FPS, ViewerWindow

    options = with_fields(options, fields)
    substeps = options.substeps
    if benchmark_frames and substeps is None:
        substeps = BENCHMARK_SUBSTEPS
    size = options.size or WINDOW_SIZE
    ctl = _controller(cfg, options, substeps)
    app = environment.application()
    info = environment.check_opengl()
    win = ViewerWindow(
        ctl,
        output_dir=output_dir,
        gl_renderer=info.renderer,
        strain_scale=options.strain_scale,
        max_fps=None if benchmark_frames else MAX_FPS,
        all_springs=options.all_springs,
        script=Scenario(options.scenario, ctl, 0, live=True) if options.scenario else None,
    )
    shown = _lab_bench(win, options.panels is not False, output_dir)  # default: shown
    if shown is win:
        win.resize(*size)
    else:
        shown.resize_cloth(*size)
    bench = (
        _FrameBenchmark(win, warmup_frames, benchmark_frames, shown) if benchmark_frames else None
    )
    shown.show()
    win.start()
    app.exec()
    win.stop()
    return bench.result(size) if bench is not None else None


def _lab_bench(win, panels: bool, output_dir):
    """The window inside a lab bench (its panels shown or not), or alone where pyqtgraph
    is missing and no panels were asked for."""
    try:
        from .labbench import LabBench
    except ImportError as exc:
        if panels:
            raise ViewerUnavailableError(
                f"the lab bench needs pyqtgraph ({exc}): pip install 'softbody[viewer]', "
                "or run with --no-panels"
            ) from exc
        return win
    return LabBench(win, panels=panels, output_dir=output_dir)


class _FrameBenchmark:
    """Times `frames` drawn frames after `warmup` ones with the window's meter, then
    closes the window (``top``: the window shown, the lab bench or the cloth's own)."""

    def __init__(self, win, warmup: int, frames: int, top=None) -> None:
        self.win, self.warmup, self.frames = win, warmup, frames
        self.top = top or win
        self._span: FrameSpan | None = None
        self._steps0 = self._steps = 0
        win.frame_drawn.connect(self._on_frame)

    def _on_frame(self) -> None:
        from PySide6 import QtCore

        n = self.win.frames_drawn
        if self.win.controller.diverged:  # no frame rate to measure: stop now
            self.win.stop()
            QtCore.QTimer.singleShot(0, self.top.close)
        elif n == self.warmup:
            self.win.meter.start_span()
            self._steps0 = self.win.controller.sim.step_count
        elif n == self.warmup + self.frames:
            self._span = self.win.meter.span()
            self._steps = self.win.controller.sim.step_count - self._steps0
            self.win.stop()
            QtCore.QTimer.singleShot(0, self.top.close)

    def result(self, size) -> BenchmarkResult:
        ctl = self.win.controller
        if ctl.diverged:  # a diverged run's frames time nothing (0 steps/s): a failure
            raise SimulationDiverged(ctl.sim.step_count, f"the benchmark's run {ctl.diverged}")
        if self._span is None:
            raise RecordingError("the window closed before the benchmark finished")
        return BenchmarkResult(
            span=self._span,
            steps=self._steps,
            points=ctl.sim.config.points,
            substeps=ctl.substeps,
            engine=ctl.engine.label,
            renderer=self.win.gl_renderer,
            size=size,
            panels=_panels_state(self.top),
        )


def _panels_state(top) -> str:
    shown = getattr(top, "panels_shown", None)
    return "no panels" if shown is None else ("panels shown" if shown else "panels hidden")


def record(
    cfg: Config, out: str | Path, options: ViewOptions | None = None, **fields
) -> RecordResult:
    """Render round(seconds * fps) frames of a scripted scene offscreen to MP4 or GIF.

    ``options`` (or ViewOptions fields as keywords): each frame runs the steps that
    make the video play at ``time_scale`` x real time (or ``substeps``); the script is
    ``scenario``, else the demo. A run that diverges raises TraceDiverged and leaves
    no file.
    """
    options = with_fields(options, fields)
    path = check_video_path(out)
    fps, note = _video_fps(path, options.video_fps(gif=_is_gif(path)))
    frames = options.frame_count(fps)
    ctl = _controller(cfg, options)
    ctl.clock = clock = VideoClock(fps)  # captions last MESSAGE_SECONDS of the video
    script = Scenario(options.scenario or DEFAULT_SCENARIO, ctl, frames)

    def step_frame(i: int) -> None:
        clock.frame = i
        script.before_frame(i)
        ctl.advance(options.substeps or video_steps(i, fps, cfg.dt, options.time_scale))
        if ctl.diverged:
            raise TraceDiverged(ctl.sim.step_count, f"the recorded run {ctl.diverged}")

    return _render(ctl, path, frames, fps, options, step_frame, note)


def record_replay(
    trace_paths: str | Path | list,
    out: str | Path,
    options: ViewOptions | None = None,
    **fields,
) -> RecordResult:
    """Film traces from ``softbody trace`` (any engine, any machine), re-run here: one
    trace full frame; several traces of one scene side by side, started together on
    one clock (see trace.py). Only the drawing options apply (``size``, ``strain_scale``,
    ``all_springs``): the rest are the traces'."""
    from .trace import Race, ReplayController, Trace

    options = with_fields(options, fields)
    path = check_video_path(out)
    paths = trace_paths if isinstance(trace_paths, list) else [trace_paths]
    if options.panels and len(paths) > 1:
        raise RecordingError(
            f"panels=True with {len(paths)} traces: the plots show one cloth, so film "
            "one trace with them (or leave --panels out)"
        )
    traces = [Trace(p) for p in paths]
    fps, note = _video_fps(path, traces[0].fps)
    if fps != traces[0].fps:
        raise RecordingError(
            f"the trace has {traces[0].fps:g} frames/s, which a GIF cannot play{note}: "
            "film it as .mp4, or trace it again with --fps 20"
        )
    environment.application()
    if len(traces) == 1:
        ctls = [ReplayController(traces[0])]
        step_frame = lambda i: ctls[0].advance()  # noqa: E731
        title = ""
    else:
        race = Race(traces)
        ctls, step_frame, title = race.controllers, race.before_frame, race.title
    result = _render(ctls, path, traces[0].frames, fps, options, step_frame, "", title)
    worst = max(c.max_deviation for c in ctls)
    return dataclasses.replace(
        result, note=result.note + f"; matched the traces' states within {worst:.3g} m"
    )


def _is_gif(path: Path) -> bool:
    return path.suffix.lower() == ".gif"


def _video_fps(path: Path, fps: float) -> tuple[float, str]:
    if not _is_gif(path) or gif_fps(fps) == fps:
        return fps, ""
    return gif_fps(fps), f" (a GIF plays 100/n fps: {fps:g} became {gif_fps(fps):.4g})"


def _render(
    sources, path: Path, frames, fps, options: ViewOptions, step_frame, note, title=""
) -> RecordResult:
    from .offscreen import OffscreenCanvas
    from .recorder import VideoWriter

    environment.check_opengl()
    sources = sources if isinstance(sources, list) else [sources]
    size = options.video_size(gif=_is_gif(path))
    canvas = OffscreenCanvas(
        sources,
        size,
        video_fps=fps,
        strain_scale=options.strain_scale,
        all_springs=options.all_springs,
    )
    for stage in canvas.stages:
        stage.title = title
    plots = _video_panels(sources, size, options.panels)
    frame_size = (size[0] + (plots.width if plots else 0), size[1])
    t0 = time.perf_counter()
    try:
        with VideoWriter(path, fps, frame_size) as writer:
            frame = None
            for i in range(frames):
                step_frame(i)
                frame = plots.beside(canvas.render(), frame) if plots else canvas.render()
                writer.add(frame)
    except BaseException:
        path.unlink(missing_ok=True)  # no half video, no frozen "diverged" frames
        raise
    finally:
        canvas.close()
        if plots:
            plots.close()
    sim = sources[0].sim
    return RecordResult(
        path=path,
        frames=writer.frames,
        size=frame_size,
        fps=fps,
        steps=sim.step_count,
        sim_seconds=sim.time,
        wall_seconds=time.perf_counter() - t0,
        engine=" vs ".join(s.engine.label for s in sources),
        note=note,
    )


def _video_panels(sources: list, size: tuple[int, int], panels: bool | None):
    """The lab bench's plots for a video (None: none, the default); of one cloth only."""
    if not panels:
        return None
    try:
        from .video_panels import VideoPanels
    except ImportError as exc:
        raise ViewerUnavailableError(
            f"the plots need pyqtgraph ({exc}): pip install 'softbody[viewer]'"
        ) from exc
    return VideoPanels(sources[0], size[1])


class FrameRenderer:
    """The viewer's frame for ``softbody bench graphics``: the window, shown, drawing
    and swapping one frame per ``render()`` exactly as the live viewer does (its
    FrameMeter counts them); the harness steps the simulation itself."""

    def __init__(self, sim: Simulation, width: int, height: int) -> None:
        from PySide6 import QtCore

        from .window import ViewerWindow

        self._app = environment.application()
        self.gl_renderer = environment.check_opengl().renderer
        ctl = Controller(sim, substeps=1)
        ctl.paused = True  # the harness steps; the window only draws
        self.window = ViewerWindow(ctl, gl_renderer=self.gl_renderer, max_fps=None)
        self.window.resize(width, height)
        self.window.show()
        self._loop = QtCore.QEventLoop()
        self._timeout = QtCore.QTimer()
        self._timeout.setSingleShot(True)
        self._timeout.timeout.connect(self._loop.quit)
        self.window.frame_drawn.connect(self._loop.quit)
        self.render()  # the first frame creates the GL objects

    def render(self) -> None:
        """Draw and swap one frame of the simulation's current state."""
        drawn = self.window.frames_drawn
        self.window.sync_scene(refresh=False)
        self._timeout.start(FRAME_TIMEOUT_MS)
        self._loop.exec()  # until the frame is swapped
        if self.window.frames_drawn == drawn:
            raise ViewerUnavailableError(
                f"the window drew no frame within {FRAME_TIMEOUT_MS} ms (is it exposed?)"
            )

    def close(self) -> None:
        self.window.close()
        self.window.deleteLater()
        self._app.processEvents()
