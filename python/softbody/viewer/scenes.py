"""Demo scenes and the scripts a run plays (no Qt): a scene's Config built around the
grid the user asked for (``--scene``), and what a user would do, in order
(``--scenario``), for ``softbody view|record|trace``.

curtain (scene): a curtain pinned along its top hangs over a ball, with shear and bend
springs and tearing on; its rod lets go, it falls onto the ball, which tears it, and
the pieces fall to the floor. The options given on the command line win over the
scene's values; the ball and floor follow the grid's size.

The parameters are stable with room to spare (8 (spring + shear + bend)·dt²/(2·mass)
= 0.78 against the integrator's limit 4, at any size) and chosen so the hanging
curtain's top springs (strain 0.26 at most while it settles, 0.17 once it hangs still)
stay below the tearing threshold, 0.3, so the rod holds it for as long as it is
pinned, while the ball, carrying the falling curtain on an eighth of its width,
stretches the springs around it past the threshold.

Scripts. demo: the cloth falls from rest; once it hangs still (it has settled: its RMS
speed is below 2% of its height per second, or at the latest at 60% of the video, which
the caption then says) the mouse pulls the bottom-left
corner out and up, lets go, and later the random force shakes it for a while.
hang: the fall and the hanging cloth, no interaction.
curtain (the curtain scene's): the curtain hangs from its rod; the mouse pulls a point
of its bottom edge down hard, the cloth around it stretches, and the point tears out
(a one-point grab plucks its point out; the hole stays, and the mouse keeps the
point); then the rod lets go (pins: none), the curtain falls onto the ball, which
tears it in two. Live (``softbody view --scene curtain``) only the rod lets go: the
mouse is the user's, and R plays it again.

Script events are placed in simulated time after the cloth hangs, so they read the
same at any frame rate or speed-up; the captions say what happens.
"""

from __future__ import annotations

import math

import numpy as np

from .. import Config, ConfigError
from . import measures
from .controller import Controller

SCENES = ("curtain",)
SCENARIOS = ("demo", "hang", "curtain")
DEFAULT_SCENARIO = "demo"  # what a recording plays unless a scene or script is named

CURTAIN_ROWS, CURTAIN_COLS = 32, 64
CURTAIN = {
    "spring_coeff": 15.0,  # N/m at 32 rows; x rows/32 for a taller curtain (below)
    "shear_coeff": 3.0,
    "bend_coeff": 1.5,
    "damping_coeff": 0.01,
    "tear_strain": 0.3,
    "friction": 0.1,
    "pin": "top",
}
STIFFNESSES = ("spring_coeff", "shear_coeff", "bend_coeff")  # scaled with the height
BALL_PER_WIDTH = 0.125  # radius, in curtain widths
GAP_PER_HEIGHT = 0.2  # from the curtain's bottom edge to the ball, in curtain heights
FLOOR_PER_HEIGHT = 0.4  # from the ball's bottom to the floor, in curtain heights
#: The scene's script lets go of the rod after this many simulated seconds.
RELEASE_AT = 2.5


def scene_config(name: str, given: dict) -> Config:
    """The scene's Config with the fields in ``given`` (the options on the command line)
    taking precedence."""
    if name not in SCENES:
        raise ConfigError("scene", name, f"one of {', '.join(SCENES)}")
    rows = int(given.get("rows", CURTAIN_ROWS))
    cols = int(given.get("cols", CURTAIN_COLS))
    spacing = float(given.get("spacing", Config.spacing))
    # A taller curtain weighs more per column: stiffer springs keep its strain where
    # it is at 32 rows, and a shorter step keeps them as far inside the stability limit.
    n = max(rows, CURTAIN_ROWS) / CURTAIN_ROWS
    values: dict = {"rows": rows, "cols": cols}
    for field, value in CURTAIN.items():
        values[field] = value * n if field in STIFFNESSES else value
    values["dt"] = Config.dt / math.sqrt(n)
    width, height = (cols - 1) * spacing, (rows - 1) * spacing
    radius = max(BALL_PER_WIDTH * width, spacing)
    centre_y = -height - GAP_PER_HEIGHT * height - radius
    values["circles"] = ((0.5 * width, centre_y, radius),)
    values["floor"] = centre_y - radius - FLOOR_PER_HEIGHT * height
    values.update(given)
    return Config(**values)


