"""The `view`, `record` and `trace` subcommands: ``register(subparsers)`` adds them.

Every Config field becomes an option (``--spring-coeff 12``), derived from the
dataclass so nothing is listed twice; the run's options are read into one ViewOptions
(options.py), which checks their ranges. ``python -m softbody.viewer.cli view ...``
runs them without the main CLI. Exit codes: 0 done, 1 failed (for example the run
diverged, or no display), 2 bad usage (an option out of range).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from .. import PIN_MODES, Config, ConfigError, SoftbodyError, machine, stability
from .controller import GRAB_STIFFNESS_PER_SPRING, WIND_PER_WEIGHT
from .options import (
    GIF_FPS,
    GIF_SIZE,
    PANEL_WIDTH,
    VIDEO_FPS,
    VIDEO_SIZE,
    WINDOW_SIZE,
    ViewOptions,
)
from .parameters import describe
from .recorder import RecordingError, check_video_path, parse_size
from .scenes import SCENARIOS, SCENES, default_scenario, scene_config

DEFAULT_WINDOW_SIZE = f"{WINDOW_SIZE[0]}x{WINDOW_SIZE[1]}"
DEFAULT_VIDEO_SIZE = f"{VIDEO_SIZE[0]}x{VIDEO_SIZE[1]}"
EXIT_CODES = "exit status: 0 done, 1 failed (e.g. the run diverged), 2 bad usage"


def register(subparsers) -> None:
    """Add `view`, `record` and `trace` to an argparse subparsers object (each sets
    ``func``, which takes the parsed args and returns an exit code)."""
    view = subparsers.add_parser(
        "view",
        help="open the interactive OpenGL viewer",
        description="Open a window drawing every spring, in real time; H in the window "
        "lists the keys.",
        epilog=EXIT_CODES,
    )
    add_config_options(view)
    _add_scene_choice(view, live=True)
    _add_run_options(view, live=True)
    view.add_argument(
        "--size",
        default=None,
        metavar="WxH",
        help=f"window size in pixels (default {DEFAULT_WINDOW_SIZE})",
    )
    view.add_argument(
        "--output-dir",
        default=".",
        type=Path,
        metavar="DIR",
        help="where S (screenshot) and V (recording) write files (default: .)",
    )
    view.add_argument(
        "--panels",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the lab bench's panels beside the cloth: energy, strain and sag plots, a "
        "strain histogram, the parameters (default: shown; E shows and hides them)",
    )
    view.add_argument(
        "--benchmark-frames",
        type=_positive_int,
        default=None,
        metavar="N",
        help="draw N frames as fast as possible (--substeps steps each, default 10), "
        "print the frame rate, exit",
    )
    view.set_defaults(func=run_view)

    record = subparsers.add_parser(
        "record",
        help="render a scripted run to a video file (MP4 or GIF) offscreen",
        description="Render a scripted run offscreen (a display or Xvfb is still needed "
        "for OpenGL) to MP4 or GIF, chosen by the extension, with the readout burnt in.",
        epilog=EXIT_CODES,
    )
    add_config_options(record)
    _add_scene_choice(record, live=False)
    _add_run_options(record, live=False)
    record.add_argument(
        "--out", required=True, type=Path, metavar="FILE", help="output video, .mp4 or .gif"
    )
    _add_scene_options(record, video=True)
    record.add_argument(
        "--size",
        default=None,
        metavar="WxH",
        help=f"the cloth's frame size in pixels, even numbers (default {DEFAULT_VIDEO_SIZE}; "
        f"a GIF: {GIF_SIZE[0]}x{GIF_SIZE[1]}, to keep it small; --panels adds their width)",
    )
    record.add_argument(
        "--panels",
        action="store_true",
        help=f"the lab bench's plots beside the cloth ({PANEL_WIDTH} pixels more width): "
        "energies, largest strain and sag over simulated time, the strain histogram "
        "(default: the cloth alone)",
    )
    record.add_argument(
        "--replay",
        type=Path,
        action="append",
        default=None,
        metavar="TRACE",
        help="film a trace from `softbody trace` (e.g. captured on a GPU machine without "
        "a display): its steps are re-run here on the CPU engine, checked against the "
        "trace, and shown with the tracing machine's engine and speed; the simulation "
        "and scene options are then the trace's. Given twice or more (traces of one "
        "scene on different engines): side by side, started together, each engine at "
        "its measured speed",
    )
    record.set_defaults(func=run_record)

    trace = subparsers.add_parser(
        "trace",
        help="run the recording's scene without Qt and save a trace (.npz) to film later",
        description="Run the scene `record` would film, with no Qt, display or OpenGL "
        "(a GPU machine will do), and save each frame's steps and inputs, a fingerprint "
        "of its positions, the device's name and the engine's measured speed; "
        "`softbody record --replay TRACE.npz --out FILE.mp4` films it later.",
        epilog=EXIT_CODES,
    )
    add_config_options(trace)
    _add_scene_choice(trace, live=False)
    _add_run_options(trace, live=False, drawn=False)
    trace.add_argument(
        "--out", required=True, type=Path, metavar="TRACE", help="output trace, .npz"
    )
    _add_scene_options(trace, video=False)
    trace.set_defaults(func=run_trace)


def _add_scene_options(parser: argparse.ArgumentParser, *, video: bool) -> None:
    # A trace writes no video: its frames are the ones a later `record --replay` films.
    what = "video" if video else "trace"
    parser.add_argument(
        "--seconds",
        type=float,
        default=ViewOptions.seconds,
        help=f"length of the {what} in seconds of playback (default {ViewOptions.seconds:g})",
    )
    gif = (
        f"; a GIF: {GIF_FPS:g}, and it plays 100/n fps"
        if video
        else "; the video filmed from it plays at this rate"
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=None,
        help=f"{what} frames per second (default {VIDEO_FPS:g}{gif})",
    )
    parser.add_argument(
        "--time-scale",
        type=float,
        default=ViewOptions.time_scale,
        metavar="X",
        help=f"simulated seconds per second of the {what}: it plays at X times real time "
        "(default 1)",
    )
    parser.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default=None,
        help="demo: fall, hang, the mouse pulls a corner, release, wind; hang: no "
        "interaction; curtain: the mouse tears a point out, the rod lets go, the cloth "
        "falls on what is below it (default: the --scene's own, else demo)",
    )


def _add_scene_choice(parser: argparse.ArgumentParser, *, live: bool) -> None:
    parser.add_argument(
        "--scene",
        choices=SCENES,
        default=None,
        help="a demo scene: curtain, a curtain pinned along the top over a ball and a "
        "floor, with shear and bend springs and tearing on; its rod lets go and the ball "
        "tears it. The scene sets the simulation parameters, sized to --rows/--cols "
        "(default 32x64); options given win"
        + (" (R plays it again)" if live else "; it also picks the scenario"),
    )


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """One option per Config field; unset options keep Config's defaults."""
    group = parser.add_argument_group("simulation parameters (softbody.Config)")
    for field in dataclasses.fields(Config):
        if not field.init:  # bookkeeping, not a parameter
            continue
        default = field.default
        flag = "--" + field.name.replace("_", "-")
        text = f"{describe(field.name)} (default {_shown(field.name, default)})"
        if isinstance(default, bool):
            group.add_argument(
                flag,
                dest=field.name,
                action=argparse.BooleanOptionalAction,
                default=argparse.SUPPRESS,
                help=text,
            )
        elif field.name == "pin":
            group.add_argument(
                flag, dest=field.name, choices=PIN_MODES, default=argparse.SUPPRESS, help=text
            )
        elif isinstance(default, tuple):  # wind_velocity (X Y), circles (X Y R, repeated)
            pair = field.name == "wind_velocity"
            group.add_argument(
                flag,
                dest=field.name,
                type=float,
                nargs=2 if pair else 3,
                action="store" if pair else "append",
                default=argparse.SUPPRESS,
                metavar=("X", "Y") if pair else ("X", "Y", "R"),
                help=text + ("" if pair else "; repeat for more circles"),
            )
        else:
            kind = int if isinstance(default, int) else float
            group.add_argument(
                flag,
                dest=field.name,
                type=kind,
                default=argparse.SUPPRESS,
                metavar=field.name.upper(),
                help=text,
            )


