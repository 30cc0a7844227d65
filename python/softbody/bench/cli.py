"""``softbody bench ...``: the sweeps, the criterion import and the figures, which
``register`` adds to the package CLI (softbody.cli: its errors and exit status)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import Config, steps_per_pass_options
from ..errors import ConfigError
from . import gpu, measure, sweeps
from .criterion import CRITERION_DIR, criterion_document
from .plot import FIGURES_DIR, plot_all
from .report import update_document
from .results import RESULTS_DIR, load_all, write

EPILOG = """\
examples:
  softbody bench cpu                                # 64^2..4096^2 x threads 1, cores, 2x, 4x
  softbody bench cpu --sizes 64..1024 --threads 1,16,32,64 --steps-per-pass all
  softbody bench gpu                                # every CUDA variant, 64^2..8192^2
  softbody bench graphics --substeps 1,10
  softbody bench baseline
  softbody bench ensemble --threads 2               # 256 x 32^2, 64 x 128^2 vs a loop
  softbody bench terms                              # shear, bend, tearing, wind, obstacles
  softbody bench plot --doc docs/performance.md     # every figure and table from benches/results

exit status: 0 done, 1 failed (or nothing measured), 2 bad usage
"""
_HELP = {"epilog": EPILOG, "formatter_class": argparse.RawDescriptionHelpFormatter}


def _usage(parse):
    """An argparse type from a parser raising ConfigError: bad values are usage errors (2)."""

    def check(text: str):
        try:
            return parse(text)
        except (ConfigError, ValueError) as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return check


@_usage
def _setting(pair: str) -> tuple[str, object]:
    """``name=value`` of a Config field (value as JSON, else text), checked alone."""
    name, sep, text = pair.partition("=")
    if not sep or name not in Config.field_names():
        raise ConfigError("--set", pair, f"NAME=VALUE, NAME in {', '.join(Config.field_names())}")
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        value = text
    Config(**{name: value})
    return name, value


@_usage
def _cpu_depths(text: str) -> list[int | None]:
    """``all``, or ``default`` and integers among the CPU engine's options."""
    allowed = steps_per_pass_options("cpu")
    if text == "all":
        return list(allowed)
    asked = [None if s.strip() == "default" else int(s) for s in text.split(",")]
    if not set(asked) <= {None, *allowed}:
        raise ConfigError("--steps-per-pass", text, f"'all' or 'default' and some of {allowed}")
    return asked


