"""Fixed-step stepper of one launch: the real-time loop's physics and the offline run's.

``LaunchStepper.step()`` advances by exactly ``dt`` (with RK4 substeps where the friction
mode is stiff) and returns a ``Sample`` with every derived quantity. Separation is located
inside the step (Illinois root finding on the event function, then the rest of the step
in the new phase), so neither the launch speed nor the energy balance depends on where
the step boundaries fall.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .coefficients import Coefficients, coefficients
from .constants import GRAVITY, SETTLE_ACCEL, SETTLE_SPEED, SETTLE_WINDOW
from .dynamics import N_DYNAMIC, Derived, derive, rates
from .integrators import METHODS
from .params import CatapultParams
from .results import CableBreak, EndStop, LaunchResult, PhysicsFaults, RearStop, Separation, outcome, speed_margin

#: Phases of the physics (the node's state machine wraps them).
ATTACHED, FREE, SETTLED = "attached", "free", "settled"

#: Separation instant tolerance, s.
EVENT_TIME_TOL = 1e-10
EVENT_MAX_ITER = 60


class Sample(NamedTuple):
    """The model at one instant."""

    t: float  #: time after release, s
    phase: str  #: attached | free | settled
    d: Derived  #: every derived quantity, SI
    leaked: float  #: leaked air mass so far, kg
    gas_work: float  #: gas work so far, J

    @property
    def attached(self) -> bool:
        """True while the UAV rides the trolley."""
        return self.phase == ATTACHED


def initial_state(p: CatapultParams) -> tuple:
    """State at lock release (docs/model.md §9): s = v = 0, p = charge (absolute), T = T0, integrals 0."""
    return (0.0, 0.0, p.charge_pressure, p.environment.temperature, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def locate_event(advance, g, y, h, g0, g1, y1):
    """Illinois (modified regula falsi) root of g(advance(y, tau)) on (0, h].

    ``g0 > 0`` is g at tau = 0, ``g1 <= 0`` at tau = h with state ``y1``. Returns (tau, y(tau)).
    """
    lo, hi, g_lo, g_hi, y_hi = 0.0, h, g0, g1, y1
    side = 0
    for _ in range(EVENT_MAX_ITER):
        if hi - lo <= EVENT_TIME_TOL:
            break
        tau = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not lo < tau < hi:
            tau = 0.5 * (lo + hi)
        y_tau = advance(y, tau)
        g_tau = g(y_tau)
        if g_tau <= 0.0:
            hi, g_hi, y_hi = tau, g_tau, y_tau
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            lo, g_lo = tau, g_tau
            if side == 1:
                g_hi *= 0.5
            side = 1
    return hi, y_hi


class LaunchStepper:
    """One launch from lock release, advanced in fixed steps of ``dt`` seconds."""

    def __init__(self, params: CatapultParams, dt: float | None = None, faults: PhysicsFaults | None = None):
        self.params = params
        self.faults = faults or PhysicsFaults()
        self.cable_intact = 1.0
        self.cable_break: CableBreak | None = None
        self.dt = params.solver.dt if dt is None else float(dt)
        self.c: Coefficients = coefficients(params, self.dt)
        self._method = METHODS[params.solver.method]
        self.t = 0.0
        self.y = initial_state(params)
        self.phase = ATTACHED
        self.separation: Separation | None = None
        self.end_stop: EndStop | None = None
        self.rear_stop: RearStop | None = None
        self.settle_start: float | None = None
        self._window: float | None = None
        self._final: tuple | None = None  # state when the run ended (settled or rear stop)
        self.slack_time = 0.0  # s with the cable slack (gas below ambient), at the step's resolution
        self.slack_intervals = 0
        self._slack = False
        self._rates, d = derive(self.y, self.c, 1.0)
        self._peaks = Peaks()
        if d.separation_margin <= 0.0 and not self.faults.uav_hang_up:
            # The gas cannot push the trolley ahead of the UAV: it leaves at once (no launch).
            self._separate(0.0, self.y)
            self._rates, d = derive(self.y, self.c, 0.0)
        self.sample = Sample(0.0, self.phase, d, 0.0, 0.0)
        self._peaks.add(self.sample, self.phase == ATTACHED)

    # --- stepping ---------------------------------------------------------------------
    def _f(self, attached: float):
        c, cable = self.c, self.cable_intact
        return lambda y: rates(y, c, attached, cable)

    @property
    def _watch_separation(self) -> bool:
        return self.phase == ATTACHED and self.cable_intact == 1.0 and not self.faults.uav_hang_up

    @property
    def _watch_settling(self) -> bool:
        # After separation; with a fault that keeps the UAV on the trolley, from the fault on.
        return self.phase == FREE or (self.phase == ATTACHED and (self.faults.uav_hang_up or self.cable_intact == 0.0))

    def _break_cable(self, method, y, h, y_new, t0: float) -> tuple:
        """Locate s = cable_break_at inside the substep, part the cable, finish the substep."""
        s_break = self.faults.cable_break_at
        f = self._f(1.0 if self.phase == ATTACHED else 0.0)
        tau, y_b = locate_event(
            lambda y0, tau: method(f, y0, tau, None, N_DYNAMIC), lambda yy: s_break - yy[0], y, h, s_break - y[0], s_break - y_new[0], y_new
        )
        self.cable_break = CableBreak(t=t0 + tau, s=y_b[0], v=y_b[1])
        self.cable_intact = 0.0
        f = self._f(1.0 if self.phase == ATTACHED else 0.0)
        return method(f, y_b, h - tau, None, N_DYNAMIC) if h - tau > 0.0 else y_b

    def _separate(self, t: float, y: tuple) -> None:
        self.separation = Separation(t=t, s=y[0], v=y[1], p=y[2])
        self.phase = FREE

    def step(self) -> Sample:
        """Advance by dt, s; return the sample at the new time."""
        c, method = self.c, self._method
        n = int(c.substeps)
        h = self.dt / n
        y, k1 = self.y, self._rates
        for i in range(n):
            attached = self.phase == ATTACHED
            f = self._f(1.0 if attached else 0.0)
            y_new = method(f, y, h, k1, N_DYNAMIC)
            k1 = None
            if self.cable_intact == 1.0 and y_new[0] >= self.faults.cable_break_at:
                y_new = self._break_cable(method, y, h, y_new, self.t + i * h)
            elif self._watch_separation:
                k_new, d = derive(y_new, c, 1.0)
                if d.separation_margin <= 0.0:
                    g0 = derive(y, c, 1.0)[1].separation_margin
                    tau, y_sep = locate_event(
                        lambda y0, tau, f=f: method(f, y0, tau, None, N_DYNAMIC),
                        lambda yy: derive(yy, c, 1.0)[1].separation_margin,
                        y, h, g0, d.separation_margin, y_new,
                    )
                    self._separate(self.t + i * h + tau, y_sep)
                    y_new = method(self._f(0.0), y_sep, h - tau, None, N_DYNAMIC) if h - tau > 0.0 else y_sep
                elif i == n - 1:
                    k1 = k_new
            y = y_new
        self.y = y
        self.t += self.dt
        if k1 is None:
            k1, d = derive(y, c, 0.0 if self.phase != ATTACHED else 1.0, self.cable_intact)
        self._rates = k1
        self._after_step(d)
        return self.sample

    def _after_step(self, d: Derived) -> None:
        t, y = self.t, self.y
        was_settled = self.phase == SETTLED
        aboard = self.phase == ATTACHED  # the UAV's phase over this sample, before the run may end on it
        # The front end stop only: x_p < 0 (the piston's rear end) happens exactly when s < 0,
        # the trolley on its start buffer, which is the rear stop below.
        if self.end_stop is None and d.x_p > self.c.stroke:
            self.end_stop = EndStop(t=t, x_p=d.x_p, v_p=d.v_p)
        if not was_settled:
            slack = d.p < self.c.p0
            if slack:
                self.slack_time += self.dt
                self.slack_intervals += not self._slack
            self._slack = slack
        if not was_settled and y[0] < 0.0:
            # Back on the start buffer: the guides end here, so does the run (the rear stop,
            # docs/model.md §10 outcome rear_stop); the trolley is at rest there but has not settled.
            self.rear_stop = RearStop(t=t, v=d.v)
            self.phase, self._final = SETTLED, y
        elif self._watch_settling:
            if abs(d.v) < SETTLE_SPEED and abs(d.a) < SETTLE_ACCEL:
                if self._window is None:
                    self._window = t
                if t - self._window >= SETTLE_WINDOW - 1e-12:
                    self.settle_start = self._window
                    self.phase = SETTLED
                    self._final = y
            else:
                self._window = None
        self.sample = Sample(t, self.phase, d, y[4], y[5])
        if not was_settled:  # the report covers release to settling
            self._peaks.add(self.sample, aboard)

    # --- results ----------------------------------------------------------------------
    @property
    def settled(self) -> bool:
        """True once the run has ended at rest: the trolley settled (docs/model.md §9) or came back onto
        its start buffer (``rear_stop``; ``result().outcome`` tells the two apart). Stepping on
        after that changes no result."""
        return self.phase == SETTLED

    @property
    def outcome(self) -> str:
        """How the run has ended so far (``results.OUTCOMES``; not_settled while it goes on)."""
        launch = self.separation.v if self.separation is not None else math.nan
        return outcome(launch, self.end_stop is not None, self.rear_stop is not None, self.settle_start is not None)

    def result(self) -> LaunchResult:
        """The LaunchResult so far (final once settled; NaN where not yet known)."""
        return launch_result(
            self.params, self.separation, self.settle_start, self._peaks, self._final or self.y,
            self.slack_time, self.slack_intervals, self.outcome,
        )  # fmt: skip

    def run(self, t_max: float | None = None, record=None) -> LaunchResult:
        """Step until settled or ``t_max`` (default ``solver.t_max``); ``record(sample)`` per step."""
        t_max = self.params.solver.t_max if t_max is None else t_max
        steps = round(t_max / self.dt)
        for _ in range(steps):
            if self.settled:
                break
            sample = self.step()
            if record is not None:
                record(sample)
        return self.result()


class Peaks:
    """Running extrema of the LaunchResult (docs/model.md §10), updated from samples."""

    def __init__(self):
        self.launch_accel = -math.inf
        self.trolley_decel = -math.inf
        self.piston_accel = 0.0
        self.tension = -math.inf
        self.min_temperature = math.inf
        self.max_s_after = -math.inf

    def add(self, sample: Sample, attached: bool) -> None:
        """Count ``sample``; ``attached``: the UAV rode the trolley at it (the launch peaks)."""
        d = sample.d
        if attached:
            self.launch_accel = max(self.launch_accel, d.a)
        else:
            self.trolley_decel = max(self.trolley_decel, -d.a)
            self.max_s_after = max(self.max_s_after, d.s)
        self.piston_accel = max(self.piston_accel, abs(d.a_p))
        self.tension = max(self.tension, d.tension)
        self.min_temperature = min(self.min_temperature, d.T)


def launch_result(
    p: CatapultParams, sep: Separation | None, settle_start, peaks: Peaks, y: tuple,
    slack_time: float = 0.0, slack_intervals: int = 0, end: str | None = None,
) -> LaunchResult:
    """Assemble the LaunchResult from the separation event, the extrema, the final state, the
    slack-cable account and the outcome (default: from ``sep`` and ``settle_start`` alone)."""
    nan = math.nan
    m, mp, uav = p.trolley.mass, p.cylinder.piston_mass, p.uav.mass
    leaked, w_gas, w_thrust, w_fric, w_drag, w_grav = y[4:10]
    v_end = y[1]
    if sep is not None:
        ke = 0.5 * uav * sep.v**2 + 0.5 * m * v_end**2
    else:
        ke = 0.5 * (uav + m) * v_end**2
    if mp > 0.0:
        from .geometry import cable

        x = p.trolley.start_distance - y[0]
        ke += 0.5 * mp * (v_end * cable(x, p.pulley_radius, p.trolley.attach_height, p.solver.geometry).sin_beta) ** 2
    residual = w_gas + w_thrust - ke - w_fric - w_drag - w_grav
    return LaunchResult(
        launch_speed=sep.v if sep else nan,
        separation_time=sep.t if sep else nan,
        separation_travel=sep.s if sep else nan,
        braking_distance=max(peaks.max_s_after, sep.s) - sep.s if sep else nan,
        settle_time=settle_start - sep.t if sep is not None and settle_start is not None else nan,
        # undefined (NaN) when no sample had the UAV aboard: it left at release
        peak_launch_accel_g=peaks.launch_accel / GRAVITY if peaks.launch_accel > -math.inf else nan,
        peak_trolley_decel=peaks.trolley_decel if sep else nan,
        peak_piston_accel=peaks.piston_accel,
        peak_cable_tension=peaks.tension,
        pressure_at_separation=sep.p if sep else nan,
        min_temperature=peaks.min_temperature,
        leaked_air_mass=leaked,
        gas_work=w_gas,
        energy_balance_rel=residual / w_gas if w_gas != 0.0 else nan,
        propeller_diameter=p.propeller_diameter,
        engine_power=p.engine_power,
        lift_off_speed=p.lift_off_speed,
        speed_margin=speed_margin(sep.v if sep else nan, p.lift_off_speed),
        slack_cable_time=slack_time,
        slack_cable_intervals=slack_intervals,
        outcome=end if end is not None else outcome(sep.v if sep else nan, False, False, settle_start is not None),
    )
