"""What the viewer's keys and mouse do to a Simulation, without any Qt.

The window translates events into these calls; tests and the recorder's scripted
scenes call them directly. Only the public Simulation API is used.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .. import PIN_MODES, Simulation, SimulationDiverged, SoftbodyError, available_backends
from .geometry import nearest_point

SUBSTEP_LADDER = (
    1,
    2,
    3,
    4,
    5,
    6,
    8,
    10,
    12,
    15,
    20,
    25,
    30,
    40,
    50,
    60,
    80,
    100,
    150,
    200,
    300,
    500,
    1000,
)
DEFAULT_SUBSTEPS = 10
GRAB_STIFFNESS_PER_SPRING = 5.0  # default k_grab = this * spring_coeff ...
# ... but at most this * mass / dt^2: the integrator is stable for a point's total
# stiffness below 8 m / dt^2, so the grab takes a quarter and leaves the rest to springs
GRAB_STABLE_FRACTION = 2.0
WIND_PER_WEIGHT = 2.0  # default W-key random force = this * mass * gravity
MESSAGE_SECONDS = 4.0
PHYSICS_RATE_FRAMES = 30  # the physics-alone rate is averaged over this many frames


class PhysicsRate:
    """Steps per second of time spent in the physics alone, over the last frames."""

    def __init__(self, frames: int = PHYSICS_RATE_FRAMES) -> None:
        self._frames: deque[tuple[int, float]] = deque(maxlen=frames)

    def add(self, steps: int, seconds: float) -> None:
        if steps > 0:
            self._frames.append((steps, seconds))

    @property
    def rate(self) -> float:
        seconds = sum(s for _, s in self._frames)
        return sum(n for n, _ in self._frames) / seconds if seconds > 0 else 0.0


@dataclass
class Grab:
    """A point held by the mouse: pulled toward target by F = k (target - p)."""

    row: int
    col: int
    target: tuple[float, float]


def default_grab_stiffness(sim: Simulation) -> float:
    cfg = sim.config
    stable = GRAB_STABLE_FRACTION * cfg.mass / (cfg.dt * cfg.dt)
    return min(GRAB_STIFFNESS_PER_SPRING * max(cfg.spring_coeff, 1.0), stable)


def default_wind(sim: Simulation) -> float:
    cfg = sim.config
    if cfg.external_magnitude > 0:
        return cfg.external_magnitude
    return WIND_PER_WEIGHT * cfg.mass * max(cfg.gravity, 1.0)


class Controller:
    """Runs a simulation frame by frame and carries out the user's commands.

    ``substeps`` physics steps of the fixed ``dt`` run per frame; the wall clock never
    enters the physics. While a point is grabbed, the frame's steps run one at a time
    so the grab force F = grab_stiffness * (cursor - point) follows the point (a force
    held for a whole frame of steps would overshoot and oscillate).
    """

    def __init__(
        self,
        sim: Simulation,
        *,
        substeps: int = DEFAULT_SUBSTEPS,
        grab_stiffness: float | None = None,
        wind: float | None = None,
        cpu_threads: int | None = None,
    ) -> None:
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps={substeps!r} is not allowed: expected an integer >= 1")
        self.sim = sim
        self.substeps = substeps
        self.grab_stiffness = (
            default_grab_stiffness(sim) if grab_stiffness is None else float(grab_stiffness)
        )
        self.wind = default_wind(sim) if wind is None else float(wind)
        if not (np.isfinite(self.grab_stiffness) and self.grab_stiffness >= 0):
            raise ValueError(f"grab_stiffness={grab_stiffness!r} must be a finite number >= 0")
        # The same range the simulation accepts for its external force (ConfigError).
        sim.config.replace(external_magnitude=self.wind)
        self.cpu_threads = cpu_threads if sim.backend != "cpu" else (cpu_threads or sim.threads)
        self.paused = False
        self.diverged: str | None = None
        self.grab: Grab | None = None
        self.colour_by_strain = True
        self.show_help = False
        self._pin_index = PIN_MODES.index(sim.config.pin)
        self.pin_label = sim.config.pin
        self.message_seconds = MESSAGE_SECONDS
        self._message = ""
        self._message_until = 0.0
        self._backends: list[str] | None = None
        self.physics_rate = PhysicsRate()
        self.measured_on = ""  # set by replays: where the physics ran

    # --- frames -----------------------------------------------------------------
    def advance(self) -> int:
        """Run one frame of physics; returns the number of steps taken."""
        if self.paused or self.diverged:
            return 0
        before = self.sim.step_count
        t0 = time.perf_counter()
        try:
            if self.grab is None:
                self.sim.step(self.substeps)
            else:
                for _ in range(self.substeps):
                    self._apply_grab_force()
                    self.sim.step(1)
        except SimulationDiverged as exc:
            self.diverged = str(exc)
            self.paused = True
            self.release()
        steps = self.sim.step_count - before
        self.physics_rate.add(steps, time.perf_counter() - t0)
        return steps

    def _apply_grab_force(self) -> None:
        g = self.grab
        p = self.sim.positions[g.row, g.col]
        k = self.grab_stiffness
        fx = k * (g.target[0] - float(p[0]))
        fy = k * (g.target[1] - float(p[1]))
        self.sim.clear_forces(g.row, g.col)
        self.sim.apply_force(g.row, g.col, fx, fy)

    # --- messages ---------------------------------------------------------------
    def notify(self, text: str, seconds: float | None = None) -> None:
        """Show text in the readout for a while (wall clock: display only).

        ``seconds=None`` uses ``message_seconds`` (recordings set it to infinity so a
        caption stays until the next one, however fast frames are rendered).
        """
        self._message = text
        self._message_until = time.monotonic() + (
            self.message_seconds if seconds is None else seconds
        )

    @property
    def message(self) -> str:
        if self.diverged:
            return f"DIVERGED: {self.diverged} Press R to reset."
        return self._message if time.monotonic() < self._message_until else ""

    # --- keys -------------------------------------------------------------------
    def toggle_gravity(self) -> None:
        self.sim.gravity_enabled = not self.sim.gravity_enabled
        self.notify(f"gravity {'on' if self.sim.gravity_enabled else 'off'}")

    def toggle_pause(self) -> None:
        if self.diverged and self.paused:
            self.notify("the simulation diverged: press R to reset")
            return
        self.paused = not self.paused

    def reset(self) -> None:
        self.release()
        self.sim.reset()
        self.diverged = None
        self.paused = False
        self._pin_index = PIN_MODES.index(self.sim.config.pin)
        self.pin_label = self.sim.config.pin
        self.notify("reset")

    def cycle_pin_mode(self) -> str:
        self._pin_index = (self._pin_index + 1) % len(PIN_MODES)
        mode = PIN_MODES[self._pin_index]
        self.sim.set_pin_mode(mode)
        self.pin_label = mode
        self.notify(f"pins: {mode}")
        return mode

    def toggle_wind(self) -> None:
        on = self.sim.external_magnitude > 0
        self.sim.external_magnitude = 0.0 if on else self.wind
        self.notify(f"random force {'off' if on else f'on ({self.wind:g} N)'}")

    def faster(self) -> None:
        self.substeps = next((s for s in SUBSTEP_LADDER if s > self.substeps), self.substeps)

    def slower(self) -> None:
        self.substeps = next((s for s in reversed(SUBSTEP_LADDER) if s < self.substeps), 1)

    def toggle_colour(self) -> None:
        self.colour_by_strain = not self.colour_by_strain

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
        self.notify(f"switched to {target}")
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
