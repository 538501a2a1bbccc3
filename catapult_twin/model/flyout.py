"""The UAV's climb-out after separation: a point mass in the vertical plane along the azimuth.

docs/model.md §15, "The climb-out after separation (beyond the paper)", gives every equation. The
state is ``(x, h, v, gamma, w_thrust, w_drag)``: downrange horizontal distance x and height h
(m, both from the UAV's position at release, the trolley at s = 0), airspeed v (m/s; still
air, so also the speed over the ground), flight-path angle gamma (rad), then the work of the
thrust and of the drag so far (J, quadratures for the energy balance). One derivative,
``rates``, serves every path:

- ``FlyoutStepper``: fixed RK4 steps for the real-time twin (a step costs ~5 µs interpreted,
  ``bench/bench_flyout.py``);
- ``fly_out``: the offline flight (scipy's DOP853 with events) and its ``FlyoutResult``;
- ``steepest_climb``: the steepest steady climb, for the configuration check.

The thrust is the launch's propeller law (``dynamics.propeller_thrust``); lift and drag come
from the polar C_D = C_D0 + k C_L^2; the climb law follows a commanded flight-path angle with a
first-order response as long as the lift it needs stays within C_L,max.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from .constants import GRAVITY, HALF_PI
from .dynamics import propeller_thrust
from .integrators import rk4_step
from .params import CatapultParams
from .results import FLYOUT_FIELDS, LaunchResult, Separation
from .stepper import locate_event

#: Airspeed below which the point-mass model is not used as it stands, m/s: the turn rate
#: (L - W cos gamma) / (m v) and the lift coefficient L / (q S) divide by v and q. Below it they
#: are taken at this speed (a fly-out with thrust never gets there; a stalled glider may pass it).
MIN_AIRSPEED = 0.5

#: Offline integration tolerances (DOP853): relative, and absolute per state entry (m, m, m/s,
#: rad, J, J). Measured against an independent solution at rtol 1e-12 (test_flyout): heights
#: within 5e-11 m where the stall limit switches in and out (6e-8 m at rtol 1e-9, 3e-9 m at
#: 1e-10), in 3-7 ms a 20 s fly-out, no more than at 1e-9 (fewer rejected steps at the kinks).
RTOL = 1.0e-11
ATOL = (1.0e-10, 1.0e-10, 1.0e-11, 1.0e-13, 1.0e-6, 1.0e-6)

#: Speeds searched for the steepest steady climb, as multiples of the 1 g stall speed: from it
#: to well beyond any climb speed (the thrust vanishes at the zero-thrust speed anyway).
_CLIMB_SEARCH = (1.0, 6.0)
_CLIMB_GRID = 200
#: Fixed-point passes for gamma at one speed: each shrinks the error by ~2 k W sin(gamma) / (q S) < 0.1.
_FIXED_POINT_PASSES = 6

#: Names of the state's entries, in order.
STATE_FIELDS = ("x", "h", "v", "gamma", "w_thrust", "w_drag")


class FlyoutCoefficients(NamedTuple):
    """Per-configuration constants of the climb-out, SI."""

    mass: float  #: UAV mass M, kg
    weight: float  #: W = M g, N
    g: float  #: m/s^2
    half_rho_s: float  #: rho S / 2, kg/m
    cd0: float  #: C_D0, -
    k: float  #: induced-drag factor, -
    cl_max: float  #: C_L,max, -
    static_thrust: float  #: T0, N
    inv_zero_thrust_speed: float  #: 1 / (J0 f D), s/m (0: no thrust)
    gamma_c: float  #: commanded flight-path angle, rad
    inv_tau: float  #: 1 / climb-law time constant, 1/s
    stall_speed: float  #: 1 g stall speed sqrt(2 W / (rho S C_L,max)), m/s
    ground: float  #: the ground's height h, m (-release_height)


def coefficients(p: CatapultParams) -> FlyoutCoefficients:
    """The climb-out's coefficients of ``p``."""
    half_rho_s = 0.5 * p.environment.air_density * p.wing_area
    weight = p.uav.mass * GRAVITY
    v0 = p.zero_thrust_speed
    return FlyoutCoefficients(
        mass=float(p.uav.mass),
        weight=weight,
        g=GRAVITY,
        half_rho_s=half_rho_s,
        cd0=float(p.uav.cd0),
        k=float(p.uav.induced_drag),
        cl_max=float(p.uav.max_lift_coefficient),
        static_thrust=p.static_thrust,
        inv_zero_thrust_speed=1.0 / v0 if v0 > 0.0 else 0.0,
        gamma_c=math.radians(p.flyout.climb_angle_deg),
        inv_tau=1.0 / p.flyout.response_time,
        stall_speed=math.sqrt(weight / (half_rho_s * p.uav.max_lift_coefficient)),
        ground=-float(p.flyout.release_height),
    )


