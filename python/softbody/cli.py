"""The `softbody` command: info, a headless demo, and the commands of the viewer, the
harness and parameter studies.

One exit status rule for every command (stated in ``softbody --help``): 0 done,
1 failed (the message says why), 2 bad usage (an unknown command or option, or an option
value softbody rejects: a ConfigError), 130 interrupted by Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
import time

import numpy as np

EXIT_DONE, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_RULE = (
    "exit status: 0 done; 1 failed (the message says why); 2 bad usage (unknown command "
    "or option, or an option value out of range); 130 interrupted (Ctrl-C)"
)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the command's own usage, not the top level's (argparse exits with 2)
        _command_parser(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}")
    if not hasattr(args, "func"):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from .errors import ConfigError, SoftbodyError

    try:
        return int(args.func(args) or EXIT_DONE)
    except ConfigError as exc:
        print(f"softbody: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (SoftbodyError, OSError) as exc:
        print(f"softbody: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("softbody: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def build_parser() -> argparse.ArgumentParser:
    from .machine import THREADS_PER_CORE_WARNING

    parser = argparse.ArgumentParser(
        prog="softbody",
        description="2D mass-spring cloth simulation (Rust CPU and CUDA GPU).",
        epilog=EXIT_RULE,
    )
    sub = parser.add_subparsers(metavar="COMMAND", dest="command")
    info = sub.add_parser(
        "info",
        help="backends, cores and versions",
        description="Print the versions of softbody, Python and NumPy, the CPU, the native "
        "engine's vector instructions, and the backends that run here (and why CUDA "
        "does not, where it does not).",
        epilog=EXIT_RULE,
    )
    info.set_defaults(func=cmd_info)
    demo = sub.add_parser(
        "demo",
        help="run a hanging cloth headless and report what it did",
        description="Run a cloth hanging from its top corners with no window and print, "
        "ten times over the run, its lowest point, its sag below the pins and its fastest "
        "point's speed, then the engine's speed. `softbody view` shows it.",
        epilog=EXIT_RULE,
    )
    demo.add_argument("--rows", type=int, default=32, help="points down the cloth (default 32)")
    demo.add_argument("--cols", type=int, default=32, help="points across (default 32)")
    demo.add_argument(
        "--seconds",
        type=_simulated_seconds,
        default=30.0,
        help="simulated seconds to run (> 0, default 30)",
    )
    demo.add_argument("--backend", default="cpu", help="engine: cpu, cuda, cuda-fast (default cpu)")
    demo.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU worker threads (default: one per core; a warning beyond "
        f"{THREADS_PER_CORE_WARNING} per core)",
    )
    demo.set_defaults(func=cmd_demo)
    # The viewer, the harness and studies add their own commands; they import
    # Qt/matplotlib/pandas lazily.
    for module in (
        "softbody.viewer.cli",
        "softbody.bench.cli",
        "softbody.study.cli",
        "softbody.notebook.cli",
    ):
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:  # a part that is not installed leaves the rest working
            print(f"softbody: {module} unavailable: {exc}", file=sys.stderr)
            continue
        mod.register(sub)
    return parser


def _command_parser(parser: argparse.ArgumentParser, args) -> argparse.ArgumentParser:
    """The parser of the (sub)command that was given, the deepest one: `bench cpu`'s."""
    while True:
        actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        name = getattr(args, actions[0].dest, None) if actions else None
        if name not in (actions[0].choices if actions else {}):
            return parser
        parser = actions[0].choices[name]


def _simulated_seconds(text: str) -> float:
    """A finite, positive number of seconds (argparse reports anything else as usage)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < value <= 1e9:
        raise argparse.ArgumentTypeError(f"{text} is not in (0, 1e9] seconds")
    return value


def cmd_info(args: argparse.Namespace) -> int:
    from . import __version__, available_backends
    from .backends import cuda
    from .machine import cpu_model

    print(f"softbody {__version__}")
    print(f"python   {platform.python_version()} ({sys.executable})")
    print(f"numpy    {np.__version__}")
    print(f"platform {platform.platform()}")
    print(f"cpu      {cpu_model()}, {os.cpu_count()} logical cores")
    try:
        from . import _core

        print(f"engine   Rust {_core.__version__}, vector instructions: {_core.simd_level()}")
    except ImportError as exc:
        print(f"engine   not loaded: {exc}")
    print(f"backends {', '.join(available_backends()) or 'none'}")
    reason = cuda.unavailable_reason()
    if reason is not None:
        print(f"cuda     unavailable: {reason}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from . import Config, Simulation
    from .machine import threads_warning

    cfg = Config(rows=args.rows, cols=args.cols)
    warning = threads_warning(args.threads)
    if warning:
        print(f"softbody demo: warning: {warning}", file=sys.stderr)
    sim = Simulation(cfg, backend=args.backend, threads=args.threads)
    steps = max(1, int(round(args.seconds / cfg.dt)))
    print(
        f"Hanging cloth {cfg.rows}x{cfg.cols}, pinned at its top corners, on {sim.backend} "
        f"({sim.threads} threads), dt = {cfg.dt} s: {steps} steps = {args.seconds:g} s simulated"
    )
    top = float(sim.positions[..., 1].max())
    start = time.perf_counter()
    blocks = min(10, steps)
    for b in range(blocks):
        sim.step((b + 1) * steps // blocks - b * steps // blocks)
        pos, vel = sim.positions, sim.velocities
        speed = float(np.sqrt((vel.astype(np.float64) ** 2).sum(-1)).max())
        print(
            f"  t = {sim.time:6.2f} s   lowest point y = {pos[..., 1].min():8.3f} m   "
            f"sag below the pins = {top - pos[..., 1].min():7.3f} m   fastest point {speed:7.3f} m/s"
        )
    wall = time.perf_counter() - start
    rate = cfg.points * sim.step_count / wall
    print(f"{sim.step_count} steps in {wall:.2f} s wall: {rate / 1e6:.1f} M point-steps/s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
