"""``softbody sweep ...``: a parameter study from the command line, which ``register``
adds to the package CLI (softbody.cli: its errors and exit status). pandas is imported
only when the command runs, so the rest of the CLI works without the study extra."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ..config import Config
from ..errors import ConfigError

EPILOG = """\
values: V1,V2,... (JSON, or words: pin=top,corners; wind_velocity=[1,0],[2,0])
        or lin:START:STOP:N  or  log:START:STOP:N (N values, both ends in)
examples:
  softbody sweep --vary dt=0.005,0.01,0.02 --vary spring_coeff=log:1:1000:7 --out map.parquet
  softbody sweep --set rows=16 --set cols=16 --vary seed=0,1,2,3 --steps 2000 --out s.csv
  softbody sweep ... --scheduler tcp://scheduler-host:8786   # each chunk a task on a Dask cluster

Finished chunks are kept in OUT.chunks/ (or --store): running the same command again
after an interruption runs only the chunks that are missing."""


def _values(text: str) -> list[object]:
    """The values of one --vary axis: JSON items (so ``[1,0],[2,0]`` is two pairs),
    else plain words split at commas, or a lin:/log: range."""
    kind, _, rest = text.partition(":")
    if kind in ("lin", "log") and rest:
        start, stop, n = rest.split(":")
        space = np.linspace if kind == "lin" else np.geomspace
        return [float(v) for v in space(float(start), float(stop), int(n))]
    try:
        return list(json.loads(f"[{text}]"))
    except json.JSONDecodeError:
        return [_value(s) for s in text.split(",")]


def _value(text: str) -> object:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _field(pair: str, parse) -> tuple[str, object]:
    name, sep, text = pair.partition("=")
    if not sep or name not in Config.field_names():
        raise argparse.ArgumentTypeError(
            f"{pair!r}: expected FIELD=VALUE, FIELD in {', '.join(Config.field_names())}"
        )
    try:
        return name, parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{pair!r}: {exc}") from None


def cmd_sweep(args: argparse.Namespace) -> int:
    from . import files
    from .runner import sweep

    if not args.vary:
        raise ConfigError("--vary", None, "at least one FIELD=VALUES")
    if args.out.suffix not in (".parquet", ".csv"):
        raise ConfigError("--out", str(args.out), "a path ending in .parquet or .csv")
    base = Config(**dict(args.set))
    store = None if args.no_store else (args.store or Path(f"{args.out}.chunks"))
    start = time.perf_counter()
    table = sweep(
        dict(args.vary),
        base,
        steps=args.steps,
        every=args.every,
        records=args.records,
        chunk_size=args.chunk_size,
        store=store,
        client=args.scheduler,
        threads=args.threads,
        progress=not args.quiet,
        backend=args.backend,
    )
    wall = time.perf_counter() - start
    files.save(table, args.out)
    diverged = int(table["diverged_step"].notna().sum()) if "diverged_step" in table else 0
    print(f"{len(table)} members ({diverged} diverged) in {wall:.2f} s: wrote {args.out}")
    return 0


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``sweep`` to the package CLI's subparsers."""
    p = subparsers.add_parser(
        "sweep",
        help="a parameter study: a grid of Config values, one table row per member",
        description="Run every combination of the --vary values on a base Config and write "
        "one row per member: the values, sag, largest strain, divergence step, "
        "kinetic energy every --every steps (docs/studies.md).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="FIELD=VALUES",
        type=lambda s: _field(s, _values),
        help="an axis of the grid (repeat: their Cartesian product)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        type=lambda s: _field(s, _value),
        help="a field of the base Config",
    )
    p.add_argument("--steps", type=int, default=1000, help="steps per member (%(default)s)")
    p.add_argument("--every", type=int, help="kinetic energy every N steps (default: at the end)")
    p.add_argument("--records", type=lambda s: s.split(","), help="comma-separated (default all)")
    p.add_argument("--chunk-size", type=int, default=16, help="members per ensemble (16)")
    p.add_argument("--out", type=Path, required=True, help="the table: .parquet or .csv")
    p.add_argument("--store", type=Path, help="finished chunks (default: OUT.chunks)")
    p.add_argument("--no-store", action="store_true", help="keep no chunks: no resume")
    p.add_argument("--scheduler", help="a Dask scheduler address (default: run here)")
    p.add_argument("--threads", type=int, help="engine threads per ensemble")
    p.add_argument("--backend", default="cpu", help="cpu (default), cuda or cuda-fast")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    return p
