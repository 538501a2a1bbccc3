"""An independent implementation of the launch physics (docs/model.md §3-§9) for the tests.

Written from docs/model.md, not from ``catapult_twin.model``: only the configuration's raw
values are read (``p.cylinder.bore``, never ``p.piston_area``); the geometry is the second form
of eq. 3.2, beta = atan2(x - r, H) + asin(r / R), with its derivative by hand (the model uses the
first form and eq. 3.7), the cable length eqs. 3.3-3.5 with l1 = sqrt(R^2 - r^2); the piston mass
by Newton on the piston and the trolley separately (the cable tension between them eliminated,
the derivation above eq. 7.10, not eq. 7.10 itself); the leak of eqs. 5.1-5.11. scipy's DOP853 at
rtol 1e-11 integrates it through separation (a terminal event on eq. 8.2 or 8.3) and, on
request, on through the braking until the settling criterion eq. 9.2 holds on the sampling grid.
Equations are cited as "eq. N.k" of docs/model.md below.

``solve(p)`` returns an ``IndependentRun``: the separation event, dense output of both phases
and ``sample(t)`` with every quantity the LaunchResult reports on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

G, K, GAS_R = 9.80665, 1.4, 287.3  # m/s^2 (standard), - and J/(kg K) (docs/model.md §2, constants)
MU_AIR = 1.81e-5  # Pa s (docs/model.md §2, constants; used in eq. 5.11)
RTOL, ATOL = 1e-11, 1e-12
SETTLE_SPEED, SETTLE_ACCEL, SETTLE_WINDOW = 0.05, 0.5, 0.1  # m/s, m/s^2, s: docs/model.md eq. 9.2, typed from the page
#: State: s, v, p, T, then the quadratures leaked mass and the works of gas, thrust, friction, drag, gravity.
N = 10


class Physics:
    """Right-hand sides of one configuration (docs/model.md §3-§8); parameters as the table of §2."""

    def __init__(self, p):
        self.r, self.h, self.l0 = p.pulley.diameter / 2, p.trolley.attach_height, p.trolley.start_distance
        self.area = math.pi * p.cylinder.bore**2 / 4
        self.m, self.big_m, self.m_pist = p.trolley.mass, p.uav.mass, p.cylinder.piston_mass
        self.phi = math.radians(p.launcher.elevation_deg)
        self.p0, self.rho = p.environment.ambient_pressure, p.environment.air_density
        self.t0_gas = p.environment.temperature
        self.p_charge = p.receiver.charge_pressure_gauge + p.environment.ambient_pressure
        self.v_r, self.dead = p.receiver.volume, p.cylinder.dead_length
        s_wing = p.uav.wing_area or 3.8 * self.big_m / 50  # docs/model.md §2: S scaled with M
        cy = p.uav.lift_coefficient
        self.lift_k, self.drag_k = 0.5 * cy * self.rho * s_wing, 0.5 * cy / p.uav.lift_to_drag * self.rho * s_wing
        self.k_f, self.k_fp = p.trolley.roller_friction, p.pulley.bearing_friction
        self.thrust0 = p.uav.static_thrust_ratio * self.big_m * G
        n_rev = p.uav.propeller_rpm / 60
        dia = p.uav.propeller_diameter or ((self.thrust0 / (0.1 * self.rho * n_rev**2)) ** 0.25 if self.thrust0 > 0 else 0.0)
        self.v_zero = 0.8 * n_rev * dia  # D of eq. 6.3, the zero-thrust speed J0 f D of eq. 6.4
        self.contact = p.solver.separation == "contact"
        # leak (docs/model.md §5): gap area eq. 5.1, hydraulic diameter eq. 5.2, the minor losses eqs. 5.8-5.9
        delta, bore = p.cylinder.piston_gap, p.cylinder.bore
        self.gap_area = math.pi * bore * delta
        self.d_g = 2 * math.sqrt(bore * delta) if delta > 0 else 1.0
        self.l_f = p.cylinder.piston_length
        xi_1 = 1 + 0.5
        n_lab, s_bar = p.cylinder.labyrinth_grooves, (p.cylinder.groove_width / delta if delta > 0 else 0.0)
        a0, b0 = 0.87 * (1 - math.exp(-0.047 * s_bar)), 0.60 * (1 - math.exp(-0.0347 * s_bar))
        self.xi_minor = xi_1 + n_lab * (a0 + 0.5 * b0)
        self.cable0 = self.geometry(self.l0)[1]

    def geometry(self, x):
        """beta (rad), l1 + l2 (m) and d beta / dx (rad/m) at the paper's coordinate x (docs/model.md eqs. 3.1-3.4, 3.7)."""
        r, h = self.r, self.h
        rr = math.hypot(x - r, h)
        l1 = math.sqrt(rr * rr - r * r)
        beta = math.atan2(x - r, h) + math.asin(r / rr)
        # d/dx atan2(x - r, h) = h / R^2;  d/dx asin(r / R) = -r (x - r) / (R^2 l1)
        dbeta_dx = (h - r * (x - r) / l1) / (rr * rr)
        return beta, l1 + r * (math.pi / 2 + beta), dbeta_dx

    def leak(self, pr, temp):
        """Leak mass flow out through the piston gap, kg/s (docs/model.md eqs. 5.3-5.11; none at or below ambient, eq. 5.5)."""
        if self.gap_area == 0.0 or pr <= self.p0:
            return 0.0
        rt = GAS_R * temp
        if pr / self.p0 >= ((K + 1) / 2) ** (K / (K - 1)):
            psi = (2 / (K + 1)) ** (1 / (K - 1)) * math.sqrt(2 * K / ((K + 1) * rt))
        else:
            q = self.p0 / pr
            psi = math.sqrt(2 * K / ((K - 1) * rt) * (q ** (2 / K) - q ** ((K + 1) / K)))
        u = rt * psi  # gap velocity, independent of mu (docs/model.md eq. 5.11)
        re = pr / rt * u * self.d_g / MU_AIR
        lam = (1.8 * math.log10(re) - 1.64) ** -2 if re >= 4000 else 64 / re
        mu = 1 / math.sqrt(1 + self.xi_minor + lam * self.l_f / self.d_g)
        return mu * self.gap_area * pr * psi

    def forces(self, y, attached: bool) -> dict[str, float]:
        """Every quantity at state ``y`` = (s, v, p, T, ...) in a phase (docs/model.md eqs. 3.5-3.8, 4.2, 6.4, 7.1-7.11, 8.1)."""
        s, v, pr, temp = y[0], y[1], y[2], y[3]
        x = self.l0 - s
        beta, length, dbeta_dx = self.geometry(x)
        sb, cb = math.sin(beta), math.cos(beta)
        dbeta_ds = -dbeta_dx
        # below ambient the cable goes slack: it cannot push (docs/model.md eq. 7.1: tension clamped at 0)
        f_gas = max(pr - self.p0, 0.0) * self.area
        mass = self.m + (self.big_m if attached else 0.0)
        lift = self.lift_k * v * v if attached else 0.0
        c_load = max(0.0, self.big_m * G * math.cos(self.phi) - lift) if attached else 0.0
        f_y = f_gas * cb + self.m * G * math.cos(self.phi) + c_load
        fric = (self.k_f * abs(f_y) + self.k_fp * abs(f_gas)) * math.tanh(v / 0.01)
        drag = self.drag_k * v * abs(v) if attached else 0.0
        thrust = self.thrust0 * max(0.0, 1 - v / self.v_zero) if attached and self.thrust0 > 0 else 0.0
        grav = mass * G * math.sin(self.phi)
        # Newton on each body, cable tension T between them (piston horizontal in its cylinder):
        #   piston:  m_pist a_p = F_p - T,  a_p = d(v sin b)/dt = a sin b + v^2 cos b db/ds
        #   trolley: M_sum a = T sin b + thrust - drag - friction - gravity
        # eliminate T: (M_sum + m_pist sin^2 b) a = F_p sin b - m_pist sin b cos b db/ds v^2 + ...
        rest = thrust - drag - fric - grav
        acc = (f_gas * sb - self.m_pist * sb * cb * dbeta_ds * v * v + rest) / (mass + self.m_pist * sb * sb)
        a_p = acc * sb + v * v * cb * dbeta_ds
        tension = f_gas - self.m_pist * a_p
        x_p = self.cable0 - length
        vol = self.v_r + (self.dead + x_p) * self.area
        v_p = v * sb
        mdot = self.leak(pr, temp)
        return dict(
            s=s, v=v, a=acc, a_p=a_p, v_p=v_p, x_p=x_p, beta=beta, f_p=f_gas, tension=tension, p=pr, T=temp,
            volume=vol, mdot=mdot, thrust=thrust, drag=drag, friction=fric, gravity=grav, uav_alone=(thrust - drag) / self.big_m - G * math.sin(self.phi),
        )  # fmt: skip

    def rhs(self, attached: bool):
        """d(state)/dt in a phase: v, a (eq. 7.10), dp/dt and dT/dt (eqs. 4.3-4.5), then the
        integrands of the leak and of the works of eq. 10.1."""

        def f(_t, y):
            q = self.forces(y, attached)
            flow = self.area * q["v_p"] + GAS_R * q["T"] * q["mdot"] / q["p"]  # volume flow lowering p (docs/model.md eq. 4.3)
            v = q["v"]
            return [
                v, q["a"], -K * q["p"] * flow / q["volume"], -(K - 1) * q["T"] * flow / q["volume"],
                q["mdot"], q["f_p"] * q["v_p"], q["thrust"] * v, q["friction"] * v, q["drag"] * v, q["gravity"] * v,
            ]  # fmt: skip

        return f

    def margin(self, _t, y):
        """Separation event function (docs/model.md eqs. 8.2, 8.3): a - a_uav (contact) or a (paper)."""
        q = self.forces(y, True)
        return q["a"] - q["uav_alone"] if self.contact else q["a"]


