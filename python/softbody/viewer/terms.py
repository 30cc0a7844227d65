"""The terms beyond the specification as the viewer's keys step them and its readout
names them (no Qt): shear and bend springs (K), tearing (X), a steady wind with drag
(D), obstacles (O).

Each key computes the next Config from the current one and the one the run started
with, whose values it brings back when a term is switched on again; where that one
had the term off, a default scaled to the cloth is used. Nothing here changes a
simulation: the controller does that (``Simulation.with_config``).
"""

from __future__ import annotations

import math

import numpy as np

from .. import Config

#: X steps the tearing threshold through these multiples of the cloth's largest strain
#: when X is pressed (a fixed 100% would tear a hanging cloth whose corners already sit
#: at 190%): each tears nothing yet, with room for a cloth still settling (190% at 6 s
#: becomes 265%), and the mouse pulls the cloth past it.
TEAR_FACTORS = (3.0, 2.0, 1.5)
#: ...of at least this strain, so a cloth at rest (largest strain 0) gets 30%, 20%, ...
MIN_REFERENCE_STRAIN = 0.1
#: The threshold X sets for "off" once springs have torn: nothing more tears, and the
#: torn springs stay torn (mending a spring stretched to many times its rest length
#: would fling the cloth apart). R starts over with an intact cloth.
NO_NEW_TEARS = 1e6
#: K's shear and bend springs where the run started without them: this x spring_coeff.
SHEAR_PER_SPRING = 0.2
BEND_PER_SPRING = 0.1
#: K cycles through (shear on, bend on) in this order.
SPRING_STATES = ((False, False), (True, False), (True, True), (False, True))
#: D's wind where the run started without one: drag = max(damping_coeff, this x mass
#: per second), and a speed at which the drag on a point at rest equals its weight.
DRAG_PER_MASS = 0.5
AIR_PER_WEIGHT = 1.0
#: O's ball where the run started without obstacles: radius = this x the cloth's width,
#: centred under the cloth, one radius below its lowest point; a floor one radius below.
BALL_PER_WIDTH = 0.125


def tearing_off(cfg: Config) -> bool:
    return cfg.tear_strain is None or cfg.tear_strain >= NO_NEW_TEARS


def next_tear_strain(
    cfg: Config, torn: int, largest: float, factor: float | None
) -> tuple[float | None, float | None]:
    """X: the next (threshold, factor): off -> TEAR_FACTORS[0] x the reference strain
    (the largest now, at least MIN_REFERENCE_STRAIN) -> the next factors -> off (with
    torn springs: NO_NEW_TEARS, so they stay torn). ``factor``: the step X set last
    (None: tearing is off, or its threshold came from the Config)."""
    reference = max(largest, MIN_REFERENCE_STRAIN)
    if tearing_off(cfg):
        following = list(TEAR_FACTORS)
    elif factor in TEAR_FACTORS:
        following = list(TEAR_FACTORS[TEAR_FACTORS.index(factor) + 1 :])
    else:  # the run's own threshold: on to the first step below it
        following = [f for f in TEAR_FACTORS if f * reference < cfg.tear_strain - 1e-12]
    if following:
        return following[0] * reference, following[0]
    return (NO_NEW_TEARS if torn else None), None


def next_springs(cfg: Config, start: Config) -> tuple[float, float]:
    """K: the next (shear_coeff, bend_coeff) of SPRING_STATES."""
    state = (cfg.shear_coeff > 0, cfg.bend_coeff > 0)
    shear_on, bend_on = SPRING_STATES[(SPRING_STATES.index(state) + 1) % len(SPRING_STATES)]
    k = cfg.spring_coeff if cfg.spring_coeff > 0 else 1.0
    shear = start.shear_coeff or SHEAR_PER_SPRING * k
    bend = start.bend_coeff or BEND_PER_SPRING * k
    return (shear if shear_on else 0.0, bend if bend_on else 0.0)


def base_wind(start: Config) -> tuple[tuple[float, float], float]:
    """The wind D blows: the run's own (velocity, drag), or the default one, from the
    left (toward +x)."""
    if start.wind_drag > 0 and any(start.wind_velocity):
        return start.wind_velocity, start.wind_drag
    drag = start.wind_drag or max(start.damping_coeff, DRAG_PER_MASS * start.mass)
    speed = AIR_PER_WEIGHT * start.mass * max(start.gravity, 1.0) / drag
    return (speed, 0.0), drag


