"""The explicit step's stability rule: which configurations diverge, and what to change.
Used by the facade's divergence error, the viewer and the command line.

The integrator, p' = p + v dt + a dt^2 / 2 with v' = (p' - p) / dt, applied to one
point of stiffness K and damping c (a = -(K p + c v) / m), maps (p, v) by a matrix of
determinant 1 - c dt / (2m) and trace 2 - K dt^2 / (2m) - c dt / (2m). Its eigenvalues
stay inside the unit circle exactly when

    K dt^2 / (2m)  +  c dt / m  <  4.

A point of the cloth feels up to K = 8 spring_coeff: 4 along each axis from the
springs in line (the checkerboard mode), and as much again across them once springs
are stretched to many times their rest length. Below the limit with K = 4
spring_coeff a relaxed grid is stable; above it with K = 8 spring_coeff nothing is.
Shear and bend springs add to K the same way (each of a point's four springs of a
family at most 2 coeff): K = 8 (spring_coeff + shear_coeff + bend_coeff). Wind drag
acts on each point's velocity as damping does: c = damping_coeff + wind_drag.
A grabbed point adds the mouse spring's stiffness to its own.
"""

from __future__ import annotations

from .config import Config

STABILITY_LIMIT = 4.0
SPRING_STIFFNESS_PER_POINT = 8.0  # K = this * spring_coeff, the stretched-cloth bound


def point_stiffness(cfg: Config) -> float:
    """K of the stretched-cloth bound: 8 (spring_coeff + shear_coeff + bend_coeff)."""
    return SPRING_STIFFNESS_PER_POINT * (cfg.spring_coeff + cfg.shear_coeff + cfg.bend_coeff)


def spring_term(cfg: Config, extra_stiffness: float = 0.0) -> float:
    """K dt^2 / (2m) with K = point_stiffness + extra_stiffness."""
    k = point_stiffness(cfg) + extra_stiffness
    return k * cfg.dt * cfg.dt / (2.0 * cfg.mass)


def damping_term(cfg: Config) -> float:
    """c dt / m, c = damping_coeff + wind_drag."""
    return (cfg.damping_coeff + cfg.wind_drag) * cfg.dt / cfg.mass


def max_grab_stiffness(cfg: Config) -> float:
    """The mouse spring that alone reaches the limit: k·dt²/(2·mass) = 4."""
    return 2.0 * STABILITY_LIMIT * cfg.mass / (cfg.dt * cfg.dt)


def divergence_advice(cfg: Config, grab_stiffness: float = 0.0) -> str:
    """Which term of the stability condition is too large, and what lowers it."""
    s = spring_term(cfg)
    d = damping_term(cfg)
    g = grab_stiffness * cfg.dt * cfg.dt / (2.0 * cfg.mass)
    total = s + d + g
    if total < STABILITY_LIMIT:
        return (
            f"the stability sum K·dt²/(2·mass) + damping_coeff·dt/mass is {total:.3g} < "
            f"{STABILITY_LIMIT:g}, so a force far larger than the springs' (a pull or the random "
            "force) must have done it: lower it, or raise mass"
        )
    extras = cfg.shear_coeff or cfg.bend_coeff
    springs = "(spring_coeff + shear_coeff + bend_coeff)" if extras else "spring_coeff"
    fix_springs = "spring_coeff, shear_coeff, bend_coeff" if extras else "spring_coeff"
    damping = "(damping_coeff + wind_drag)" if cfg.wind_drag else "damping_coeff"
    fix_damping = "damping_coeff, wind_drag" if cfg.wind_drag else "damping_coeff"
    largest = max(
        (s, f"8·{springs}·dt²/(2·mass) = {s:.3g}", f"lower {fix_springs} or dt, or raise mass"),
        (d, f"{damping}·dt/mass = {d:.3g}", f"lower {fix_damping} or dt, or raise mass"),
        (g, f"k_grab·dt²/(2·mass) = {g:.3g}", "lower the grab stiffness or dt, or raise mass"),
    )
    _, term, fix = largest
    return (
        f"{term} brings the stability sum to {total:.3g} >= {STABILITY_LIMIT:g}, "
        f"the integrator's limit: {fix}"
    )


def stability_warning(cfg: Config) -> str | None:
    """A sentence when the configuration is past the limit before anything is pulled."""
    if spring_term(cfg) / 2.0 + damping_term(cfg) >= STABILITY_LIMIT:
        return f"this configuration diverges: {divergence_advice(cfg)}"
    return None
