"""The readout's words (no Qt): what runs, how fast, what the colours mean.

Live, it says what a newcomer needs to read the window: the engine and its device,
the grid, how simulated time compares with real time, the frame rate, how fast the
engine alone runs, and the keys' state. In a video it says only what a viewer of the
video needs: no frame rate of the renderer, no key hints.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import terms
from .colours import StrainScale
from .controller import FrameSource
from .pacing import scale_text


@dataclass(frozen=True)
class Readout:
    lines: list[str]
    legend: StrainScale | None  # the strain colours' scale, when springs are coloured
    alert: str = ""  # a line shown in red (the run stopped)


def amount(x: float) -> str:
    """26_400_000 -> '26 M', in the style a person reads aloud."""
    for scale, suffix in ((1e12, "T"), (1e9, "G"), (1e6, "M"), (1e3, "k")):
        if x >= scale:
            v = x / scale
            return f"{v:.3g} {suffix}" if v < 100 else f"{v:.0f} {suffix}"
    return f"{x:.0f}"


def factor(x: float) -> str:
    """A real-time factor: '1.0×', '0.42×', '160×'."""
    if x >= 100:
        return f"{x:,.0f}×"
    return f"{x:.1f}×" if x >= 0.95 else f"{x:.2g}×"


def engine_line(src: FrameSource) -> str:
    rows, cols = src.sim.shape
    return f"{src.engine.label} · grid {rows}×{cols}"


def speed_line(src: FrameSource, where: str = "") -> str:
    """How fast the physics would run with nothing drawn, as simulated seconds per
    second (a multiple of real time reads as nothing to a newcomer)."""
    speed = src.engine_speed
    if speed <= 0:
        return "physics idle"
    dt, points = src.sim.config.dt, src.sim.config.points
    return (
        f"without drawing, the engine simulates {seconds_per_second(speed * dt)} "
        f"({amount(speed * points)} point updates/s{where})"
    )


def seconds_per_second(x: float) -> str:
    """1053.2 -> '1,053 s per second', 0.42 -> '0.42 s per second'."""
    return f"{x:,.0f} s per second" if x >= 100 else f"{x:.2g} s per second"


def steps_per_frame(mean: float, dt: float) -> str:
    """'a 10 ms step every 1.2 frames' below one step a frame, else '3.4 steps of 10 ms
    per frame' (real time alternates between counts: the mean)."""
    step = f"{dt * 1e3:g} ms"
    if 0 < mean < 0.95:
        return f"a {step} step every {1.0 / mean:.2g} frames"
    n = f"{mean:.2g}" if abs(mean - round(mean)) > 0.05 else f"{round(mean)}"
    return f"{n} step{'' if n == '1' else 's'} of {step} per frame"


def live_readout(
    src: FrameSource,
    fps: float,
    sim_rate: float,
    strain: StrainScale,
    *,
    extra: str = "",
    torn: int = 0,
    largest: float | None = None,
) -> Readout:
    """The interactive window's readout (``torn``: how many springs have torn;
    ``largest``: the largest strain now, where springs can tear)."""
    sim, pacer = src.sim, src.pacer
    if src.paused:
        pace = "paused"
    else:
        if pacer.substeps:
            mean = float(pacer.substeps)
        else:  # real time: the mean, as frames alternate between counts
            mean = sim_rate / (fps * sim.config.dt) if fps > 0 else src.steps_last_frame
        per = steps_per_frame(mean, sim.config.dt)
        if pacer.real_time:
            aim = "" if pacer.time_scale == 1 else f", aiming at {scale_text(pacer.time_scale)}"
            slow = " (the engine cannot keep up)" if pacer.limited else ""
            pace = f"{factor(sim_rate)} real time{aim}{slow} · {fps:.0f} frames/s · {per}"
        else:
            pace = f"{factor(sim_rate)} real time · {fps:.0f} frames/s · {per} (fixed)"
    wind = sim.external_magnitude
    state = (
        f"t = {sim.time:.2f} s · gravity {'on' if sim.gravity_enabled else 'off'}"
        f" · random force {f'{wind:g} N' if wind > 0 else 'off'} · pins: {src.pin_label}"
    )
    status = " · ".join(s for s in (state, extra, _grab_text(src), "H: help") if s)
    speed = speed_line(src)
    if not src.paused and src.physics_ms > 0:
        speed += f" · physics {src.physics_ms:.2g} ms per frame"
    lines = [engine_line(src), pace, speed, status]
    return _with_message(src, _with_terms(src, lines, torn, largest), strain)