def _shown(name: str, default: object) -> str:
    if name == "rest_length" and default is None:
        return "the spacing"
    if default is None:
        return "unset"
    if isinstance(default, bool):
        return "on" if default else "off"
    if isinstance(default, tuple):
        return " ".join(f"{v:g}" for v in default) if default else "none"
    return default if isinstance(default, str) else f"{default:g}"


def config_from_args(args: argparse.Namespace) -> Config:
    given = {name: getattr(args, name) for name in Config.field_names() if hasattr(args, name)}
    scene = getattr(args, "scene", None)
    return scene_config(scene, given) if scene else Config(**given)


def options_from_args(args: argparse.Namespace, *, scenario: str | None) -> ViewOptions:
    """The ViewOptions fields this command has options for, the rest at their defaults;
    ``scenario`` as the command resolves it (live, only a scene's plays)."""
    names = [f.name for f in dataclasses.fields(ViewOptions) if f.name != "scenario"]
    given = {name: getattr(args, name) for name in names if hasattr(args, name)}
    if given.get("size") is not None:
        given["size"] = parse_size(given["size"])
    return ViewOptions(**given, scenario=scenario)


def _add_run_options(parser: argparse.ArgumentParser, *, live: bool, drawn: bool = True) -> None:
    group = parser.add_argument_group("running")
    group.add_argument(
        "--backend",
        default="cpu",
        help="engine to start on (default cpu; `softbody info` lists those that run "
        "here)" + ("; B switches live" if live else ""),
    )
    group.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU worker threads (default: one per core; a warning beyond "
        f"{machine.THREADS_PER_CORE_WARNING} per core)",
    )
    sub_help = (
        "fix the physics steps per drawn frame (default: real time, as many as the "
        "frame rate needs; +/- change them, T returns to real time)"
        if live
        else "fix the physics steps per video frame (default: as many as --time-scale needs)"
    )
    group.add_argument("--substeps", type=int, default=None, help=sub_help)
    group.add_argument(
        "--grab-stiffness",
        type=float,
        default=None,
        metavar="K",
        help="stiffness of the spring that pulls a grabbed point toward the cursor, N/m "
        f"(default {GRAB_STIFFNESS_PER_SPRING:g} x spring_coeff, lowered where stretched "
        "springs would make it unstable). It must stay below 8 x mass / dt^2: 800 N/m "
        "for the default mass 0.01 kg and dt 0.01 s; stiffer, the grabbed point alone "
        "overshoots and the run diverges",
    )
    group.add_argument(
        "--random-force",
        dest="wind",
        type=float,
        default=None,
        metavar="N",
        help="largest random force on each point that the W key switches on, N (default: "
        f"external_magnitude if set, else {WIND_PER_WEIGHT:g} x mass x gravity); the steady "
        "wind is --wind-velocity with --wind-drag",
    )
    # the old name of --random-force, kept working but not advertised (it is no wind)
    group.add_argument("--wind", dest="wind", type=float, help=argparse.SUPPRESS)
    if not drawn:
        return
    group.add_argument(
        "--strain-scale",
        type=float,
        default=None,
        metavar="S",
        help="strain at which a spring is fully red (stretched) or blue (compressed), "
        "e.g. 0.05 for 5%% (default: follows the cloth)",
    )
    group.add_argument(
        "--all-springs",
        action="store_true",
        help="draw every spring however dense (default: where springs would be under 3 "
        "pixels apart, those of every k-th row and column, which avoids moire)",
    )


