"""``softbody bench ...``: the sweeps, the criterion import and the figures.

``register(subparsers)`` adds the ``bench`` command to the package CLI; every leaf
command sets ``func`` (``args.func(args)`` returns the exit status). ``main`` runs
the same commands standalone: ``python -m softbody.bench cpu --sizes 64..1024``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import Config
from ..errors import BackendUnavailableError, ConfigError

EXAMPLES = """\
examples:
  softbody bench cpu                                # 64^2..4096^2 x threads 1, cores, 2x, 4x
  softbody bench cpu --sizes 64..1024 --threads 1,16,32,64
  softbody bench gpu --sizes 64..16384
  softbody bench graphics --substeps 1,10
  softbody bench baseline
  softbody bench plot --doc docs/performance.md     # every figure and table from benches/results
"""


def _config(pairs: list[str]) -> Config:
    """Config with ``--set name=value`` overrides (values parsed as JSON, else text)."""
    changes: dict[str, object] = {}
    names = Config.field_names()
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or name not in names:
            raise ConfigError("--set", pair, f"name=value with name one of {', '.join(names)}")
        try:
            changes[name] = json.loads(text)
        except json.JSONDecodeError:
            changes[name] = text
    return Config(**changes)


def _timing_args(p: argparse.ArgumentParser, unit: str = "steps") -> None:
    from . import measure

    g = p.add_argument_group("timing")
    g.add_argument(
        f"--{unit}",
        type=int,
        default=None,
        dest="units",
        help=f"{unit} per timed repeat (default: enough for --min-repeat-s)",
    )
    g.add_argument("--repeats", type=int, default=measure.REPEATS, help="timed repeats per point")
    g.add_argument(
        "--min-repeat-s",
        type=float,
        default=measure.MIN_REPEAT_S,
        help="shortest repeat when choosing its length (s)",
    )
    g.add_argument(
        "--warmup-s", type=float, default=measure.WARMUP_S, help="untimed warm-up per point (s)"
    )


def _output_args(p: argparse.ArgumentParser) -> None:
    from .results import RESULTS_DIR

    g = p.add_argument_group("output")
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="Config field for every point, e.g. --set external_magnitude=0.01 (repeatable)",
    )
    g.add_argument(
        "--label", help="machine name in file names (default: from the CPU model, cores, GPU)"
    )
    g.add_argument(
        "--out",
        type=Path,
        default=RESULTS_DIR,
        help="results folder (default: %(default)s)",
    )
    g.add_argument("--quiet", action="store_true", help="no progress bar")


def _sizes(text: str):
    from .sweeps import parse_sizes

    try:
        return parse_sizes(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _ints(text: str) -> list[int]:
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of integers"
        ) from None


def _words(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def _size_text(sizes) -> str:
    return ",".join(f"{r}x{c}" for r, c in sizes)


def _common(args) -> dict:
    return {
        "config": _config(args.set),
        "repeats": args.repeats,
        "min_repeat_s": args.min_repeat_s,
        "warmup_s": args.warmup_s,
        "label": args.label,
        "progress": not args.quiet,
    }


def _save(doc: dict, args) -> int:
    from .results import write

    doc["parameters"]["argv"] = sys.argv[1:]
    json_path, csv_path = write(doc, args.out)
    print(_summary(doc))
    for skip in doc["skipped"]:
        print(f"skipped {skip['what']}: {skip['reason']}", file=sys.stderr)
    print(f"wrote {json_path} and {csv_path}")
    return 0 if doc["records"] else 1


def _summary(doc: dict) -> str:
    lines = [f"{doc['kind']} on {doc['label']}:"]
    for bw in ("host_copy", "device_copy"):
        value = (doc.get("bandwidth", {}).get(bw) or {}).get("gbps")
        if value:
            lines.append(f"  {bw.replace('_', ' ')} bandwidth {value:,.1f} GB/s")
    for r in doc["records"]:
        what = f"{r['backend']:>5} {r['rows']:>6}x{r['cols']:<6} threads={r.get('threads')}"
        if "mode" in r:
            what += f" {r['mode']:>8} x{r['substeps']:<3} {r['fps']:>10,.1f} frames/s"
        lines.append(
            f"  {what} {r['step_s'] * 1e3:>10.4f} ms/step "
            f"{r['point_steps_per_s'] / 1e6:>10,.1f} Mpt-steps/s "
            f"[{r['point_steps_per_s_min'] / 1e6:,.1f}..{r['point_steps_per_s_max'] / 1e6:,.1f}]"
        )
    return "\n".join(lines)


# --- commands ---------------------------------------------------------------------------
def cmd_cpu(args) -> int:
    from . import hardware, sweeps

    cores = args.cores or hardware.available_cores()
    threads = sweeps.parse_threads(args.threads, cores)
    doc = sweeps.cpu_sweep(
        args.sizes,
        threads,
        steps=args.units,
        bandwidth=not args.no_bandwidth,
        cores=cores,
        **_common(args),
    )
    return _save(doc, args)


def cmd_gpu(args) -> int:
    from . import sweeps

    try:
        doc = sweeps.gpu_sweep(
            args.sizes, steps=args.units, bandwidth=not args.no_bandwidth, **_common(args)
        )
    except BackendUnavailableError as exc:
        print(f"softbody bench gpu: skipped, no CUDA backend here: {exc}", file=sys.stderr)
        return 0
    return _save(doc, args)


def cmd_baseline(args) -> int:
    from . import sweeps

    return _save(sweeps.baseline_sweep(args.sizes, steps=args.units, **_common(args)), args)


def cmd_graphics(args) -> int:
    from . import sweeps

    doc = sweeps.graphics_sweep(
        args.sizes,
        backends=args.backends,
        substeps=args.substeps,
        modes=args.modes,
        threads=args.threads,
        frames=args.units,
        width=args.viewport[0],
        height=args.viewport[1],
        **_common(args),
    )
    return _save(doc, args)


def cmd_criterion(args) -> int:
    from .foreign import criterion_document
    from .results import write

    try:
        doc = criterion_document(args.dir, label=args.label)
    except FileNotFoundError as exc:
        print(f"softbody bench criterion: {exc}", file=sys.stderr)
        return 1
    json_path, _ = write(doc, args.out)
    print(f"wrote {json_path} ({len(doc['records'])} criterion benchmarks)")
    return 0


def cmd_plot(args) -> int:
    from .plot import plot_all
    from .report import update_document
    from .results import load_all

    docs = load_all(args.results)
    if not docs:
        print(
            f"softbody bench plot: no results in {', '.join(map(str, args.results))}",
            file=sys.stderr,
        )
        return 1
    for path in plot_all(docs, args.out):
        print(f"wrote {path}")
    if args.doc is not None:
        filled = update_document(docs, args.doc)
        print(f"filled {', '.join(filled) or 'no'} blocks of {args.doc}")
    return 0


# --- parser -----------------------------------------------------------------------------
def register(subparsers) -> argparse.ArgumentParser:
    """Add ``bench`` and its sub-commands to the package CLI's subparsers."""
    from . import sweeps
    from .foreign import CRITERION_DIR
    from .plot import FIGURES_DIR
    from .results import RESULTS_DIR

    bench = subparsers.add_parser(
        "bench",
        help="benchmark sweeps and figures",
        description="Benchmark sweeps (results as JSON + CSV) and the figures made from them.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = bench.add_subparsers(dest="bench_command", metavar="SWEEP", required=True)

    p = sub.add_parser("cpu", help="the CPU engine: grid sizes x thread counts")
    p.add_argument(
        "--sizes",
        type=_sizes,
        default=list(sweeps.DEFAULT_CPU_SIZES),
        help=f"N, RxC or low..high (powers of 2), comma-separated "
        f"(default {_size_text(sweeps.DEFAULT_CPU_SIZES)})",
    )
    p.add_argument(
        "--threads",
        default=",".join(sweeps.DEFAULT_THREADS),
        help="thread counts: integers, 'cores' or Nx (= N x cores) (default %(default)s)",
    )
    p.add_argument(
        "--cores",
        type=int,
        default=None,
        help="what 1x means (default: the CPUs this process may use)",
    )
    p.add_argument("--no-bandwidth", action="store_true", help="skip the memory-copy measurement")
    _timing_args(p)
    _output_args(p)
    p.set_defaults(func=cmd_cpu)

    p = sub.add_parser("gpu", help="the CUDA engine: grid sizes (skipped without a GPU)")
    p.add_argument(
        "--sizes",
        type=_sizes,
        default=list(sweeps.DEFAULT_GPU_SIZES),
        help=f"as for cpu (default {_size_text(sweeps.DEFAULT_GPU_SIZES)})",
    )
    p.add_argument("--no-bandwidth", action="store_true", help="skip the device-copy measurement")
    _timing_args(p)
    _output_args(p)
    p.set_defaults(func=cmd_gpu)

    p = sub.add_parser("graphics", help="every backend with and without drawing each frame")
    p.add_argument(
        "--sizes",
        type=_sizes,
        default=list(sweeps.DEFAULT_GRAPHICS_SIZES),
        help=f"as for cpu (default {_size_text(sweeps.DEFAULT_GRAPHICS_SIZES)})",
    )
    p.add_argument(
        "--backends", type=_words, default=None, help="default: cpu,cuda where available"
    )
    p.add_argument(
        "--substeps",
        type=_ints,
        default=list(sweeps.DEFAULT_SUBSTEPS),
        help="steps per frame, comma-separated (default %(default)s)",
    )
    p.add_argument(
        "--modes",
        type=_words,
        default=list(sweeps.GRAPHICS_MODES),
        help="physics, readback, draw (default: all)",
    )
    p.add_argument("--threads", type=int, default=None, help="CPU threads (default: one per core)")
    p.add_argument("--viewport", type=_ints, default=[800, 800], help="W,H of the offscreen frame")
    _timing_args(p, unit="frames")
    _output_args(p)
    p.set_defaults(func=cmd_graphics)

    p = sub.add_parser("baseline", help="the vectorised float32 NumPy step")
    p.add_argument(
        "--sizes",
        type=_sizes,
        default=list(sweeps.DEFAULT_BASELINE_SIZES),
        help=f"as for cpu (default {_size_text(sweeps.DEFAULT_BASELINE_SIZES)})",
    )
    _timing_args(p)
    _output_args(p)
    p.set_defaults(func=cmd_baseline)

    p = sub.add_parser("criterion", help="import cargo bench (criterion) results into the results")
    p.add_argument("--dir", type=Path, default=CRITERION_DIR, help="default: %(default)s")
    p.add_argument("--label", help="machine name (default: this machine's)")
    p.add_argument("--out", type=Path, default=RESULTS_DIR, help="default: %(default)s")
    p.set_defaults(func=cmd_criterion)

    p = sub.add_parser("plot", help="figures (and the report's tables) from result files")
    p.add_argument(
        "results",
        nargs="*",
        type=Path,
        default=[RESULTS_DIR],
        help="result files or folders (default: %(default)s)",
    )
    p.add_argument(
        "--out", type=Path, default=FIGURES_DIR, help="figure folder (default: %(default)s)"
    )
    p.add_argument(
        "--doc",
        type=Path,
        default=None,
        help="also fill the marked tables of this Markdown file (docs/performance.md)",
    )
    p.set_defaults(func=cmd_plot)
    return bench


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m softbody.bench")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except (ConfigError, ValueError) as exc:
        print(f"softbody bench: {exc}", file=sys.stderr)
        return 2