def default_scenario(scene: str | None, scenario: str | None) -> str:
    """The script a recording plays: the one asked for, else the scene's own, else demo."""
    if scenario is not None:
        return scenario
    return scene if scene is not None else DEFAULT_SCENARIO


# --- the scripts ------------------------------------------------------------------
# hanging: settled (measures.settled: the RMS speed below 2% of the cloth's height per
# second, the same rule at any grid size), or this share of the video has passed
LATEST_HANG_FRACTION = 0.6
CHECK_EVERY_FRAMES = 5  # the speed is sampled this often while the cloth falls
# seconds of simulated time after the cloth hangs (the pull may take longer, below)
GRAB_AT, PULL_FOR, HOLD_FOR = 0.5, 1.5, 0.5
WIND_AFTER_RELEASE, WIND_FOR = 1.5, 2.5
PULL_X, PULL_Y = -0.5, 0.3  # where the corner is pulled, in cloth widths and heights
# The pull moves at most this fraction of the springs' wave speed, spacing sqrt(k/m):
# a large cloth pulled faster than its springs can pass the pull on only tears locally.
PULL_WAVE_FRACTION = 0.4
# curtain: when the mouse grabs a point of the bottom edge (simulated seconds), and
# how long it pulls it (by PLUCK_PULL cloth heights)
PLUCK_AT, PLUCK_FOR = 0.4, 1.0
PLUCK_PULL = (-0.15, -0.5)