def next_wind(cfg: Config, start: Config) -> tuple[tuple[float, float], float]:
    """D: off -> the base wind -> the base wind reversed -> off."""
    (vx, vy), drag = base_wind(start)
    if cfg.wind_drag == 0:
        return (vx, vy), drag
    if cfg.wind_velocity == (vx, vy):
        return (-vx, -vy), drag
    return (0.0, 0.0), 0.0


def default_obstacles(cfg: Config, positions) -> tuple[tuple[tuple[float, float, float]], float]:
    """O's ball and floor where the run has none: under the cloth where it is now."""
    x, y = positions[..., 0], positions[..., 1]
    xmin, xmax, ymin = float(x.min()), float(x.max()), float(y.min())
    r = max(BALL_PER_WIDTH * (xmax - xmin), cfg.spacing)
    ball = (0.5 * (xmin + xmax), ymin - 2.0 * r, r)
    return (ball,), ball[1] - 2.0 * r


def cuts_cloth(positions, circles, floor: float | None) -> bool:
    """Whether obstacles put here would cut through the cloth: a point below the floor,
    or a structural spring passing inside a circle (the engine pushes points out, each
    to its nearest side, and the springs between stay across the ball)."""
    p = np.asarray(positions, dtype=np.float64)
    if floor is not None and (p[..., 1] < floor).any():
        return True
    a = np.concatenate([p[:, :-1].reshape(-1, 2), p[:-1, :].reshape(-1, 2)])
    b = np.concatenate([p[:, 1:].reshape(-1, 2), p[1:, :].reshape(-1, 2)])
    if len(a) == 0:
        a = b = p.reshape(-1, 2)
    d = b - a
    dd = np.maximum((d * d).sum(-1), 1e-300)
    for x, y, r in circles:
        c = np.array([x, y])
        t = np.clip(((c - a) * d).sum(-1) / dd, 0.0, 1.0)
        gap = a + t[:, None] * d - c
        if ((gap * gap).sum(-1) < r * r).any():
            return True
    return False


def describe(cfg: Config, torn: int = 0, largest: float | None = None) -> str:
    """The readout's line for the terms that are on ('' when none is); ``largest``: the
    largest strain now, which the tearing threshold is read against."""
    parts = []
    pairs = (("shear", cfg.shear_coeff), ("bend", cfg.bend_coeff))
    springs = [f"{name} {value:g}" for name, value in pairs if value]
    if springs:
        parts.append(" + ".join(springs) + " N/m springs")
    if cfg.tear_strain is not None:
        count = f"{torn:,} spring{'s' if torn != 1 else ''} torn"
        if tearing_off(cfg):
            parts.append(f"tearing off ({count}, kept)")
        else:
            now = "" if largest is None else f" (the largest now {_percent(largest)})"
            parts.append(f"tears past {_percent(cfg.tear_strain)} strain{now}: {count}")
    if cfg.wind_drag > 0:
        vx, vy = cfg.wind_velocity
        speed = math.hypot(vx, vy)
        if speed > 0:
            parts.append(f"wind {speed:.3g} m/s {arrow(vx, vy)} (drag {cfg.wind_drag:g} N·s/m)")
        else:
            parts.append(f"air drag {cfg.wind_drag:g} N·s/m")
    obstacles = []
    if cfg.circles:
        n = len(cfg.circles)
        obstacles.append("a ball" if n == 1 else f"{n} balls")
    if cfg.floor is not None:
        obstacles.append(f"a floor at y = {cfg.floor:.3g} m")
    if obstacles:
        parts.append(" and ".join(obstacles) + f" (friction {cfg.friction:g})")
    return " · ".join(parts)


def _percent(x: float) -> str:
    return f"{100 * x:.3g}%"


def arrow(x: float, y: float) -> str:
    """The direction the air moves, as one of eight arrows."""
    arrows = "→↗↑↖←↙↓↘"
    return arrows[round(math.atan2(y, x) / (math.pi / 4)) % 8]
