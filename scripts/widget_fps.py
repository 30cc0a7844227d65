"""The live widget's frame rate in headless Chromium, in a real JupyterLab: frames drawn
per second over SECONDS, per grid size, the median of REPEATS runs.

Usage: python scripts/widget_fps.py [--renderer R] [--repeats N] [SIDE ...]
(default: auto, 3, 64 128 256; R as softbody.show's renderer: auto, webgl2, webgl, 2d)
Needs what the browser tests need (softbody[notebook], selenium, jupyterlab, Debian's
chromium and chromium-driver). Prints one line per run and a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from browser import chrome  # noqa: E402
from notebook_server import (  # noqa: E402
    jupyter_lab,
    open_notebook,
    run_cell,
    state,
    widget_of,
    write_notebook,
)

SECONDS = 5.0
SETTLE_S = 3.0
REPEATS = 3


def measure(driver, url: str, name: str) -> tuple[float, float, str]:
    """(frames drawn per second, simulated seconds per wall second, "webgl" or "2d")."""
    open_notebook(driver, url, name)
    run_cell(driver, 0)
    el = widget_of(driver)
    time.sleep(SETTLE_S)
    a = state(el)
    time.sleep(SECONDS)
    b = state(el)
    fps = (int(b["frames"]) - int(a["frames"])) / SECONDS
    pace = (float(b["t"]) - float(a["t"])) / (float(b["wall"]) - float(a["wall"]))
    return fps, pace, el.get_attribute("data-mode")


def shut_down_kernels(url: str) -> None:
    for k in json.loads(urllib.request.urlopen(f"{url}/api/kernels").read()):
        req = urllib.request.Request(f"{url}/api/kernels/{k['id']}", method="DELETE")
        urllib.request.urlopen(req).read()


def main(sides: list[int], renderer: str, repeats: int) -> None:
    results: dict[int, list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp, jupyter_lab(Path(tmp)) as url:
        driver = chrome()
        try:
            for side in sides:
                for i in range(repeats):
                    name = f"fps_{side}_{i}.ipynb"
                    write_notebook(
                        Path(tmp) / name,
                        [
                            "import softbody\n"
                            f"sim = softbody.Simulation(softbody.Config(rows={side}, cols={side}))\n"
                            f"w = softbody.show(sim, height=480, renderer={renderer!r})\nw"
                        ],
                    )
                    fps, pace, mode = measure(driver, url, name)
                    load = os.getloadavg()[0]
                    print(
                        f"{side}x{side} run {i + 1}: {fps:.1f} frames/s ({mode}), "
                        f"{pace:.2f}x real time, load average {load:.1f}",
                        flush=True,
                    )
                    results.setdefault(side, []).append((fps, pace))
                    shut_down_kernels(url)
        finally:
            driver.quit()
    print(f"\n| grid | frames/s (median of {repeats}) | runs | real-time factor (median) |")
    print("| --- | --- | --- | --- |")
    for side, runs in results.items():
        fps = [f for f, _ in runs]
        pace = statistics.median(p for _, p in runs)
        shown = ", ".join(f"{f:.1f}" for f in fps)
        print(f"| {side}² | {statistics.median(fps):.1f} | {shown} | {pace:.2f}× |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sides", nargs="*", type=int, default=[64, 128, 256])
    ap.add_argument("--renderer", default="auto", choices=["auto", "webgl2", "webgl", "2d"])
    ap.add_argument("--repeats", type=int, default=REPEATS)
    a = ap.parse_args()
    main(a.sides, a.renderer, a.repeats)
