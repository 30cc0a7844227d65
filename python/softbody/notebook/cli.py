"""The `export-html` subcommand: ``register(subparsers)`` adds it."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    export = subparsers.add_parser(
        "export-html",
        help="write a trace (.npz) as one self-contained HTML page that plays it",
        description="Re-run a trace recorded by `softbody trace` on the CPU engine (each "
        "frame checked against the trace) and write a page that plays it with a time "
        "slider, play/pause and speed; it needs no network or server to open.",
    )
    export.add_argument("trace", type=Path, help="a trace written by `softbody trace`")
    export.add_argument("--out", required=True, type=Path, metavar="PAGE", help="output, .html")
    export.add_argument(
        "--max-side",
        type=int,
        default=None,
        metavar="N",
        help="draw a grid with more rows or columns than N every k-th point (default 128)",
    )
    export.add_argument("--threads", type=int, default=None, help="CPU engine threads")
    export.set_defaults(func=run_export)


def run_export(args: argparse.Namespace) -> int:
    from .replay import DEFAULT_MAX_SIDE, export_html

    side = DEFAULT_MAX_SIDE if args.max_side is None else args.max_side
    page = export_html(args.trace, args.out, max_side=side, threads=args.threads)
    print(page.summary())
    return 0
