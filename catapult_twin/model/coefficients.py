"""The numbers the equations use, computed once from the parameters.

A ``Coefficients`` holds floats for one configuration, or numpy arrays (one element per
configuration) for a batch: ``stack`` builds the latter. It is a named tuple so that the
compiled kernel (numba) takes it as it is.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .constants import (
    FRICTION_SIGN_VELOCITY,
    GRAVITY,
    RK4_STIFFNESS_LIMIT,
)
from .gas import minor_loss
from .geometry import cable
from .params import CatapultParams


class Coefficients(NamedTuple):
    """Per-configuration constants of the equations, SI (floats, or arrays for a batch)."""

    r: float  #: pulley radius, m
    h: float  #: attachment height, m
    start_distance: float  #: L0, m
    length0: float  #: cable length l1 + l2 at the start, m
    stroke: float  #: m
    piston_area: float  #: f_p, m^2
    receiver_volume: float  #: V_r, m^3
    dead_length: float  #: l0, m
    p0: float  #: ambient pressure, Pa
    uav_mass: float  #: M, kg
    trolley_mass: float  #: m, kg
    piston_mass: float  #: kg
    g_cos: float  #: g cos(phi), m/s^2
    g_sin: float  #: g sin(phi), m/s^2
    lift_factor: float  #: Cy rho S / 2, kg/m
    drag_factor: float  #: Cx rho S / 2, kg/m
    static_thrust: float  #: T0, N
    inv_zero_thrust_speed: float  #: 1 / (J0 f D), s/m (0 with no thrust)
    roller_friction: float  #: k_f
    bearing_friction: float  #: k_fp
    gap_area: float  #: A_g, m^2
    hydraulic_diameter: float  #: d_g = 2 sqrt(d_p delta), m
    friction_length: float  #: l_f, m
    xi_minor: float  #: xi_1 + xi_2
    substeps: int  #: RK4 substeps per step for the stiff friction mode (docs/model.md §12)
    has_leak: bool  #: any gap > 0
    #: solver.geometry == "paper" (uniform over a batch). Flags, not the option's text: a string
    #: in the tuple costs the compiled kernel reference counting on every call (measured 2.3x).
    paper_geometry: bool
    contact_separation: bool  #: solver.separation == "contact" (uniform over a batch)


def _substeps(p: CatapultParams, dt: float) -> int:
    """RK4 substeps so that lambda h of the friction sign's stiffness stays in RK4's stable range.

    Near v = 0 the friction tanh(v/eps) acts as a damper of rate
    lambda = (k_f |F_y| + k_fp F_p) / (eps m); the gas never exceeds its charge pressure
    after release (it only expands or is recompressed, minus leakage), so F_p(0) bounds it.
    The trolley alone (after separation) is the lightest, stiffest case.
    """
    f_p0 = p.receiver.charge_pressure_gauge * p.piston_area
    load = (p.trolley.roller_friction + p.pulley.bearing_friction) * f_p0 + p.trolley.roller_friction * p.trolley.mass * GRAVITY
    rate = load / (FRICTION_SIGN_VELOCITY * p.trolley.mass)
    return max(1, math.ceil(rate * dt / RK4_STIFFNESS_LIMIT))


def coefficients(p: CatapultParams, dt: float | None = None) -> Coefficients:
    """Coefficients of one configuration at the step ``dt`` (default ``p.solver.dt``), s."""
    dt = p.solver.dt if dt is None else dt
    r, h = p.pulley_radius, p.trolley.attach_height
    v0 = p.zero_thrust_speed
    gap = p.cylinder.piston_gap
    c = Coefficients(
        r=r,
        h=h,
        start_distance=p.trolley.start_distance,
        length0=float(cable(p.trolley.start_distance, r, h, p.solver.geometry).length),
        stroke=p.cylinder.stroke,
        piston_area=p.piston_area,
        receiver_volume=p.receiver.volume,
        dead_length=p.cylinder.dead_length,
        p0=p.environment.ambient_pressure,
        uav_mass=p.uav.mass,
        trolley_mass=p.trolley.mass,
        piston_mass=p.cylinder.piston_mass,
        g_cos=GRAVITY * math.cos(p.elevation),
        g_sin=GRAVITY * math.sin(p.elevation),
        lift_factor=0.5 * p.uav.lift_coefficient * p.environment.air_density * p.wing_area,
        drag_factor=0.5 * p.drag_coefficient * p.environment.air_density * p.wing_area,
        static_thrust=p.static_thrust,
        inv_zero_thrust_speed=1.0 / v0 if v0 > 0.0 else 0.0,
        roller_friction=p.trolley.roller_friction,
        bearing_friction=p.pulley.bearing_friction,
        gap_area=p.gap_area,
        hydraulic_diameter=2.0 * math.sqrt(p.cylinder.bore * gap) if gap > 0 else 1.0,
        friction_length=p.cylinder.piston_length,
        xi_minor=minor_loss(p.cylinder.labyrinth_grooves, p.cylinder.groove_width, gap),
        substeps=_substeps(p, dt),
        has_leak=gap > 0.0,
        paper_geometry=p.solver.geometry == "paper",
        contact_separation=p.solver.separation == "contact",
    )
    # One type per field (float, int, bool), whatever the parameters were given as: the
    # compiled kernel is specialised on the types, an int in a float field would recompile it.
    return Coefficients(*(_TYPES[i](v) for i, v in enumerate(c)))


_TYPES = tuple(int if n == "substeps" else bool if n in ("has_leak", "paper_geometry", "contact_separation") else float for n in Coefficients._fields)

_UNIFORM = ("paper_geometry", "contact_separation")


def stack(items: list[Coefficients]) -> Coefficients:
    """Coefficients of a batch: each numeric field an array over the configurations."""
    values = {}
    for name in Coefficients._fields:
        column = [getattr(c, name) for c in items]
        if name in _UNIFORM:
            if len(set(column)) != 1:
                raise ValueError(f"{name} must be the same for every configuration of a batch, got {sorted(set(column))}")
            values[name] = column[0]
        elif name == "has_leak":
            values[name] = any(column)
        elif name == "substeps":
            values[name] = np.asarray(column, dtype=int)
        else:
            values[name] = np.asarray(column, dtype=float)
    return Coefficients(**values)

