"""The live widget's Python side on each engine (no page: its messages are made here):
the stepping thread runs the Simulation, frames carry the positions as float32 numpy
bytes (also where the engine's arrays are CuPy's), keys, the grab and pause/resume
steer it, a change made to ``sim`` from another cell shows in the next frame.

"cuda" and "cuda-fast" skip without CuPy and a device; tests/host_emulation/run.sh
runs them with the CUDA kernels compiled for the host (fake/cupy)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import softbody
from softbody import Config, Simulation
from softbody.backends import cuda

pytest.importorskip("anywidget", reason="anywidget not installed (pip install softbody[notebook])")

ROWS, COLS = 10, 8
TIMEOUT_S = 60.0  # the host emulation steps a CUDA thread at a time


class Sent(list):
    """What the widget sent to its page, kept instead of sent."""

    def __call__(self, content, buffers=None):
        self.append((content, buffers))

    def frames(self):
        return [(c, b) for c, b in self if c["type"] == "frame"]


def _until(check, what: str):
    end = time.monotonic() + TIMEOUT_S
    while not check():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {TIMEOUT_S:g} s waiting for {what}")
        time.sleep(0.02)


def _positions(buffers) -> np.ndarray:
    view = buffers[0]
    assert isinstance(view, memoryview) and view.format == "f" and view.itemsize == 4
    assert type(view.obj) is np.ndarray  # host memory, not a device array's
    return np.frombuffer(bytes(view), np.float32).reshape(ROWS, COLS, 2)


class Page:
    """A page that reports as widget.js does, 4 times a second: it paints at 30 frames/s
    and has received every frame sent (stepping stops when no page reports)."""

    def __init__(self, widget):
        self.widget, self.stop = widget, threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        w = self.widget
        while not self.stop.is_set():
            got = len(w.send.frames())
            w._on_msg(w, {"type": "view", "id": "page", "fps": 30, "received": got}, [])
            self.stop.wait(0.25)


@pytest.fixture(params=["cpu", "cuda", "cuda-fast"])
def widget(request):
    backend = request.param
    if backend != "cpu" and cuda.unavailable_reason() is not None:
        pytest.skip(f"CUDA backend unavailable: {cuda.unavailable_reason()}")
    # tearing on: the torn-spring bits go to the page too
    sim = Simulation(Config(rows=ROWS, cols=COLS, tear_strain=2.0), backend=backend)
    w = softbody.show(sim)
    w.send = Sent()
    page = Page(w)
    yield w
    page.stop.set()
    page.thread.join()
    w.close()


def test_it_steps_and_sends_numpy_float32_frames(widget):
    sim = widget.sim
    _until(lambda: sim.step_count > 0 and widget.send.frames(), "a step and a frame")
    content, buffers = widget.send.frames()[-1]
    assert content["rows"] == ROWS and content["cols"] == COLS and content["torn"]
    assert _positions(buffers).shape == (ROWS, COLS, 2)
    assert bytes(buffers[1]) == sim.pinned.astype(np.uint8).tobytes()
    assert len(bytes(buffers[2])) == ROWS * COLS  # the torn-spring bits, a byte a point
    assert isinstance(sim.positions, np.ndarray) and sim.positions.dtype == np.float32


def test_pause_steer_and_changes_from_another_cell(widget):
    sim = widget.sim
    _until(lambda: sim.step_count > 0, "a step")
    widget.pause()
    _until(lambda: any(c["paused"] for c, _ in widget.send.frames()), "the paused frame")
    steps = sim.step_count
    content, buffers = widget.send.frames()[-1]
    assert content["paused"] and sim.step_count == steps  # paused: no more steps
    np.testing.assert_array_equal(_positions(buffers), sim.positions)

    widget._on_msg(widget, {"type": "key", "key": "g"}, [])  # G: gravity off
    assert not sim.gravity_enabled
    _until(lambda: widget.send.frames()[-1][0]["gravity"] is False, "a frame without gravity")

    moved = sim.positions + np.float32(1.5)  # set_state from another cell, while paused
    sim.set_state(moved, np.zeros_like(moved))
    _until(
        lambda: np.array_equal(_positions(widget.send.frames()[-1][1]), moved),
        "a frame of the new positions",
    )

    # grab the bottom right point and pull it down and right; resume
    row, col = ROWS - 1, COLS - 1
    x, y = moved[row, col]
    widget._on_msg(widget, {"type": "grab", "x": float(x), "y": float(y), "radius": 0.5}, [])
    assert (widget.controller.grab.row, widget.controller.grab.col) == (row, col)
    target = (float(x) + 3.0, float(y) - 3.0)
    widget._on_msg(widget, {"type": "drag", "x": target[0], "y": target[1]}, [])
    widget.resume()
    start = np.hypot(*(np.array(target) - moved[row, col]))
    _until(
        lambda: np.hypot(*(np.array(target) - sim.positions[row, col])) < 0.5 * start,
        "the grabbed point halfway to the pointer",
    )
    grabbed = [row, col, *target]
    _until(lambda: widget.send.frames()[-1][0]["grab"] == grabbed, "a frame showing the grab")
    widget._on_msg(widget, {"type": "release"}, [])
    assert widget.controller.grab is None
    widget.close()
    assert not widget.running
