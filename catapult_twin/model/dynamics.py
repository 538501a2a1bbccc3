"""Forces and equations of motion (docs/model.md §6-§8, paper eqs. 7-13, 21), one derivative per phase.

The state is the tuple ``(s, v, p, T, leaked, w_gas, w_thrust, w_friction, w_drag, w_gravity)``:
trolley travel s (m) and speed v (m/s), gas pressure p (Pa, absolute) and temperature T (K),
then quadratures for the report: leaked air mass (kg) and the work of the gas, thrust,
friction, drag and gravity (J). Every function is pure; ``compiled.py`` compiles this module
with numba (``backend.variant``), so what is here is all the kernel knows.
"""

from __future__ import annotations

from typing import NamedTuple

from . import backend
from . import gas as _gas
from . import geometry as _geometry
from .coefficients import Coefficients
from .constants import FRICTION_SIGN_VELOCITY, GAS_CONSTANT

_settings = backend.preset(globals(), xp=backend.SCALAR, jit=backend.identity, geometry=_geometry, gas=_gas)
xp, jit, geometry, gas = _settings["xp"], _settings["jit"], _settings["geometry"], _settings["gas"]

#: Names of the state's entries, in order.
STATE_FIELDS = ("s", "v", "p", "T", "leaked", "w_gas", "w_thrust", "w_friction", "w_drag", "w_gravity")
N_STATE = len(STATE_FIELDS)
#: The derivative reads only (s, v, p, T); the rest are quadratures.
N_DYNAMIC = 4


class Derived(NamedTuple):
    """Everything the model knows at one state, SI."""

    s: float  #: trolley travel, m
    v: float  #: trolley speed, m/s
    a: float  #: trolley acceleration, m/s^2
    x: float  #: paper coordinate L0 - s, m
    beta: float  #: cable angle from vertical, rad
    x_p: float  #: piston travel, m
    v_p: float  #: piston speed, m/s
    a_p: float  #: piston acceleration, m/s^2
    p: float  #: gas pressure, Pa absolute
    T: float  #: gas temperature, K
    air_mass: float  #: air in the system, kg
    mdot: float  #: leak rate out, kg/s
    f_p: float  #: cable force from the gas max(p - p0, 0) f_p, N (0: slack cable)
    tension: float  #: cable tension F_p - m_pist a_p, N
    lift: float  #: UAV lift, N
    drag: float  #: UAV drag, N
    thrust: float  #: propeller thrust, N
    friction: float  #: roller + bearing friction (signed with v), N
    normal_load: float  #: guide normal load F_y, N
    uav_accel: float  #: acceleration the UAV alone would have, m/s^2
    separation_margin: float  #: event function: contact force / M (contact) or a (paper), m/s^2


@jit
def propeller_thrust(v, static_thrust, inv_zero_thrust_speed):
    """Propeller thrust T = T0 max(1 - v / (J0 f D), 0), N, at airspeed ``v`` m/s (paper eq. 21 with
    the zero-thrust speed J0 f D; ``inv_zero_thrust_speed`` = 1 / (J0 f D), s/m, 0 with no propeller).
    The one definition: the launch (``_forces``) and the climb-out (``flyout``) both call it."""
    return static_thrust * xp.maximum(1.0 - v * inv_zero_thrust_speed, 0.0)