@dataclass
class IndependentRun:
    """One launch by the independent derivation."""

    physics: Physics
    t_sep: float  #: separation time, s
    y_sep: np.ndarray  #: state at separation
    attached: object  #: dense output, release to separation
    free: list = field(default_factory=list)  #: dense outputs of the free phase, in order
    t_free_end: float = math.nan  #: how far the free phase is integrated, s

    @property
    def launch_speed(self) -> float:
        return float(self.y_sep[1])

    def state(self, t: float) -> np.ndarray:
        if t <= self.t_sep:
            return self.attached(t)
        for sol in self.free:
            if t <= sol.t_max + 1e-15:
                return sol(t)
        raise ValueError(f"t = {t} s is past the integrated {self.t_free_end} s")

    def sample(self, t: float, attached: bool | None = None) -> dict[str, float]:
        """Every quantity at time t (the phase by t unless given), with the state's quadratures."""
        y = self.state(t)
        q = self.physics.forces(y, t <= self.t_sep if attached is None else attached)
        q.update(t=t, leaked=y[4], w_gas=y[5], w_thrust=y[6], w_friction=y[7], w_drag=y[8], w_gravity=y[9])
        return q

    def first_stop(self) -> float:
        """Travel from separation to the first stop of the trolley (v = 0), m: the braking path."""

        def stopped(_t, y):
            return y[1]

        stopped.terminal, stopped.direction = True, -1
        sol = solve_ivp(self.physics.rhs(False), (self.t_sep, self.t_sep + 3), self.y_sep, method="DOP853", rtol=RTOL, atol=ATOL, events=stopped)
        assert sol.success and sol.t_events[0].size, "the trolley did not stop within 3 s of separation"
        return float(sol.y_events[0][0][0] - self.y_sep[0])

    def extend(self, t_end: float) -> None:
        """Integrate the free phase on to ``t_end``, s."""
        if t_end <= self.t_free_end:
            return
        y0 = self.free[-1](self.t_free_end) if self.free else self.y_sep
        t0 = self.t_free_end if self.free else self.t_sep
        sol = solve_ivp(self.physics.rhs(False), (t0, t_end), y0, method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)
        assert sol.success, sol.message
        self.free.append(sol.sol)
        self.t_free_end = t_end

    def grid(self, dt: float, t_end: float) -> list[dict[str, float]]:
        """Samples at k dt, k = 0..t_end/dt: the fixed-step stepper's sampling (the t = 0 sample attached)."""
        self.extend(t_end + dt)
        return [self.sample(k * dt, attached=(k == 0) or None) for k in range(round(t_end / dt) + 1)]

    def settling(self, dt: float, horizon: float) -> tuple[float, list[dict[str, float]]]:
        """Start of the settled window on the grid of ``dt`` (docs/model.md eq. 9.2: |v| < 0.05 m/s and |a| < 0.5 m/s^2
        held for 0.1 s, after separation) and the samples from release to the window's end."""
        need = round(SETTLE_WINDOW / dt)  # samples after the window's first one
        t_end, samples, start = self.t_sep + 0.5, [], None
        while start is None:
            if t_end > horizon:
                raise AssertionError(f"the independent run did not settle within {horizon} s")
            samples = self.grid(dt, t_end)
            run = 0
            for i, q in enumerate(samples):
                calm = q["t"] > self.t_sep and abs(q["v"]) < SETTLE_SPEED and abs(q["a"]) < SETTLE_ACCEL
                run = run + 1 if calm else 0
                if run == need + 1:
                    start = i - need
                    samples = samples[: i + 1]
                    break
            t_end += 0.5
        return samples[start]["t"], samples