def derive(y, c: FlyoutCoefficients):
    """``(rates, (lift N, drag N, thrust N, C_L, stalled, C_L asked))`` at state ``y`` (reads y[2], y[3]).

    The climb law asks d(gamma)/dt = (gamma_c - gamma) / tau; the lift that needs is
    L_req = M v d(gamma)/dt + W cos gamma. Within +-q S C_L,max it is flown; beyond, the lift
    is held at the limit and gamma turns as that lift allows. ``stalled``: held at +C_L,max
    while below the 1 g stall speed (the wing cannot carry the weight at any angle of attack).
    """
    v, gamma = y[2], y[3]
    cos_g, sin_g = math.cos(gamma), math.sin(gamma)
    v_eff = v if v > MIN_AIRSPEED else MIN_AIRSPEED
    q_s = c.half_rho_s * v_eff * v_eff
    gamma_rate = (c.gamma_c - gamma) * c.inv_tau
    lift = asked = c.mass * v_eff * gamma_rate + c.weight * cos_g
    lift_max = q_s * c.cl_max
    stalled = False
    if lift > lift_max:
        lift = lift_max
        gamma_rate = (lift - c.weight * cos_g) / (c.mass * v_eff)
        stalled = v < c.stall_speed
    elif lift < -lift_max:
        lift = -lift_max
        gamma_rate = (lift - c.weight * cos_g) / (c.mass * v_eff)
    cl = lift / q_s
    drag = q_s * (c.cd0 + c.k * cl * cl)
    thrust = propeller_thrust(v, c.static_thrust, c.inv_zero_thrust_speed)
    dv = (thrust - drag) / c.mass - c.g * sin_g
    return (v * cos_g, v * sin_g, dv, gamma_rate, thrust * v, drag * v), (lift, drag, thrust, cl, stalled, asked / q_s)


def rates(y, c: FlyoutCoefficients) -> tuple:
    """d(state)/dt of the climb-out (docs/model.md §15, eqs. 15.1-15.6)."""
    return derive(y, c)[0]


@dataclass(frozen=True)
class FlightState:
    """The UAV in its climb-out, SI. x and h are from the UAV's position at release (trolley at s = 0)."""

    t: float  #: time after separation, s
    x: float  #: downrange horizontal distance along the azimuth, m
    h: float  #: height, m (positive up)
    v: float  #: airspeed (= ground speed, still air), m/s
    gamma: float  #: flight-path angle above the horizontal, rad
    stalled: bool  #: the stall condition holds now (held at C_L,max below the 1 g stall speed)
    on_ground: bool = False  #: reached the ground (h = -flyout.release_height); the flight has ended
    lift_coefficient: float = math.nan  #: C_L flown, -
    w_thrust: float = 0.0  #: thrust work since separation, J
    w_drag: float = 0.0  #: drag work since separation, J

    @property
    def climb_rate(self) -> float:
        """dh/dt = v sin gamma, m/s."""
        return self.v * math.sin(self.gamma)

    @property
    def ground_speed(self) -> float:
        """dx/dt = v cos gamma, m/s."""
        return self.v * math.cos(self.gamma)


