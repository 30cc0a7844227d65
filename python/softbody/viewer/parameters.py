"""What each Config field means, in words and units, for the command line's help and
the lab bench's parameter panel (no Qt). Kept beside the viewer rather than in Config,
whose comments are for programmers; a test checks every field has an entry."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Parameter:
    meaning: str
    unit: str = ""  # '' for a count, a flag or a choice


PARAMETERS: dict[str, Parameter] = {
    "rows": Parameter("points down the cloth"),
    "cols": Parameter("points across the cloth"),
    "spacing": Parameter("distance between neighbouring points at the start", "m"),
    "spring_coeff": Parameter("stiffness of each spring between neighbours", "N/m"),
    "rest_length": Parameter("length at which a spring pulls with no force", "m"),
    "damping_coeff": Parameter("drag on each point's velocity (the air at rest)", "N·s/m"),
    "mass": Parameter("mass of each point", "kg"),
    "gravity": Parameter("gravitational acceleration, downward", "m/s²"),
    "gravity_enabled": Parameter("gravity on at the start (G switches it)"),
    "external_magnitude": Parameter(
        "largest random force on each point, new every step (W switches it)", "N"
    ),
    "dt": Parameter("time step of the integrator", "s"),
    "pin": Parameter("which points are held fixed at the start"),
    "seed": Parameter("seed of the random force's stream"),
    "shear_coeff": Parameter(
        "stiffness of the diagonal springs of every cell (0: none); they keep cells from buckling",
        "N/m",
    ),
    "bend_coeff": Parameter(
        "stiffness of the springs to the second neighbour along rows and columns (0: none)",
        "N/m",
    ),
    "tear_strain": Parameter(
        "a spring stretched past this strain (length/rest - 1) tears for good (unset: never)"
    ),
    "wind_velocity": Parameter("velocity of the steady wind, x and y", "m/s"),
    "wind_drag": Parameter("drag pulling each point toward the wind's velocity", "N·s/m"),
    "floor": Parameter("height of a floor the cloth rests on (unset: none)", "m"),
    "circles": Parameter("a fixed ball: centre x, y and radius", "m"),
    "friction": Parameter("share of its motion a point loses on touching an obstacle, 0 to 1"),
}


def describe(name: str) -> str:
    """'stiffness of each spring between neighbours, N/m'."""
    p = PARAMETERS[name]
    return f"{p.meaning}, {p.unit}" if p.unit else p.meaning