def video_readout(
    src: FrameSource,
    video_seconds: float,
    strain: StrainScale,
    *,
    torn: int = 0,
    largest: float | None = None,
) -> Readout:
    """A video frame's readout: what ran, how fast, the terms beyond the specification,
    the colours and the caption. ``video_seconds``: how far into the video this frame
    is (its end)."""
    sim = src.sim
    pace = sim.time / video_seconds if video_seconds > 0 else 0.0
    where = f", measured on {src.measured_on}" if src.measured_on else ""
    lines = [
        engine_line(src),
        f"t = {sim.time:.2f} s · plays at {factor(pace)} real time"
        if pace
        else f"t = {sim.time:.2f} s",
        speed_line(src, where),
    ]
    return _with_message(src, _with_terms(src, lines, torn, largest), strain)


def _with_terms(src: FrameSource, lines: list[str], torn: int, largest: float | None) -> list[str]:
    text = terms.describe(src.sim.config, torn, largest)
    return [*lines, text] if text else lines


def _grab_text(src: FrameSource) -> str:
    g = src.grab
    return f"pulling point ({g.row}, {g.col})" if g is not None else ""


def _with_message(src: FrameSource, lines: list[str], strain: StrainScale) -> Readout:
    message = src.message
    alert = message if src.diverged else ""
    if message and not alert:
        lines.append(message)
    return Readout(lines=lines, legend=strain if src.colour_by_strain else None, alert=alert)


def help_lines(src: FrameSource) -> list[str]:
    return [
        "Keys",
        "  G          gravity on/off",
        "  Space      pause / resume",
        "  R          reset to the start",
        "  P          next pin mode: corners, top (row held straight), none (falls free)",
        f"  W          random external force on/off (up to {src.wind:.3g} N per point)",
        "  K          shear and bend springs: none -> shear -> both -> bend -> none",
        "             (shear springs keep cells from folding inside out)",
        "  L          springs drawn: shear -> shear and bend -> neither (they act all the same)",
        "  X          tearing: off -> past 3x the largest strain now -> 2x -> 1.5x -> off",
        "  D          steady wind with drag: off -> blowing -> the other way -> off",
        "  O          obstacles off / on (none given: a ball under the cloth, a floor)",
        "  ] / [      run faster / slower than real time (x2, /2)",
        "  T          back to real time",
        "  + / -      fix the physics steps per frame (more / fewer)",
        "  B          next engine: CPU -> CUDA (-> CUDA fast) -> CPU, state kept",
        "  C          colour springs by strain / plain",
        "  A          draw every spring, however dense (default: lines 3 px apart at least)",
        "  S          screenshot (PNG)      V   start / stop recording (MP4)",
        "  F          fit the view to the cloth and its obstacles, and follow it",
        "  E          lab bench panels: energy, strain and sag plots, parameters",
        "  H          this help             Esc / Q   quit",
        "Mouse",
        "  left-drag on a point   pull it toward the cursor:",
        f"                         F = k_grab (cursor - point), k_grab = {src.grab_stiffness:g} N/m;",
        "                         with tearing on (X), pull hard to tear the cloth",
        "  left-drag elsewhere    pan       wheel   zoom",
        "  right-click a point    pin / unpin it",
    ]
