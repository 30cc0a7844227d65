"""The `view`, `record` and `trace` subcommands: ``register(subparsers)`` adds them.

Every Config field becomes an option (``--spring-coeff 12``), derived from the
dataclass so nothing is listed twice. ``python -m softbody.viewer.cli view ...`` runs
them without the main CLI.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from .. import PIN_MODES, Config, SoftbodyError
from .controller import (
    DEFAULT_SUBSTEPS,
    GRAB_STABLE_FRACTION,
    GRAB_STIFFNESS_PER_SPRING,
    WIND_PER_WEIGHT,
)
from .recorder import RecordingError, check_video_path, parse_size
from .scenario import SCENARIOS

DEFAULT_WINDOW_SIZE = "1024x800"
DEFAULT_VIDEO_SIZE = "960x720"
DEFAULT_VIDEO_FPS = 30.0
DEFAULT_VIDEO_SECONDS = 10.0


def register(subparsers) -> None:
    """Add `view`, `record` and `trace` to an argparse subparsers object (each sets
    ``func``, which takes the parsed args and returns an exit code)."""
    view = subparsers.add_parser(
        "view",
        help="open the interactive OpenGL viewer",
        description="Open a window drawing every spring; H in the window lists the keys.",
    )
    add_config_options(view)
    _add_run_options(view, substeps_default=DEFAULT_SUBSTEPS)
    view.add_argument(
        "--size",
        default=DEFAULT_WINDOW_SIZE,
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
        "--benchmark-frames",
        type=_positive_int,
        default=None,
        metavar="N",
        help="draw N frames as fast as possible, print the frame rate, exit",
    )
    view.set_defaults(func=run_view)

    record = subparsers.add_parser(
        "record",
        help="render a run to a video file (MP4 or GIF) offscreen",
        description="Render a run offscreen (a display or Xvfb is still needed for OpenGL) "
        "to MP4 or GIF, chosen by the extension, with the readout burnt in. "
        "Record once per backend to show both implementations.",
    )
    add_config_options(record)
    _add_run_options(record, substeps_default=None)
    record.add_argument(
        "--out", required=True, type=Path, metavar="FILE", help="output video, .mp4 or .gif"
    )
    _add_scene_options(record)
    record.add_argument(
        "--size",
        default=DEFAULT_VIDEO_SIZE,
        metavar="WxH",
        help=f"frame size in pixels, even numbers (default {DEFAULT_VIDEO_SIZE})",
    )
    record.add_argument(
        "--replay",
        type=Path,
        default=None,
        metavar="TRACE",
        help="draw the frames of a trace from `softbody trace` (e.g. captured on a GPU "
        "machine without a display) instead of running a simulation; the simulation "
        "options are then the trace's",
    )
    record.set_defaults(func=run_record)

    trace = subparsers.add_parser(
        "trace",
        help="run the recording's scene without Qt and save every frame (.npz)",
        description="Run the scene `record` would film, with no Qt, display or OpenGL "
        "(a GPU machine will do), timing the physics alone, and save every frame's "
        "state; `softbody record --replay TRACE.npz --out FILE.mp4` films it later.",
    )
    add_config_options(trace)
    _add_run_options(trace, substeps_default=None)
    trace.add_argument(
        "--out", required=True, type=Path, metavar="TRACE", help="output trace, .npz"
    )
    _add_scene_options(trace)
    trace.set_defaults(func=run_trace)


def _add_scene_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seconds",
        type=_positive_float,
        default=DEFAULT_VIDEO_SECONDS,
        help=f"video length in seconds (default {DEFAULT_VIDEO_SECONDS:g})",
    )
    parser.add_argument(
        "--fps",
        type=_positive_float,
        default=DEFAULT_VIDEO_FPS,
        help=f"video frames per second (default {DEFAULT_VIDEO_FPS:g})",
    )
    parser.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default="demo",
        help="demo: hang, pull a corner, release, wind; hang: no interaction (default demo)",
    )


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """One option per Config field; unset options keep Config's defaults."""
    group = parser.add_argument_group("simulation parameters (softbody.Config)")
    for field in dataclasses.fields(Config):
        default = field.default
        flag = "--" + field.name.replace("_", "-")
        note = field.metadata.get("help", "") if field.metadata else ""
        shown = "spacing" if field.name == "rest_length" and default is None else repr(default)
        text = f"{note + '; ' if note else ''}default {shown}"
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


