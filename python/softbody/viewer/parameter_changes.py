"""What the lab bench's parameter panel changes, and how (no Qt): Config fields through
``Controller.reconfigure`` (``Simulation.with_config``: the exact state carried over,
an unstable choice refused with the reason), and the switches a key also flips (gravity
on/off, the random force, pins) the way the key does.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import PIN_MODES, ConfigError
from ..contract import real_range
from .controller import Controller
from .parameters import PARAMETERS


@dataclass(frozen=True)
class Entry:
    """One row of the panel: its name, title, kind and allowed range."""

    name: str
    title: str
    kind: str  # 'float', 'bool' or 'list'
    limits: tuple = ()
    tip: str = ""


def _real(name: str, title: str) -> Entry:
    p = PARAMETERS.get(name)
    unit = f" ({p.unit})" if p and p.unit else ""
    return Entry(name, title + unit, "float", real_range(name), p.meaning if p else "")


#: The panel's rows. wind_x/wind_y are wind_velocity's components; tear_strain 0 is off.
ENTRIES = (
    _real("spring_coeff", "spring_coeff"),
    _real("damping_coeff", "damping_coeff"),
    _real("mass", "mass"),
    _real("dt", "dt"),
    _real("gravity", "gravity"),
    Entry("gravity_enabled", "gravity on", "bool", tip="G switches it too"),
    _real("external_magnitude", "random force"),
    Entry("wind_x", "wind x (m/s)", "float", (-1e9, 1e9), "the steady wind's velocity, x"),
    Entry("wind_y", "wind y (m/s)", "float", (-1e9, 1e9), "the steady wind's velocity, y"),
    _real("wind_drag", "wind drag"),
    Entry("pin", "pins", "list", PIN_MODES, "which points are held (P steps them)"),
    Entry(
        "tear_strain",
        "tearing past strain (0: off)",
        "float",
        (0.0, real_range("tear_strain")[1]),
        "a spring stretched past this strain tears for good",
    ),
)
ENTRY = {e.name: e for e in ENTRIES}


def current(ctl: Controller) -> dict[str, object]:
    """The panel's values for the running simulation."""
    sim, cfg = ctl.sim, ctl.sim.config
    tear = cfg.tear_strain
    return {
        "spring_coeff": cfg.spring_coeff,
        "damping_coeff": cfg.damping_coeff,
        "mass": cfg.mass,
        "dt": cfg.dt,
        "gravity": cfg.gravity,
        "gravity_enabled": sim.gravity_enabled,
        "external_magnitude": sim.external_magnitude,
        "wind_x": cfg.wind_velocity[0],
        "wind_y": cfg.wind_velocity[1],
        "wind_drag": cfg.wind_drag,
        "pin": ctl.pin_label if ctl.pin_label in PIN_MODES else "none",
        "tear_strain": 0.0 if tear is None or tear >= 1e6 else tear,
    }


def apply(ctl: Controller, name: str, value: object) -> bool:
    """Change one entry on the running simulation; False, with the reason in
    ``ctl.message``, where it is refused (unstable, or out of range)."""
    if name not in ENTRY:
        raise KeyError(f"{name!r} is no entry of the parameter panel: {', '.join(ENTRY)}")
    sim, cfg = ctl.sim, ctl.sim.config
    if name == "gravity_enabled":
        if bool(value) != sim.gravity_enabled:
            ctl.toggle_gravity()
        return True
    if name == "pin":
        ctl.set_pin_mode(str(value))
        return True
    if name == "external_magnitude":  # the random force W switches, set live as W does
        try:
            force = float(cfg.replace(external_magnitude=value).external_magnitude)
        except ConfigError as exc:
            ctl.notify(f"not changed: {exc}", seconds=8.0)
            return False
        ctl.wind = force or ctl.wind
        sim.external_magnitude = force
        ctl.notify(f"random force up to {force:g} N per point" if force else "random force off")
        return True
    if name in ("wind_x", "wind_y"):
        vx, vy = cfg.wind_velocity
        velocity = (float(value), vy) if name == "wind_x" else (vx, float(value))
        what = f"wind velocity {velocity[0]:g}, {velocity[1]:g} m/s"
        return ctl.reconfigure(what, wind_velocity=velocity)
    if name == "tear_strain":
        strain = None if not value else value
        what = "tearing off" if strain is None else f"springs tear past {100 * float(value):.3g}%"
        return ctl.reconfigure(what, tear_strain=strain)
    return ctl.reconfigure(f"{name} = {value:g}", **{name: value})
