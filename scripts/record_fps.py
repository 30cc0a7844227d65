"""The live viewer's frame rate and real-time factor while V records, as `softbody view`
runs it (real time, the 120 FPS cap): WARMUP_S of wall time, then SECONDS measured,
recording (V) or not, REPEATS runs each; prints one line per run and a Markdown table.

Usage: xvfb-run -a -s "-screen 0 1600x1024x24" python scripts/record_fps.py [SIDE ...]
(default 128). The real-time factor is simulated seconds per wall second over the span.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time

from PySide6 import QtCore
from softbody import Config
from softbody.viewer import app, environment
from softbody.viewer.options import ViewOptions
from softbody.viewer.window import MAX_FPS, ViewerWindow

WARMUP_S = 3.0
SECONDS = 10.0
REPEATS = int(os.environ.get("REPEATS", 3))
SIZE = (1024, 800)


def run(side: int, recording: bool) -> tuple[float, float, int]:
    """(FPS, simulated s per wall s, frames recorded) of one span."""
    ctl = app._controller(Config(rows=side, cols=side), ViewOptions())
    out = tempfile.mkdtemp()
    info = environment.check_opengl()
    win = ViewerWindow(ctl, output_dir=out, gl_renderer=info.renderer, max_fps=MAX_FPS)
    win.resize(*SIZE)
    marks: dict[str, tuple[float, int, float]] = {}
    recorded = [0]

    def on_frame() -> None:
        now = time.perf_counter()
        if "start" not in marks and now - t0 >= WARMUP_S:
            if recording:
                win.toggle_recording()
            marks["start"] = (now, win.frames_drawn, ctl.sim.time)
        elif "start" in marks and now - marks["start"][0] >= SECONDS:
            marks["end"] = (now, win.frames_drawn, ctl.sim.time)
            if win.recorder is not None:
                recorded[0] = win.recorder.frames
                win.toggle_recording()
            win.stop()
            win.frame_drawn.disconnect(on_frame)
            QtCore.QTimer.singleShot(0, win.close)

    win.frame_drawn.connect(on_frame)
    t0 = time.perf_counter()
    win.show()
    win.start()
    environment.application().exec()
    (a, fa, sa), (b, fb, sb) = marks["start"], marks["end"]
    return (fb - fa) / (b - a), (sb - sa) / (b - a), recorded[0]


def main(sides: list[int]) -> None:
    rows = []
    for side in sides:
        for recording in (False, True) if not os.environ.get("ONLY_RECORDING") else (True,):
            runs = []
            for _ in range(REPEATS):
                fps, rt, n = run(side, recording)
                runs.append((fps, rt))
                print(
                    f"{side}² recording={recording}: {fps:.1f} FPS, {rt:.2f}x real time, {n} frames recorded",
                    flush=True,
                )
            fps_runs = ", ".join(f"{f:.1f}" for f, _ in runs)
            rt_runs = ", ".join(f"{r:.2f}" for _, r in runs)
            rows.append(
                f"| {side}² | {'V recording' if recording else 'not recording'} | {fps_runs} | "
                f"{statistics.median(f for f, _ in runs):.1f} | {rt_runs} | "
                f"{statistics.median(r for _, r in runs):.2f} |"
            )
    print("| grid | | FPS, runs | median | real-time factor, runs | median |")
    print("| --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows))


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [128])
