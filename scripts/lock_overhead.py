"""The cost of Simulation's lock against threading.RLock, in one run, when nobody waits.

    python scripts/lock_overhead.py benches/results/lock/lock-<label>.json \
        [--python-lock FILE [--python-lock-label NAME]]

Times ``with lock: pass`` and ``Simulation.step(1)`` on 8x8 with each lock put in the
simulation's place: 7 rounds of 20,000 calls, the kinds interleaved per round, summarised
by ``bench.measure.summarise``. ``--python-lock`` adds a file's ``FairLock`` class (e.g.
the pure-Python lock of ef59bac), named NAME in the results.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import threading
import time

import softbody
from softbody import _core
from softbody.bench.measure import summarise
from softbody.machine import cpu_model

CALLS = 20_000
ROUNDS = 7


def per_with(lock) -> float:
    t = time.perf_counter()
    for _ in range(CALLS):
        with lock:
            pass
    return (time.perf_counter() - t) / CALLS * 1e6


def per_step(lock) -> float:
    sim = softbody.Simulation(softbody.Config(rows=8, cols=8))
    sim._lock = lock
    sim.step(100)
    t = time.perf_counter()
    for _ in range(CALLS):
        sim.step(1)
    return (time.perf_counter() - t) / CALLS * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--python-lock", help="a .py file defining FairLock, timed beside")
    ap.add_argument("--python-lock-label", help="its name in the results")
    args = ap.parse_args()
    if args.python_lock_label and not args.python_lock:
        ap.error("--python-lock-label names the lock of --python-lock, which is missing")
    kinds = {"threading.RLock": threading.RLock, "softbody FairLock": _core.FairLock}
    if args.python_lock:
        spec = importlib.util.spec_from_file_location("python_lock", args.python_lock)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        kinds[args.python_lock_label or f"FairLock of {args.python_lock}"] = module.FairLock
    result = {"cpu": cpu_model(), "calls": CALLS, "rounds": ROUNDS, "us_per_call": {}}
    for label, timer in [("with lock: pass", per_with), ("step(1) 8x8", per_step)]:
        times: dict[str, list[float]] = {k: [] for k in kinds}
        for _ in range(ROUNDS):
            for k, make in kinds.items():
                times[k].append(timer(make()))
        stats = {k: summarise(v, unit="us") for k, v in times.items()}
        result["us_per_call"][label] = stats
        for k, st in stats.items():
            print(
                f"{label:16s} {k:40s} {st['median_us']:7.3f} us"
                f" [{st['min_us']:.3f}, {st['max_us']:.3f}]"
            )
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