def _state(t: float, y, info, on_ground: bool = False) -> FlightState:
    return FlightState(t, y[0], y[1], y[2], y[3], info[4], on_ground, info[3], y[4], y[5])


def start(params: CatapultParams, separation: Separation) -> tuple:
    """The state vector at separation: x = s cos phi, h = s sin phi, v = launch speed, gamma = phi."""
    phi = params.elevation
    return (separation.s * math.cos(phi), separation.s * math.sin(phi), separation.v, phi, 0.0, 0.0)


def initial_state(params: CatapultParams, separation: Separation) -> FlightState:
    """The FlightState at separation (t = 0): the UAV leaves the guides along them at the launch speed."""
    y = start(params, separation)
    return _state(0.0, y, derive(y, coefficients(params))[1])


class FlyoutStepper:
    """The climb-out in fixed RK4 steps of ``dt`` s (the real-time twin's), from ``separation``.

    ``step()`` advances by dt and returns the new ``state``; it goes on for as long as it is
    called (the caller stops at ``flyout.duration``). Reaching the ground is located inside the
    step (Illinois on h); from then on the UAV rests there (v = 0) and ``ground_contact`` holds
    the state at contact.
    """

    def __init__(self, params: CatapultParams, separation: Separation, dt: float | None = None):
        self.params = params
        self.dt = params.solver.dt if dt is None else float(dt)
        self.c = coefficients(params)
        self.y = start(params, separation)
        self.t = 0.0
        self._steps = 0  # t = steps * dt, no drift from adding dt
        self._k1, info = derive(self.y, self.c)
        self.state = _state(0.0, self.y, info)
        self.stall_time: float | None = 0.0 if info[4] else None  #: first time stalled, s after separation
        self.ground_contact: FlightState | None = None
        c = self.c
        self._f = lambda y: derive(y, c)[0]

    def step(self) -> FlightState:
        """Advance by dt, s; the state at the new time."""
        self._steps += 1
        if self.ground_contact is not None:
            self.t = self._steps * self.dt
            self.state = FlightState(self.t, self.y[0], self.y[1], 0.0, 0.0, False, True, math.nan, self.y[4], self.y[5])
            return self.state
        y_new = rk4_step(self._f, self.y, self.dt, self._k1, 4)
        if y_new[1] <= self.c.ground:
            return self._touch_down(y_new)
        self.y = y_new
        self.t = self._steps * self.dt
        self._k1, info = derive(y_new, self.c)
        if info[4] and self.stall_time is None:
            self.stall_time = self.t
        self.state = _state(self.t, y_new, info)
        return self.state

    def _touch_down(self, y_new) -> FlightState:
        f, c, h = self._f, self.c, self.dt
        tau, y_g = locate_event(
            lambda y0, tau: rk4_step(f, y0, tau, None, 4), lambda yy: yy[1] - c.ground, self.y, h, self.y[1] - c.ground, y_new[1] - c.ground, y_new
        )
        info = derive(y_g, c)[1]
        if info[4] and self.stall_time is None:
            self.stall_time = self.t + tau
        self.ground_contact = _state(self.t + tau, y_g, info, on_ground=True)
        self.y = y_g
        self.t = self._steps * h
        self.state = FlightState(self.t, y_g[0], y_g[1], 0.0, 0.0, False, True, math.nan, y_g[4], y_g[5])
        return self.state


@dataclass(frozen=True)
class FlyoutResult:
    """Whether it flies: the climb-out's outcome, SI (heights from the separation point: the
    UAV's height where it left the trolley, at the front of the guides)."""

    duration: float  #: time flown, s (shorter than asked when it reached the ground)
    min_height: float  #: lowest height above the separation point (the sink; <= 0, negative = below), m
    check_height: float  #: height above the separation point at flyout.check_time, m (NaN: not flown that long)
    check_climb_rate: float  #: climb rate v sin gamma at flyout.check_time, m/s (NaN: as check_height)
    check_speed: float  #: airspeed at flyout.check_time, m/s (NaN: as check_height)
    stalled: bool  #: the stall condition held at some time (docs/model.md eq. 15.10)
    stall_time: float  #: first time stalled, s after separation (NaN: never)
    ground_time: float  #: when it reached the ground, s after separation (NaN: never)
    energy_balance_rel: float  #: (thrust work - drag work - change of M v^2/2 + M g h) / thrust work, - (NaN: no thrust)
    final: FlightState  #: the state at the end