def _warn(command: str, options: ViewOptions, cfg: Config) -> None:
    """Warnings that do not stop the run: too many threads, an unstable configuration."""
    for text in (machine.threads_warning(options.threads), stability.stability_warning(cfg)):
        if text:
            print(f"softbody {command}: warning: {text}", file=sys.stderr)


def run_view(args: argparse.Namespace) -> int:
    from .app import view

    try:
        options = options_from_args(args, scenario=args.scene)
        cfg = config_from_args(args)
        _warn("view", options, cfg)
        result = view(
            cfg, options, output_dir=args.output_dir, benchmark_frames=args.benchmark_frames
        )
    except (SoftbodyError, OSError) as exc:
        return _fail("view", exc)
    if result is not None:
        print(result.summary())
    return 0


def run_record(args: argparse.Namespace) -> int:
    from .app import record, record_replay

    try:
        check_video_path(args.out)
        options = options_from_args(args, scenario=default_scenario(args.scene, args.scenario))
        if args.replay is not None:
            result = record_replay(args.replay, args.out, options)
        else:
            cfg = config_from_args(args)
            _warn("record", options, cfg)
            result = record(cfg, args.out, options)
    except (SoftbodyError, OSError) as exc:
        return _fail("record", exc)
    print(result.summary())
    return 0


def run_trace(args: argparse.Namespace) -> int:
    from .trace import capture

    try:
        options = options_from_args(args, scenario=default_scenario(args.scene, args.scenario))
        cfg = config_from_args(args)
        _warn("trace", options, cfg)
        result = capture(cfg, args.out, options)
    except (SoftbodyError, OSError) as exc:
        return _fail("trace", exc)
    print(result.summary())
    return 0


def _fail(command: str, exc: Exception) -> int:
    """Print the error; 2 for a bad option value, 1 for a run that failed."""
    print(f"softbody {command}: error: {exc}", file=sys.stderr)
    return 2 if isinstance(exc, (ConfigError, RecordingError)) else 1


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not >= 1")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="softbody", description="softbody viewer commands")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the command's usage, not the top level's
        sub.choices[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