class Scenario:
    """Calls ``before_frame(i)`` before each of ``frames`` frames."""

    def __init__(self, kind: str, ctl: Controller, frames: int, *, live: bool = False) -> None:
        if kind not in SCENARIOS:
            raise ConfigError("scenario", kind, f"one of {', '.join(SCENARIOS)}")
        self.kind, self.ctl, self.frames = kind, ctl, frames
        self.live = live  # in the window: the user has the mouse; R starts it over
        cfg = ctl.sim.config
        self.width = (cfg.cols - 1) * cfg.spacing
        self.height = (cfg.rows - 1) * cfg.spacing
        self.hung_at: float | None = None  # simulated seconds
        distance = float(np.hypot(PULL_X * self.width, PULL_Y * self.height))
        wave_speed = cfg.spacing * float(np.sqrt(cfg.spring_coeff / cfg.mass))
        self.pull_for = max(PULL_FOR, distance / max(PULL_WAVE_FRACTION * wave_speed, 1e-9))
        self.release_at = GRAB_AT + self.pull_for + HOLD_FOR
        self.wind_on_at = self.release_at + WIND_AFTER_RELEASE
        self._start_xy: tuple[float, float] | None = None
        self._fell = False  # the cloth has moved since the start
        self._torn_before = 0  # springs the mouse tore before the curtain fell (curtain)
        self._done: set[str] = set()

    def before_frame(self, i: int) -> None:
        ctl = self.ctl
        if self.kind == "curtain":
            self._curtain(i)
            return
        if i == 0:
            pins = {"corners": "its top corners", "top": "its top row", "none": "nothing"}
            ctl.notify(f"falling from rest, held by {pins.get(ctl.pin_label, 'its pins')}")
        if self.hung_at is None:
            self._watch_fall(i)
            return
        if self.kind != "demo":
            return
        t = ctl.sim.time - self.hung_at
        row, col = ctl.sim.config.rows - 1, 0
        if t >= GRAB_AT and self._once("grab"):
            p = ctl.sim.positions[row, col]
            self._start_xy = (float(p[0]), float(p[1]))
            ctl.grab_point(row, col, target=self._start_xy)
            ctl.notify(
                "the mouse pulls the bottom-left corner, on a spring of "
                f"{ctl.grab_stiffness:g} N per metre of stretch"
            )
        if self._start_xy is not None and ctl.grab is not None:
            s = min(1.0, max(0.0, (t - GRAB_AT) / self.pull_for))
            x0, y0 = self._start_xy
            ctl.drag_to(x0 + PULL_X * s * self.width, y0 + PULL_Y * s * self.height)
        if t >= self.release_at and self._once("release"):
            ctl.release()
            ctl.notify("released: it swings back")
        if t >= self.wind_on_at and self._once("wind on") and ctl.sim.external_magnitude == 0:
            ctl.toggle_wind()
            ctl.notify(
                f"random force on: a new push of up to {ctl.wind:.3g} N on each point, every step"
            )
        if (
            t >= self.wind_on_at + WIND_FOR
            and self._once("wind off")
            and ctl.sim.external_magnitude > 0
        ):
            ctl.toggle_wind()
            ctl.notify("random force off: it settles again")

    def _curtain(self, i: int) -> None:
        ctl = self.ctl
        sim = ctl.sim
        if self.live and sim.step_count == 0:  # R: the scene starts over
            self._done.clear()
        if (i == 0 or self.live) and self._once("start"):
            where = "its rod (pinned along the top)" if sim.pinned.any() else "nothing"
            ctl.notify(f"a curtain hangs from {where} over a ball")
        if not self.live:
            self._curtain_pull(sim.time)
        if sim.time >= RELEASE_AT and sim.pinned.any() and self._once("release"):
            self._torn_before = sim.broken_spring_count
            ctl.set_pin_mode("none")
            ctl.notify("the rod lets go: the curtain falls onto the ball")
        if "release" in self._done and sim.broken_spring_count > self._torn_before:
            if self._once("torn"):
                ctl.notify("the ball tears it")

    def _curtain_pull(self, t: float) -> None:
        """The mouse pulls a point of the bottom edge down hard, until it tears out, and
        keeps it (let go, the point alone on the mouse's spring would fly off)."""
        ctl, cfg = self.ctl, self.ctl.sim.config
        row, col = cfg.rows - 1, cfg.cols // 4
        if t >= PLUCK_AT and self._once("grab"):
            p = ctl.sim.positions[row, col]
            self._start_xy = (float(p[0]), float(p[1]))
            ctl.grab_point(row, col, target=self._start_xy)
            ctl.notify(
                f"the mouse pulls a point hard, on a spring of {ctl.grab_stiffness:g} N per "
                "metre of stretch"
            )
        if self._start_xy is not None and ctl.grab is not None:
            s = min(1.0, max(0.0, (t - PLUCK_AT) / PLUCK_FOR))
            x0, y0 = self._start_xy
            ctl.drag_to(x0 + PLUCK_PULL[0] * s * self.height, y0 + PLUCK_PULL[1] * s * self.height)
        if "grab" in self._done and ctl.sim.broken_spring_count and self._once("plucked"):
            ctl.notify("the mouse pulls a point hard: it tears out")

    def _once(self, event: str) -> bool:
        if event in self._done:
            return False
        self._done.add(event)
        return True

    def _watch_fall(self, i: int) -> None:
        # the demo's events cannot wait for ever; the plain hang just reports it
        late = self.kind == "demo" and i >= LATEST_HANG_FRACTION * self.frames
        if not late and i % CHECK_EVERY_FRAMES:
            return
        sim = self.ctl.sim
        settled = measures.settled(sim)
        self._fell = self._fell or not settled  # a cloth at rest at the start has not hung yet
        if late or (settled and self._fell):
            self.hung_at = sim.time
            speed = measures.rms_speed(sim)
            still = "" if settled else f", still moving at {speed:.2g} m/s"
            self.ctl.notify(f"hanging after {self.hung_at:.1f} s{still}")