def config_from_args(args: argparse.Namespace) -> Config:
    given = {name: getattr(args, name) for name in Config.field_names() if hasattr(args, name)}
    return Config(**given)


def _add_run_options(parser: argparse.ArgumentParser, substeps_default: int | None) -> None:
    group = parser.add_argument_group("running")
    group.add_argument(
        "--backend",
        default="cpu",
        help="engine to start on (default cpu; `softbody info` lists those that run "
        "here); B switches live in the viewer",
    )
    group.add_argument(
        "--threads",
        type=_positive_int,
        default=None,
        help="CPU worker threads (default: one per core)",
    )
    if substeps_default is None:
        sub_help = "physics steps per video frame (default: as many as make the video real time)"
    else:
        sub_help = f"physics steps per drawn frame (default {substeps_default}; +/- change it)"
    group.add_argument("--substeps", type=_positive_int, default=substeps_default, help=sub_help)
    group.add_argument(
        "--grab-stiffness",
        type=_nonnegative_float,
        default=None,
        metavar="K",
        help="k_grab of the mouse spring F = k_grab (cursor - point), N/m "
        f"(default {GRAB_STIFFNESS_PER_SPRING:g} x spring_coeff, at most "
        f"{GRAB_STABLE_FRACTION:g} x mass / dt^2 for stability)",
    )
    group.add_argument(
        "--wind",
        type=_nonnegative_float,
        default=None,
        metavar="N",
        help="random external force the W key switches on, N (default: "
        f"external_magnitude if set, else {WIND_PER_WEIGHT:g} x mass x gravity)",
    )


def run_view(args: argparse.Namespace) -> int:
    from .app import view

    try:
        size = parse_size(args.size)
        cfg = config_from_args(args)
        result = view(
            cfg,
            backend=args.backend,
            threads=args.threads,
            substeps=args.substeps,
            grab_stiffness=args.grab_stiffness,
            wind=args.wind,
            size=size,
            output_dir=args.output_dir,
            benchmark_frames=args.benchmark_frames,
        )
    except (SoftbodyError, RecordingError, ValueError) as exc:
        return _fail("view", exc)
    if result is not None:
        print(result.summary())
    return 0


def run_record(args: argparse.Namespace) -> int:
    from .app import record, record_replay

    try:
        check_video_path(args.out)
        size = parse_size(args.size)
        if args.replay is not None:
            result = record_replay(args.replay, args.out, size=size)
        else:
            result = record(
                config_from_args(args),
                args.out,
                seconds=args.seconds,
                fps=args.fps,
                size=size,
                backend=args.backend,
                threads=args.threads,
                substeps=args.substeps,
                grab_stiffness=args.grab_stiffness,
                wind=args.wind,
                scenario=args.scenario,
            )
    except (SoftbodyError, RecordingError, ValueError, OSError) as exc:
        return _fail("record", exc)
    print(result.summary())
    return 0


def run_trace(args: argparse.Namespace) -> int:
    from .trace import capture

    try:
        result = capture(
            config_from_args(args),
            args.out,
            seconds=args.seconds,
            fps=args.fps,
            backend=args.backend,
            threads=args.threads,
            substeps=args.substeps,
            grab_stiffness=args.grab_stiffness,
            wind=args.wind,
            scenario=args.scenario,
        )
    except (SoftbodyError, ValueError, OSError) as exc:
        return _fail("trace", exc)
    print(result.summary())
    return 0


def _fail(command: str, exc: Exception) -> int:
    print(f"softbody {command}: error: {exc}", file=sys.stderr)
    return 2


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not >= 1")
    return value


def _positive_float(text: str) -> float:
    value = _float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not > 0")
    return value


def _nonnegative_float(text: str) -> float:
    value = _float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not >= 0")
    return value


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="softbody", description="softbody viewer commands")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