@jit
def _forces(y, c, attached, cable_intact):
    """The forces and rates at state ``y`` (the one body of ``rates`` and ``derive``)."""
    s, v, p, temp = y[0], y[1], y[2], y[3]
    x = c.start_distance - s
    cab = geometry.cable_paper(x, c.r, c.h) if c.paper_geometry else geometry.cable_exact(x, c.r, c.h)
    sin_b, cos_b = cab.sin_beta, cab.cos_beta
    dbeta_ds = -cab.dbeta_dx
    x_p = c.length0 - cab.length
    v_p = v * sin_b * cable_intact

    # The cable pulls, never pushes: below ambient (late in a leaking run) the gas would pull
    # the piston back and the cable push the trolley; it goes slack instead, tension 0, while
    # the piston still follows the cable's geometry (docs/model.md eq. 7.1, a first approximation).
    f_p = xp.maximum(p - c.p0, 0.0) * c.piston_area * cable_intact
    uav = attached * c.uav_mass
    m_sum = c.trolley_mass + uav
    vv = v * v
    lift = attached * c.lift_factor * vv
    load = xp.maximum(uav * c.g_cos - lift, 0.0)  # C of eq. 10 (erratum: cos phi), 0 once lifting
    normal = f_p * cos_b + c.trolley_mass * c.g_cos + load
    # Bearing load k_fp |F_p| (docs/model.md eq. 7.5): F_p >= 0 here, the magnitude kept for clarity.
    friction = (c.roller_friction * xp.abs(normal) + c.bearing_friction * xp.abs(f_p)) * xp.tanh(v / FRICTION_SIGN_VELOCITY)
    drag = attached * c.drag_factor * v * xp.abs(v)
    thrust = attached * propeller_thrust(v, c.static_thrust, c.inv_zero_thrust_speed)
    gravity = m_sum * c.g_sin
    # Piston mass (docs/model.md eq. 7.10): (M_sum + m_pist sin^2 b) a + m_pist sin b cos b b' v^2 = F.
    centripetal = c.piston_mass * sin_b * cos_b * dbeta_ds * vv
    accel = (f_p * sin_b + thrust - drag - friction - gravity - centripetal) / (m_sum + c.piston_mass * sin_b * sin_b)

    volume = c.receiver_volume + (c.dead_length + x_p) * c.piston_area
    if c.has_leak:
        mdot = gas.leak_rate(p, temp, c.p0, GAS_CONSTANT, c.gap_area, c.hydraulic_diameter, c.friction_length, c.xi_minor)
    else:
        mdot = 0.0 * p
    dp, dtemp = gas.gas_rates(p, temp, volume, c.piston_area * v_p, mdot, GAS_CONSTANT)
    out = (v, accel, dp, dtemp, mdot, f_p * v_p, thrust * v, friction * v, drag * v, gravity * v)
    return out, (x, cab.beta, sin_b, cos_b, dbeta_ds, x_p, v_p, f_p, lift, drag, thrust, friction, normal, volume, mdot)


@jit
def rates(y, c, attached, cable_intact=1.0):
    """d(state)/dt in a phase: ``attached`` 1.0 while the UAV rides the trolley, 0.0 for the
    trolley alone; ``cable_intact`` 0.0 models a parted cable (fault injection: no gas force
    reaches the trolley and the piston rests against its end stop, so the gas volume stays)."""
    return _forces(y, c, attached, cable_intact)[0]


@jit
def derive(y, c, attached, cable_intact=1.0):
    """``(rates, Derived)``: the derivative and every derived quantity at ``y`` (as ``rates``)."""
    out, (x, beta, sin_b, cos_b, dbeta_ds, x_p, v_p, f_p, lift, drag, thrust, friction, normal, volume, mdot) = _forces(
        y, c, attached, cable_intact
    )
    v, accel, p, temp = y[1], out[1], y[2], y[3]
    a_p = accel * sin_b + v * v * cos_b * dbeta_ds
    uav_accel = (thrust - drag) / c.uav_mass - c.g_sin
    margin = accel - uav_accel if c.contact_separation else accel
    derived = Derived(
        y[0], v, accel, x, beta, x_p, v_p, a_p, p, temp, p * volume / (GAS_CONSTANT * temp), mdot, f_p,
        f_p - c.piston_mass * a_p, lift, drag, thrust, friction, normal, uav_accel, margin,
    )  # fmt: skip  (positional, in the Derived field order)
    return out, derived


def evaluate(y, c: Coefficients, attached, full: bool = False, cable_intact=1.0):
    """State derivative (with ``full``: ``(rates, Derived)``) in a phase; see ``rates``, ``derive``."""
    return derive(y, c, attached, cable_intact) if full else _forces(y, c, attached, cable_intact)[0]


def attached_rates(y, c: Coefficients):
    """d(state)/dt while the UAV rides the trolley (M_sum = M + m)."""
    return rates(y, c, 1.0)


def free_rates(y, c: Coefficients):
    """d(state)/dt of the trolley alone after separation (M_sum = m, no lift, drag or thrust)."""
    return rates(y, c, 0.0)


def separation_margin(y, c: Coefficients):
    """Event function of separation (docs/model.md §8), m/s^2: the UAV leaves when it is <= 0.

    contact: a - a_uav (the contact force over M); paper: a.
    """
    return derive(y, c, 1.0)[1].separation_margin
