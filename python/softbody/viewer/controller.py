"""What the viewer's keys and mouse do to a Simulation, without any Qt; and what the
window, the offscreen canvas and the readout read from whatever runs the frames (the
FrameSource: this Controller, or a trace's ReplayController).

The window translates events into these calls; tests and the recorder's scripted
scenes call them directly. Only the public Simulation API is used; a key that changes
a Config field live takes ``Simulation.with_config`` (the exact state carried over).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .. import (
    PIN_MODES,
    ConfigError,
    Simulation,
    SimulationDiverged,
    SoftbodyError,
    available_backends,
    grid,
    stability,
)
from . import engine, measures, terms
from .framerate import SlidingWindow
from .geometry import nearest_point
from .options import check_substeps
from .pacing import Pacer, scale_text

GRAB_STIFFNESS_PER_SPRING = 5.0  # default k_grab = this * spring_coeff ...
GRAB_STABLE_FRACTION = 0.25  # ... but at most this share of the stable maximum, and no
GRAB_SHARE_OF_SLACK = 0.9  # more than this share of what stretched springs (8k) leave of it
WIND_PER_WEIGHT = 2.0  # default W-key random force = this * mass * gravity
MESSAGE_SECONDS = 4.0  # a caption's life: wall seconds live, video seconds in a video

__all__ = [
    "Controller",
    "FrameSource",
    "Grab",
    "VideoClock",
    "default_grab_stiffness",
    "default_wind",
]


class VideoClock:
    """Seconds into a video, frame / fps: a video's captions last a while of the video,
    however fast its frames are rendered (set ``frame`` before each)."""

    def __init__(self, fps: float) -> None:
        self.fps, self.frame = fps, 0

    def __call__(self) -> float:
        return self.frame / self.fps


@dataclass
class Grab:
    """A point held by the mouse: pulled toward target by F = k (target - p)."""

    row: int
    col: int
    target: tuple[float, float]


@runtime_checkable
class FrameSource(Protocol):
    """One frame of physics per ``advance()``, and what the readout says about it."""

    sim: Simulation  # the state drawn (a replay re-runs the trace here)
    pacer: Pacer  # how many steps a frame runs
    grab: Grab | None
    paused: bool
    diverged: str | None  # why the run stopped, once it has
    pin_label: str
    steps_last_frame: int
    measured_on: str  # '' live; for a replay, the machine whose timings are shown
    colour_by_strain: bool
    show_help: bool
    grab_stiffness: float  # N/m
    wind: float  # N, the W key's random force

    # where the physics ran (the tracing machine's, for a replay)
    @property
    def engine(self) -> engine.EngineInfo: ...

    @property
    def engine_speed(self) -> float: ...  # steps/s of the physics alone, lately (0: none ran)

    @property
    def physics_ms(self) -> float: ...  # milliseconds of physics per frame, lately

    @property
    def message(self) -> str: ...  # a caption for now ('' for none)

    def advance(self) -> int: ...  # one frame of physics; returns the steps taken


def default_grab_stiffness(sim: Simulation) -> float:
    """5 spring_coeff, within the stability limit even where the pull stretches the
    springs around the grabbed point (their stiffness then approaches 8 spring_coeff,
    plus 8 shear_coeff and 8 bend_coeff where those springs are on)."""
    cfg = sim.config
    top = stability.max_grab_stiffness(cfg)
    slack = GRAB_SHARE_OF_SLACK * top - stability.point_stiffness(cfg)
    k = min(GRAB_STIFFNESS_PER_SPRING * max(cfg.spring_coeff, 1.0), GRAB_STABLE_FRACTION * top)
    return max(min(k, slack), 0.02 * top)


def default_wind(sim: Simulation) -> float:
    cfg = sim.config
    if cfg.external_magnitude > 0:
        return cfg.external_magnitude
    return WIND_PER_WEIGHT * cfg.mass * max(cfg.gravity, 1.0)


def check_grab_stiffness(sim: Simulation, k: float) -> float:
    """k_grab as a float, or a ConfigError naming the stable range."""
    top = stability.max_grab_stiffness(sim.config)
    try:
        value = float(k)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and 0 <= value < top):
        raise ConfigError(
            "grab_stiffness",
            k,
            f"a number in [0, {top:.4g}) N/m: at 8·mass/dt² or more the grabbed point alone "
            "is past the integrator's stability limit (k·dt²/(2·mass) < 4)",
        )
    return value


class Controller:
    """Runs a simulation frame by frame and carries out the user's commands.

    The pacer decides how many steps of the fixed ``dt`` a frame runs (real time by
    default); the wall clock never enters the physics. While a point is grabbed, the
    frame's steps run one at a time so the grab force F = grab_stiffness * (cursor -
    point) follows the point (a force held for many steps would overshoot).
    """

    def __init__(
        self,
        sim: Simulation,
        *,
        substeps: int | None = None,
        grab_stiffness: float | None = None,
        wind: float | None = None,
        cpu_threads: int | None = None,
        pacer: Pacer | None = None,
    ) -> None:
        check_substeps(substeps)
        self.sim = sim
        self.start_config = sim.config  # what K, X, D and O bring back (see terms)
        self._grab_given = grab_stiffness is not None
        self._obstacles_off: tuple | None = None  # what O took away, to put back
        self._tear_factor: float | None = None  # X's step (terms.TEAR_FACTORS), or None
        self.pacer = pacer or Pacer(sim.config.dt, substeps=substeps)
        self.grab_stiffness = (
            default_grab_stiffness(sim)
            if grab_stiffness is None
            else check_grab_stiffness(sim, grab_stiffness)
        )
        self.wind = default_wind(sim) if wind is None else float(wind)
        # The same range the simulation accepts for its external force (ConfigError).
        sim.config.replace(external_magnitude=self.wind)
        self.cpu_threads = cpu_threads if sim.backend != "cpu" else (cpu_threads or sim.threads)
        self.paused = False
        self.diverged: str | None = None
        self.grab: Grab | None = None
        self.colour_by_strain = True
        self.show_help = False
        self.pin_label = sim.config.pin
        self.message_seconds = MESSAGE_SECONDS
        self.clock = time.monotonic  # what captions are timed by (a VideoClock in a video)
        self.steps_last_frame = 0
        self.measured_on = ""  # a replay's: the machine the physics was timed on
        self.sustained_speed: float | None = None  # steps/s of one long step(); videos show it
        self._message = ""
        self._message_until = 0.0
        self._backends: list[str] | None = None
        self._engine = engine.describe(sim)
        self._speed = SlidingWindow()  # steps per second of physics alone
        self._frame_physics = SlidingWindow()  # seconds of physics per frame
        self.sim_rate = SlidingWindow()  # simulated seconds per wall second

    # --- what the readout shows --------------------------------------------------
    @property
    def engine(self) -> engine.EngineInfo:
        return self._engine

    @property
    def engine_speed(self) -> float:
        """Steps per second of the physics: measured once in one long step() call where
        a video set it, else over the frames of the last second (calls included)."""
        return self.sustained_speed or self._speed.ratio

    @property
    def physics_ms(self) -> float:
        """Milliseconds of physics per frame, lately (0 when nothing ran)."""
        r = self._frame_physics.ratio
        return 1e3 / r if r > 0 else 0.0

    def measure_speed(self) -> float:
        """Time one long step() on a copy of this grid (about 0.3 s): the engine's
        capacity, which per-frame calls of a step or two hide behind call overhead."""
        sim = self.sim
        threads = sim.threads if sim.backend == "cpu" else None
        self.sustained_speed = engine.sustained_speed(sim.config, sim.backend, threads) or None
        return self.sustained_speed or 0.0

    @property
    def substeps(self) -> int:
        """Steps per frame: the fixed count, or what the last frame ran."""
        return self.pacer.substeps or self.steps_last_frame

    # --- frames -----------------------------------------------------------------
    def advance(self, steps: int | None = None) -> int:
        """Run one frame of physics (``steps``, or as many as the pacer says)."""
        if self.paused or self.diverged:
            self.pacer.pause()
            self._speed.clear()
            self._frame_physics.clear()
            self.sim_rate.clear()
            self.steps_last_frame = 0
            return 0
        n = self.pacer.steps_for_frame() if steps is None else steps
        before = self.sim.step_count
        t0 = time.perf_counter()
        try:
            if self.grab is None:
                self.sim.step(n)
            else:
                for _ in range(n):
                    self._apply_grab_force()
                    self.sim.step(1)
        except SimulationDiverged as exc:
            self._stop(f"DIVERGED at t = {exc.step * self.sim.config.dt:.2f} s: {self.advice()}.")
        except SoftbodyError as exc:  # e.g. a force past the API's bound: stop, once
            self._stop(f"STOPPED: {exc}")
        seconds = time.perf_counter() - t0
        done = self.sim.step_count - before
        self.pacer.ran(done, seconds)
        self._speed.add(done, seconds)
        self._frame_physics.add(1, seconds)
        self.sim_rate.add(done * self.sim.config.dt)
        self.steps_last_frame = done
        return done

    def advice(self) -> str:
        k = self.grab_stiffness if self.grab is not None else 0.0
        return stability.divergence_advice(self.sim.config, k)

    def _stop(self, why: str) -> None:
        self.diverged = why
        self.paused = True
        self.release()

    def _apply_grab_force(self) -> None:
        g = self.grab
        p = self.sim.positions[g.row, g.col]
        k = self.grab_stiffness
        self.sim.clear_forces(g.row, g.col)
        self.sim.apply_force(
            g.row, g.col, k * (g.target[0] - float(p[0])), k * (g.target[1] - float(p[1]))
        )

    # --- messages ---------------------------------------------------------------
    def notify(self, text: str, seconds: float | None = None) -> None:
        """Show text in the readout for a while (wall clock: display only).

        ``seconds=None`` uses ``message_seconds`` (of ``clock``: a video's captions are
        timed in the video's seconds).
        """
        self._message = text
        self._message_until = self.clock() + (self.message_seconds if seconds is None else seconds)

    @property
    def message(self) -> str:
        if self.diverged:
            return f"{self.diverged} Press R to reset."
        return self._message if self.clock() < self._message_until else ""

    # --- keys -------------------------------------------------------------------
    def toggle_gravity(self) -> None:
        self.sim.gravity_enabled = not self.sim.gravity_enabled
        self.notify(f"gravity {'on' if self.sim.gravity_enabled else 'off'}")

    def toggle_pause(self) -> None:
        if self.diverged and self.paused:
            self.notify("the simulation stopped: press R to reset")
            return
        self.paused = not self.paused

    def reset(self) -> None:
        """Back to the start (the terms the keys changed stay as they are now), with
        every spring whole again."""
        self.release()
        if self.sim.broken_spring_count:  # Simulation.reset() keeps torn springs torn
            sim = self.sim
            threads = sim.threads if sim.backend == "cpu" else None
            self.sim = Simulation(sim.config, backend=sim.backend, threads=threads)
        else:
            self.sim.reset()
        self.diverged = None
        self.paused = False
        self.pin_label = self.sim.config.pin
        self.pacer.pause()
        self.notify("reset")

    def cycle_pin_mode(self) -> str:
        order = PIN_MODES
        i = order.index(self.pin_label) if self.pin_label in order else -1
        mode = order[(i + 1) % len(order)]
        self.set_pin_mode(mode)
        return mode

    def set_pin_mode(self, mode: str) -> None:
        """Pin by mode, the pinned points at their rest positions (so 'top' holds the top
        row straight). A cloth that was falling free is caught: moved, at rest, to
        where the new pins hold it."""
        sim = self.sim
        mask = grid.pin_mask(*sim.shape, mode)
        rest = grid.rest_positions(sim.config)
        pos, vel = sim.positions, sim.velocities
        if mask.any() and not sim.pinned.any():
            pos += (rest[mask].mean(axis=0) - pos[mask].mean(axis=0)).astype(np.float32)
            vel[:] = 0.0
        pos[mask] = rest[mask]
        vel[mask] = 0.0
        sim.set_pinned(mask)
        sim.set_state(pos, vel)
        self.pin_label = mode
        hint = {"top": "top row held straight", "corners": "top corners", "none": "falling free"}
        self.notify(f"pins: {mode} ({hint[mode]})")

    def toggle_wind(self) -> None:
        on = self.sim.external_magnitude > 0
        self.sim.external_magnitude = 0.0 if on else self.wind
        self.notify(f"random force {'off' if on else f'on (up to {self.wind:.3g} N per point)'}")

    def more_substeps(self) -> None:
        self.pacer.more_substeps(self.steps_last_frame or 1)
        self.notify(f"{self.pacer.substeps} steps per frame (T: back to real time)")

    def fewer_substeps(self) -> None:
        self.pacer.fewer_substeps(self.steps_last_frame or 1)
        self.notify(f"{self.pacer.substeps} steps per frame (T: back to real time)")

    def faster(self) -> None:
        self.pacer.faster()
        self.notify(f"aiming at {scale_text(self.pacer.time_scale)} real time")

    def slower(self) -> None:
        self.pacer.slower()
        self.notify(f"aiming at {scale_text(self.pacer.time_scale)} real time")

    def real_time(self) -> None:
        self.pacer.follow_real_time()
        self.notify("real time")

    def toggle_colour(self) -> None:
        self.colour_by_strain = not self.colour_by_strain
        self.notify(
            "springs coloured by strain (the legend gives the scale)"
            if self.colour_by_strain
            else "springs drawn plain (C: coloured by strain)"
        )

    def toggle_help(self) -> None:
        self.show_help = not self.show_help

    def switch_backend(self) -> bool:
        """Next available backend (cpu -> cuda -> ... -> cpu), carrying the exact state
        over; False, with a message saying why, where no other backend can run."""
        if self._backends is None:
            self._backends = available_backends()
        current = self.sim.backend
        others = [b for b in self._backends if b != current]
        if not others:
            reason = ""
            try:  # the facade's error says why and how to fix it
                self.sim.to_backend("cuda")
            except SoftbodyError as exc:
                reason = f": {exc}"
            self.notify(f"CUDA backend not available{reason}", seconds=8.0)
            return False
        order = self._backends
        target = order[(order.index(current) + 1) % len(order)] if current in order else others[0]
        threads = self.cpu_threads if target == "cpu" else None
        try:
            new = self.sim.to_backend(target, threads=threads)
        except SoftbodyError as exc:
            self.notify(f"cannot switch to {target}: {exc}", seconds=8.0)
            return False
        if current == "cpu":
            self.cpu_threads = self.sim.threads
        self.sim = new
        self._engine = engine.describe(new)
        self._speed.clear()
        if self.sustained_speed is not None:
            self.measure_speed()
        self.notify(f"switched to the {self._engine.label}")
        return True

    # --- the terms beyond the specification (K, X, D, O) ---------------------------
    def cycle_springs(self) -> bool:
        """K: none -> shear -> shear and bend -> bend -> none (shear_coeff, bend_coeff)."""
        shear, bend = terms.next_springs(self.sim.config, self.start_config)
        on = [f"{n} {v:g} N/m" for n, v in (("shear", shear), ("bend", bend)) if v]
        what = " and ".join(on) + " springs" if on else "structural springs only"
        return self.reconfigure(what, shear_coeff=shear, bend_coeff=bend)

    def cycle_tearing(self) -> bool:
        """X: tearing off -> past 3x the largest strain now -> 2x -> 1.5x -> off."""
        torn = self.sim.broken_spring_count
        largest = measures.largest_strain(self.sim)
        strain, factor = terms.next_tear_strain(self.sim.config, torn, largest, self._tear_factor)
        if strain is None:
            what = "tearing off"
        elif strain >= terms.NO_NEW_TEARS:
            what = f"tearing off (the {torn:,} torn springs stay torn; R mends them)"
        else:
            what = (
                f"springs tear past {100 * strain:.3g}% strain, {factor:g}× the largest now "
                f"({100 * largest:.3g}%): pull hard with the mouse"
            )
        if not self.reconfigure(what, tear_strain=strain):
            return False
        self._tear_factor = factor
        return True

    def cycle_wind(self) -> bool:
        """D: steady wind off -> blowing -> blowing the other way -> off."""
        velocity, drag = terms.next_wind(self.sim.config, self.start_config)
        if drag:
            speed = math.hypot(*velocity)
            what = f"wind {speed:.3g} m/s {terms.arrow(*velocity)} with drag {drag:g} N·s/m"
        else:
            what = "steady wind off"
        return self.reconfigure(what, wind_velocity=velocity, wind_drag=drag)

    def toggle_obstacles(self) -> bool:
        """O: the floor and circles off, or back on (where there were none: a ball under
        the cloth where it hangs now, and a floor below it)."""
        cfg = self.sim.config
        if cfg.circles or cfg.floor is not None:
            if self.reconfigure("obstacles off", circles=(), floor=None):
                self._obstacles_off = (cfg.circles, cfg.floor)
                return True
            return False
        if self._obstacles_off is not None:
            circles, floor = self._obstacles_off
        elif self.start_config.circles or self.start_config.floor is not None:
            circles, floor = self.start_config.circles, self.start_config.floor
        else:
            circles, floor = terms.default_obstacles(cfg, self.sim.positions)
        what = "a ball and a floor" if circles and floor is not None else "obstacles"
        if terms.cuts_cloth(self.sim.positions, circles, floor):  # the cloth moved onto them
            circles, floor = terms.default_obstacles(cfg, self.sim.positions)
            what = "a ball and a floor, under the cloth (where they were, they cut through it),"
        hint = "" if not self.sim.pinned.any() else " (P until pins: none drops the cloth on them)"
        return self.reconfigure(f"{what} on{hint}", circles=circles, floor=floor)

    def reconfigure(self, what: str, **changes) -> bool:
        """Carry on with these Config fields changed, the state kept exactly; False, with
        a message saying why, where the change would be unstable or the engine refuses it."""
        try:
            cfg = self.sim.config.replace(**changes)
            warning = stability.stability_warning(cfg)
            if warning:
                self.notify(f"not changed: {warning}", seconds=8.0)
                return False
            new = self.sim.with_config(cfg)
        except SoftbodyError as exc:
            self.notify(f"not changed: {exc}", seconds=8.0)
            return False
        grab = self.grab
        self.sim = new
        self.pacer.dt = cfg.dt  # real time counts steps of the new dt
        if not self._grab_given:
            self.grab_stiffness = default_grab_stiffness(new)
        if grab is not None:  # the grab's force is set again before the next step
            self.grab = grab
        self.notify(what)
        return True

    # --- mouse ------------------------------------------------------------------
    def grab_at(self, x: float, y: float, radius: float) -> bool:
        """Grab the point nearest (x, y) if one lies within radius (world units)."""
        hit = nearest_point(self.sim.positions, x, y, radius)
        if hit is None:
            return False
        self.grab_point(*hit, target=(x, y))
        return True

    def grab_point(self, row: int, col: int, target: tuple[float, float]) -> None:
        self.release()
        self.grab = Grab(int(row), int(col), (float(target[0]), float(target[1])))

    def drag_to(self, x: float, y: float) -> None:
        if self.grab is not None:
            self.grab.target = (float(x), float(y))

    def release(self) -> None:
        if self.grab is not None:
            self.sim.clear_forces(self.grab.row, self.grab.col)
            self.grab = None

    def toggle_pin_at(self, x: float, y: float, radius: float) -> tuple[int, int] | None:
        hit = nearest_point(self.sim.positions, x, y, radius)
        if hit is None:
            return None
        r, c = hit
        now = not bool(self.sim.pinned[r, c])
        self.sim.pin(r, c, now)
        self.pin_label = "custom"
        self.notify(f"point ({r}, {c}) {'pinned' if now else 'unpinned'}")
        return hit