def _words(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


_ints = _usage(lambda text: [int(s) for s in _words(text)])
_sizes = _usage(sweeps.parse_sizes)
_threads = _usage(lambda text: sweeps.parse_threads(text, 1) and text)  # "Nx" waits for --cores


def cmd_sweep(args) -> int:
    """Run ``args.sweep`` with its options (each a keyword of the sweep's); save it."""
    opts = {n: getattr(args, n) for n in args.own}
    doc = args.sweep(config=Config(**dict(opts.pop("set"))), **opts)
    doc["parameters"]["argv"] = sys.argv[1:]
    json_path, csv_path = write(doc, args.out)
    print(f"{doc['kind']} on {doc['label']}:")
    for r in doc["records"]:
        what = f"{r['backend']} {r['rows']}x{r['cols']} threads={r['threads']}"
        what += f" K={r['steps_per_pass']} {r.get('mode', '')} {r.get('substeps', '')}"
        what += r.get("terms", "")
        print(f"  {what:<52} {r['point_steps_per_s'] / 1e6:>12,.1f} M point-steps/s")
    for c in doc.get("calls", []):
        calls = ", ".join(f"{x:.2f}" for x in c["us_per_step"])
        print(f"  {c['backend']} {c['rows']}x{c['cols']} calls of step(n): {calls} us/step")
    for q in doc.get("ratios", []):
        print(f"  {q['members']} x {q['rows']}^2, n={q['steps']}: ensemble/loop {q['ratio']:.2f}x")
    for s in doc["skipped"]:
        print(f"skipped {s['what']}: {s['reason']}", file=sys.stderr)
    print(f"wrote {json_path} and {csv_path}")
    return 0 if doc["records"] else 1


def cmd_criterion(args) -> int:
    doc = criterion_document(args.dir, label=args.label)
    print(f"wrote {write(doc, args.out)[0]} ({len(doc['records'])} criterion benchmarks)")
    return 0


def cmd_plot(args) -> int:
    docs = load_all(args.results)
    if not docs:
        print(f"softbody bench plot: no results in {args.results}", file=sys.stderr)
        return 1
    for path in plot_all(docs, args.out):
        print(f"wrote {path}")
    if args.doc is not None:
        print(f"filled {', '.join(update_document(docs, args.doc)) or 'no'} blocks of {args.doc}")
    return 0


def _sweep(sub, name: str, text: str, sweep, sizes, unit: str = "steps"):
    """A sweep's parser with the options every sweep shares; returns its add_argument.
    Every option reaches ``sweep`` as the keyword its ``dest`` names."""
    p = sub.add_parser(name, help=text, **_HELP)
    own: list[str] = []
    p.set_defaults(func=cmd_sweep, sweep=sweep, own=own)

    def add(*flags, **kw) -> None:
        own.append(p.add_argument(*flags, **kw).dest)

    listed = ",".join(str(r) if r == c else f"{r}x{c}" for r, c in sizes)
    add("--sizes", type=_sizes, default=list(sizes), help=f"N, RxC or lo..hi (default {listed})")
    add(f"--{unit}", type=int, dest="units", help=f"{unit} per timed repeat (default: calibrated)")
    add("--repeats", type=int, default=measure.REPEATS, help="timed repeats (default 5)")
    add("--min-repeat-s", type=float, default=measure.MIN_REPEAT_S, help="shortest repeat, s")
    add("--warmup-s", type=float, default=measure.WARMUP_S, help="untimed warm-up per point, s")
    add("--set", type=_setting, action="append", default=[], metavar="FIELD=VALUE", help="Config")
    add("--label", help="machine name in file names (default: CPU model, cores, GPU)")
    add("--quiet", action="store_false", dest="progress", help="no progress bar")
    p.add_argument("--out", type=Path, default=RESULTS_DIR, help="results folder (%(default)s)")
    return add


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``bench`` and its sub-commands to the package CLI's subparsers."""
    text = "Benchmark sweeps (results as JSON + CSV) and the figures made from them."
    bench = subparsers.add_parser("bench", help="sweeps and figures", description=text, **_HELP)
    sub = bench.add_subparsers(dest="bench_command", metavar="SWEEP", required=True)
    no_copy = {"action": "store_false", "dest": "bandwidth", "help": "skip the copy bandwidth"}

    a = _sweep(sub, "cpu", "the CPU engine: sizes x threads", sweeps.cpu_sweep, sweeps.CPU_SIZES)
    a("--threads", type=_threads, default="1,1x,2x,4x", help="N, 'cores' or Nx: N per core")
    a("--cores", type=int, help="what 1x means (default: the CPUs this process may use)")
    depths = f"'all', or 'default' and some of {steps_per_pass_options('cpu')}"
    a("--steps-per-pass", type=_cpu_depths, default=[None], help=f"{depths} (default: default)")
    a("--no-bandwidth", **no_copy)

    a = _sweep(sub, "gpu", "every CUDA variant at every size", gpu.gpu_sweep, gpu.GPU_SIZES)
    a("--backends", type=_words, default=list(gpu.GPU_BACKENDS), help="default: cuda,cuda-fast")
    a("--no-bandwidth", **no_copy)
    a("--no-calls", action="store_false", dest="calls", help="skip the small-grid call pattern")

    sizes = sweeps.GRAPHICS_SIZES
    a = _sweep(sub, "graphics", "frames drawn and not", sweeps.graphics_sweep, sizes, "frames")
    a("--backends", type=_words, help="default: cpu,cuda where available")
    a("--substeps", type=_ints, default=list(sweeps.SUBSTEPS), help="steps per frame")
    a("--modes", type=_words, default=list(sweeps.GRAPHICS_MODES), help="physics,readback,draw")
    a("--threads", type=int, help="CPU threads (default: one per core)")
    a("--viewport", type=_ints, default=[800, 800], help="W,H of the offscreen frame")

    text = "the cost of each term beyond the specification"
    a = _sweep(sub, "terms", text, sweeps.terms_sweep, sweeps.TERMS_SIZES)
    a("--backends", type=_words, help="default: cpu,cuda where available")
    terms = ",".join(sweeps.TERMS)
    a("--terms", type=_usage(sweeps.parse_terms), default=list(sweeps.TERMS), help=terms)
    a("--threads", type=int, help="CPU threads (default: one per core)")

    text = "softbody.Ensemble against a loop of Simulation.step; sizes are BxN: B cloths of N^2"
    a = _sweep(sub, "ensemble", text, sweeps.ensemble_sweep, sweeps.ENSEMBLE_SIZES)
    a("--threads", type=int, default=2, help="threads of both (default 2)")
    a("--backend", default="cpu", help="cpu (against the loop), cuda or cuda-fast")

    _sweep(sub, "baseline", "the plain NumPy step", sweeps.baseline_sweep, sweeps.CPU_SIZES)

    a = sub.add_parser("criterion", help="import cargo bench (criterion) results").add_argument
    a("--dir", type=Path, default=CRITERION_DIR, help="default: %(default)s")
    a("--label", help="machine name (default: this machine's)")
    a("--out", type=Path, default=RESULTS_DIR, help="default: %(default)s")
    sub.choices["criterion"].set_defaults(func=cmd_criterion)

    a = sub.add_parser("plot", help="figures (and the report's tables) from results").add_argument
    a("results", nargs="*", type=Path, default=[RESULTS_DIR], help="files or folders of results")
    a("--out", type=Path, default=FIGURES_DIR, help="figure folder (default: %(default)s)")
    a("--doc", type=Path, help="also fill the marked blocks of this Markdown file")
    sub.choices["plot"].set_defaults(func=cmd_plot)
    return bench