def _at(sol, t: float, c: FlyoutCoefficients) -> FlightState:
    y = tuple(float(a) for a in sol(t))
    return _state(t, y, derive(y, c)[1])


def fly_out(params: CatapultParams, separation: Separation, duration: float | None = None) -> FlyoutResult:
    """The climb-out from ``separation`` for ``duration`` s (default ``flyout.duration``, must be > 0).

    scipy's DOP853 at ``RTOL`` on ``rates``, with events: the ground (the flight ends), the
    stall's onset and the lowest points of the path (gamma passing 0 upwards). A stall is an
    outcome (``stalled``), never an error.
    """
    from scipy.integrate import solve_ivp

    duration = params.flyout.duration if duration is None else float(duration)
    if not duration > 0.0:
        raise ValueError(f"duration = {duration!r} s: must be > 0 (flyout.duration 0 = no fly-out)")
    c = coefficients(params)
    y0 = start(params, separation)

    def f(_t, y):
        return derive(y, c)[0]

    def ground(_t, y):
        return y[1] - c.ground

    ground.terminal, ground.direction = True, -1.0

    def stall(_t, y):
        # > 0 exactly when stalled: the climb law asks more than C_L,max and v is below the stall speed
        return min(derive(y, c)[1][5] - c.cl_max, c.stall_speed - y[2])

    stall.direction = 1.0

    def lowest(_t, y):
        return y[3]

    lowest.direction = 1.0

    sol = solve_ivp(
        f, (0.0, duration), y0, method="DOP853", rtol=RTOL, atol=np.array(ATOL), events=(ground, stall, lowest), dense_output=True
    )
    if sol.status < 0:
        raise RuntimeError(f"fly-out integration failed: {sol.message}")
    t_end, y_end = float(sol.t[-1]), sol.y[:, -1]
    hit = sol.t_events[0].size > 0
    if hit:  # the event's own state: exactly on the ground
        t_end, y_end = float(sol.t_events[0][0]), sol.y_events[0][0]
    y_end = tuple(float(a) for a in y_end)
    info0 = derive(y0, c)[1]
    stall_times = ([0.0] if info0[4] else []) + [float(t) for t in sol.t_events[1]]
    h0 = y0[1]
    lows = [h0, float(y_end[1]), *(float(y[1]) for y in sol.y_events[2])]
    nan = math.nan
    check = params.flyout.check_time
    at_check = _at(sol.sol, check, c) if check <= t_end else None
    final = _state(t_end, y_end, derive(y_end, c)[1], on_ground=hit)
    m = c.mass
    energy = 0.5 * m * (final.v**2 - y0[2] ** 2) + m * c.g * (final.h - h0)
    return FlyoutResult(
        duration=t_end,
        min_height=min(lows) - h0,
        check_height=at_check.h - h0 if at_check else nan,
        check_climb_rate=at_check.climb_rate if at_check else nan,
        check_speed=at_check.v if at_check else nan,
        stalled=bool(stall_times),
        stall_time=float(stall_times[0]) if stall_times else nan,
        ground_time=t_end if hit else nan,
        energy_balance_rel=(final.w_thrust - final.w_drag - energy) / final.w_thrust if final.w_thrust != 0.0 else nan,
        final=final,
    )


def result_fields(r: FlyoutResult) -> dict[str, float]:
    """The LaunchResult's ``flyout_*`` fields (``results.FLYOUT_FIELDS``) of a fly-out."""
    return {
        "flyout_min_height": r.min_height,
        "flyout_check_height": r.check_height,
        "flyout_check_climb_rate": r.check_climb_rate,
        "flyout_check_speed": r.check_speed,
        "flyout_stalled": 1.0 if r.stalled else 0.0,
        "flyout_stall_time": r.stall_time,
        "flyout_ground_time": r.ground_time,
    }


