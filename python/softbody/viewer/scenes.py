"""Demo scenes: a Config built around the grid the user asked for, and the script a
recording plays (``softbody view|record|trace --scene NAME``). No Qt.

curtain: a curtain pinned along its top hangs over a ball, with shear and bend
springs and tearing on; its rod lets go, it falls onto the ball, which tears it, and
the pieces fall to the floor. The options given on the command line win over the
scene's values; the ball and floor follow the grid's size.

The parameters are stable with room to spare (8 (spring + shear + bend)·dt²/(2·mass)
= 0.78 against the integrator's limit 4, at any size) and chosen so the hanging
curtain's top springs (strain 0.26 at most while it settles, 0.17 once it hangs still)
stay below the tearing threshold, 0.3, so the rod holds it for as long as it is
pinned, while the ball, carrying the falling curtain on an eighth of its width,
stretches the springs around it past the threshold.
"""

from __future__ import annotations

import math

from .. import Config, ConfigError

SCENES = ("curtain",)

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
    return scene if scene is not None else "demo"
