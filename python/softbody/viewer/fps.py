"""Measure the viewer's frame rate: ``python -m softbody.viewer.fps``.

Opens the real window (so run it under a display or ``xvfb-run``), lets it warm up,
then times N drawn frames of a rows x cols cloth with `substeps` physics steps per
frame and prints frames per second with a per-frame breakdown. Not a test: a
measurement whose number depends on the machine, which it prints beside it.
"""

from __future__ import annotations

import argparse
import sys

from .. import Config, SoftbodyError
from ..machine import cpu_model
from .app import WARMUP_FRAMES, view


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m softbody.viewer.fps", description=__doc__)
    p.add_argument("--rows", type=int, default=128)
    p.add_argument("--cols", type=int, default=128)
    p.add_argument("--substeps", type=int, default=10)
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--warmup", type=int, default=WARMUP_FRAMES)
    p.add_argument("--backend", default="cpu")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--size", default="1024x800", help="window size WxH")
    p.add_argument("--plain", action="store_true", help="plain spring colour, not by strain")
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    try:
        result = view(
            Config(rows=args.rows, cols=args.cols),
            backend=args.backend,
            threads=args.threads,
            substeps=args.substeps,
            size=(w, h),
            benchmark_frames=args.frames,
            warmup_frames=args.warmup,
            colour_by_strain=not args.plain,
        )
    except SoftbodyError as exc:
        print(f"fps: error: {exc}", file=sys.stderr)
        return 2
    import os

    colour = "plain" if args.plain else "strain"
    print(f"{args.rows}x{args.cols} cloth, window {w}x{h}, {colour} colour: {result.summary()}")
    print(f"CPU: {cpu_model()} ({os.cpu_count()} logical CPUs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