def flies(params: CatapultParams, separation: Separation | None) -> bool:
    """True when a run of ``params`` with this separation has a fly-out: flyout.duration > 0
    and the UAV left the trolley moving forward."""
    return params.flyout.duration > 0.0 and separation is not None and separation.v > 0.0


def with_flyout(params: CatapultParams, result: LaunchResult, separation: Separation | None, duration: float | None = None) -> LaunchResult:
    """``result`` with its ``flyout_*`` fields from ``fly_out`` (unchanged when there is no launch)."""
    if separation is None or not separation.v > 0.0:
        return result
    return replace(result, **result_fields(fly_out(params, separation, duration)))


def batch_columns(params_list: Sequence[CatapultParams], batch) -> dict[str, np.ndarray] | None:
    """The ``flyout_*`` arrays of a finished batch (a ``BatchResult``), or None when no
    configuration has a fly-out (the batch is then left as it is, at no cost). The fly-outs
    run one after the other in this process (a few ms each)."""
    rows = [i for i, p in enumerate(params_list) if p.flyout.duration > 0.0 and batch.launch_speed[i] > 0.0]
    if not rows:
        return None
    cols = {name: np.array(getattr(batch, name), dtype=float) for name in FLYOUT_FIELDS}
    for i in rows:
        sep = Separation(float(batch.separation_time[i]), float(batch.separation_travel[i]), float(batch.launch_speed[i]), float(batch.pressure_at_separation[i]))
        for name, value in result_fields(fly_out(params_list[i], sep)).items():
            cols[name][i] = value
    return cols


def steepest_climb(params: CatapultParams) -> tuple[float, float]:
    """The steepest steady climb the UAV can hold: ``(gamma rad, airspeed m/s)``.

    Steady: L = W cos gamma <= q S C_L,max and T(v) - D(v) = W sin gamma, with
    D = q S C_D0 + k (W cos gamma)^2 / (q S). Solved for gamma at each speed on a grid from the
    1 g stall speed up (fixed-point passes: only the induced drag's cos^2 gamma couples them),
    then refined around the best one. Negative with too little thrust (the best is a glide).
    """
    from scipy.optimize import minimize_scalar

    c = coefficients(params)

    def climb(v: float) -> float:
        q_s = c.half_rho_s * v * v
        thrust = propeller_thrust(v, c.static_thrust, c.inv_zero_thrust_speed)
        cos_g, sin_g = 1.0, 0.0
        for _ in range(_FIXED_POINT_PASSES):
            sin_g = min(max((thrust - q_s * c.cd0 - c.k * (c.weight * cos_g) ** 2 / q_s) / c.weight, -1.0), 1.0)
            cos_g = math.sqrt(1.0 - sin_g * sin_g)
        # below the speed where q S C_L,max carries W cos gamma there is no steady flight
        return math.asin(sin_g) if c.weight * cos_g <= q_s * c.cl_max * (1.0 + 1e-12) else -HALF_PI

    lo, hi = (k * c.stall_speed for k in _CLIMB_SEARCH)
    grid = np.linspace(lo, hi, _CLIMB_GRID)
    values = [climb(float(v)) for v in grid]
    i = int(np.argmax(values))
    a, b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, len(grid) - 1)])
    best = minimize_scalar(lambda v: -climb(v), bounds=(a, b), method="bounded", options={"xatol": 1e-6})
    if -best.fun >= values[i]:
        return float(-best.fun), float(best.x)
    return values[i], float(grid[i])


__all__ = [
    "ATOL",
    "MIN_AIRSPEED",
    "RTOL",
    "STATE_FIELDS",
    "FlightState",
    "FlyoutCoefficients",
    "FlyoutResult",
    "FlyoutStepper",
    "batch_columns",
    "coefficients",
    "derive",
    "flies",
    "fly_out",
    "initial_state",
    "rates",
    "result_fields",
    "start",
    "steepest_climb",
    "with_flyout",
]