def solve(p, t_free: float = 0.0) -> IndependentRun:
    """The launch of ``p`` to separation, the free phase then ``t_free`` s further."""
    phys = Physics(p)

    def event(t, y):
        return phys.margin(t, y)

    event.terminal, event.direction = True, -1
    y0 = [0.0, 0.0, phys.p_charge, phys.t0_gas] + [0.0] * (N - 4)  # docs/model.md eq. 9.1
    first = solve_ivp(phys.rhs(True), (0, 5), y0, method="DOP853", rtol=RTOL, atol=ATOL, events=event, dense_output=True)
    assert first.success and first.t_events[0].size, "no separation within 5 s"
    run = IndependentRun(phys, float(first.t_events[0][0]), first.y_events[0][0], first.sol)
    if t_free > 0:
        run.extend(run.t_sep + t_free)
    return run


def release_closed_form(p):
    """Trolley acceleration (m/s^2) and cable tension (N) at release (v = 0: no friction, lift,
    drag; full static thrust), by hand from docs/model.md eqs. 3.2, 7.1 and 7.10-7.11 (with the piston mass)."""
    r, h, x = p.pulley.diameter / 2, p.trolley.attach_height, p.trolley.start_distance
    beta = math.atan2(x - r, h) + math.asin(r / math.hypot(x - r, h))
    f_p = p.receiver.charge_pressure_gauge * math.pi * p.cylinder.bore**2 / 4
    masses = p.uav.mass + p.trolley.mass
    thrust = p.uav.static_thrust_ratio * p.uav.mass * G
    a = (f_p * math.sin(beta) + thrust - masses * G * math.sin(math.radians(p.launcher.elevation_deg))) / (
        masses + p.cylinder.piston_mass * math.sin(beta) ** 2
    )
    # at rest the piston's acceleration is a sin(beta) (the v^2 term vanishes); the cable pulls
    # the trolley with F_p less what accelerates the piston
    return a, f_p - p.cylinder.piston_mass * a * math.sin(beta)
