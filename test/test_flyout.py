"""The UAV's climb-out after separation (docs/model.md §15).

The expected values come from an independent solution written here from the page's equations
(eqs. 15.1-15.6, from the raw configuration values: the wing area, the propeller diameter and
the zero-thrust speed recomputed), integrated by scipy at rtol 1e-12; from the energy balance
with forces recomputed on the stepper's own trajectory; and from the closed form of a steady
climb. Never from the fields under test.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

from catapult_twin.model import FLYOUT_FIELDS, config, simulate, simulate_batch
from catapult_twin.model.arm import ArmLimits, predict
from catapult_twin.model.config import ConfigError
from catapult_twin.model.flyout import FlightState, FlyoutStepper, fly_out, initial_state
from catapult_twin.model.results import NUMERIC_FIELDS, Separation

G = 9.80665  # m/s^2, standard gravity
BASE = config.load(config.config_dir() / "paper_50kg.yaml")
#: A separation as the 50 kg preset's (0.444 s, 4.495 m, 17.5 m/s): typed, not computed.
SEP = Separation(t=0.444, s=4.495, v=17.5, p=4.7e5)


def _cfg(**values):
    return config.build(values, BASE)


class Independent:
    """The climb-out from docs/model.md eqs. 15.1-15.6, from the raw configuration values."""

    def __init__(self, p):
        u = p.uav
        self.m = u.mass
        self.w = u.mass * G
        self.rho = p.environment.air_density
        self.s = u.wing_area or 3.8 * u.mass / 50.0  # the paper's wing, scaled with mass
        self.t0 = u.static_thrust_ratio * self.w
        n = u.propeller_rpm / 60.0
        dia = u.propeller_diameter or ((self.t0 / (0.1 * self.rho * n * n)) ** 0.25 if self.t0 > 0 else 0.0)
        self.v_zero = 0.8 * n * dia  # J0 f D
        self.cd0, self.k, self.cl_max = u.cd0, u.induced_drag, u.max_lift_coefficient
        self.gamma_c = math.radians(p.flyout.climb_angle_deg)
        self.tau = p.flyout.response_time

    def thrust(self, v):
        return self.t0 * max(0.0, 1.0 - v / self.v_zero) if self.v_zero > 0 else 0.0

    def lift_coefficient(self, v, gamma):
        """The climb law (eq. 15.6): the C_L it asks, clipped to +-C_L,max."""
        qs = 0.5 * self.rho * v * v * self.s
        asked = (self.m * v * (self.gamma_c - gamma) / self.tau + self.w * math.cos(gamma)) / qs
        return min(max(asked, -self.cl_max), self.cl_max)

    def drag(self, v, cl):
        return 0.5 * self.rho * v * v * self.s * (self.cd0 + self.k * cl * cl)

    def rhs(self, _t, y):
        _, _, v, gamma = y
        cl = self.lift_coefficient(v, gamma)
        lift = 0.5 * self.rho * v * v * self.s * cl
        return [
            v * math.cos(gamma),
            v * math.sin(gamma),
            (self.thrust(v) - self.drag(v, cl)) / self.m - G * math.sin(gamma),
            (lift - self.w * math.cos(gamma)) / (self.m * v),
        ]

    def stall_margin(self, v, gamma):
        """> 0 exactly when stalled (docs/model.md eq. 15.10): the climb law asks more than
        C_L,max and v is below the 1 g stall speed."""
        qs = 0.5 * self.rho * v * v * self.s
        asked = (self.m * v * (self.gamma_c - gamma) / self.tau + self.w * math.cos(gamma)) / qs
        return min(asked - self.cl_max, math.sqrt(2 * self.w / (self.rho * self.s * self.cl_max)) - v)

    def solve(self, p, sep: Separation, duration: float):
        phi = math.radians(p.launcher.elevation_deg)
        y0 = [sep.s * math.cos(phi), sep.s * math.sin(phi), sep.v, phi]
        sol = solve_ivp(self.rhs, (0.0, duration), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        assert sol.success, sol.message
        return sol.sol

    def steepest_climb_deg(self) -> float:
        """The steepest steady climb (eq. 15.9 with C_L <= C_L,max), by brute force over speeds."""
        best = -90.0
        for v in np.linspace(5.0, 60.0, 5501):
            qs = 0.5 * self.rho * v * v * self.s

            def excess(gamma, v=v, qs=qs):
                cl = self.w * math.cos(gamma) / qs
                return self.thrust(v) - self.drag(v, cl) - self.w * math.sin(gamma)

            if excess(-math.pi / 2) * excess(math.pi / 2) > 0:
                continue
            gamma = brentq(excess, -math.pi / 2, math.pi / 2, xtol=1e-14)
            if self.w * math.cos(gamma) <= qs * self.cl_max:
                best = max(best, math.degrees(gamma))
        return best


def _stepped(p, sep, duration, dt=0.001):
    st = FlyoutStepper(p, sep, dt)
    states = [st.state]
    for _ in range(round(duration / dt)):
        states.append(st.step())
    return st, states


#: Cases: the preset's launch at 0 deg; at 10 deg elevation (the climb law pitches down from 10
#: to 2 deg); a snappy climb law (tau 0.2 s, 2.5 deg) whose first pull-up is held at C_L,max; a
#: slow launch at 20 deg with a slow climb law (tau 3 s): it loses speed on the steep path,
#: stalls 0.52 s out, sinks 2 m below the separation point and recovers (ground 30 m below).
CASES = {
    "level": (_cfg(**{"flyout.duration": 20.0}), SEP),
    "elevated": (_cfg(**{"flyout.duration": 20.0, "launcher.elevation_deg": 10.0}), SEP),
    "lift_limited": (
        _cfg(**{"flyout.duration": 20.0, "flyout.response_time": 0.2, "flyout.climb_angle_deg": 2.5}),
        Separation(0.44, 4.49, 14.0, 4.7e5),
    ),
    "stall_recovery": (
        _cfg(**{"flyout.duration": 20.0, "launcher.elevation_deg": 20.0, "flyout.response_time": 3.0, "flyout.release_height": 30.0}),
        Separation(0.5, 4.49, 13.0, 3e5),
    ),
}

#: The stepper (RK4, 1 ms) against the independent solution over 20 s. Measured: within 6e-11 m,
#: 1.2e-11 m/s, 1.3e-12 rad while the lift stays below its limit; 3.4e-7 m (x), 2.8e-8 m (h),
#: 2.1e-8 m/s, 9.8e-9 rad where the limit switches in or out inside a step (the kink makes
#: RK4 locally low-order there: the error grows as dt^2).
TOL_H, TOL_V, TOL_GAMMA = 1e-6, 1e-7, 5e-8


@pytest.mark.parametrize("name", list(CASES))
def test_stepper_agrees_with_the_independent_solution(name):
    p, sep = CASES[name]
    ind = Independent(p)
    sol = ind.solve(p, sep, 20.0)
    _, states = _stepped(p, sep, 20.0)
    if name == "lift_limited":  # the case does what it is for: C_L held at its maximum at first
        assert states[1].lift_coefficient == pytest.approx(p.uav.max_lift_coefficient, rel=1e-12)
        assert states[-1].lift_coefficient < p.uav.max_lift_coefficient
    for s in states[::500]:
        x, h, v, gamma = sol(s.t)
        assert abs(s.x - x) < TOL_H and abs(s.h - h) < TOL_H, (name, s.t, s.h - h)
        assert abs(s.v - v) < TOL_V and abs(s.gamma - gamma) < TOL_GAMMA, (name, s.t, s.v - v, s.gamma - gamma)


@pytest.mark.parametrize("name", list(CASES))
def test_offline_fly_out_agrees_with_the_independent_solution(name):
    p, sep = CASES[name]
    ind = Independent(p)
    sol = ind.solve(p, sep, 20.0)
    r = fly_out(p, sep)
    t = np.linspace(0.0, 20.0, 20_001)
    y = sol(t)
    h0 = y[1][0]
    i = int(np.argmin(y[1]))
    low = minimize_scalar(lambda tt: sol(tt)[1], bounds=(t[max(i - 1, 0)], t[min(i + 1, len(t) - 1)]), method="bounded", options={"xatol": 1e-10})
    assert r.min_height == pytest.approx(min(low.fun, y[1][i]) - h0, abs=1e-8)
    margin = np.array([ind.stall_margin(v, g) for v, g in zip(y[2], y[3], strict=True)])
    if (margin > 0).any():
        j = int(np.argmax(margin > 0))
        onset = 0.0 if j == 0 else brentq(lambda tt: ind.stall_margin(*sol(tt)[2:]), t[j - 1], t[j], xtol=1e-12)
        assert r.stalled and r.stall_time == pytest.approx(onset, abs=1e-9), (r.stall_time, onset)  # measured 2e-12 s
        assert name == "stall_recovery" and r.min_height < -1.0  # the case does what it is for
    else:
        assert not r.stalled and math.isnan(r.stall_time)
    x, h, v, gamma = sol(p.flyout.check_time)
    assert r.check_height == pytest.approx(h - h0, abs=1e-7)
    assert r.check_climb_rate == pytest.approx(v * math.sin(gamma), abs=1e-8)
    assert r.check_speed == pytest.approx(v, abs=1e-8)
    x, h, v, gamma = sol(20.0)
    f = r.final
    assert (f.x, f.h, f.v, f.gamma) == pytest.approx((x, h, v, gamma), abs=1e-7)
    assert math.isnan(r.ground_time) and not f.on_ground


def test_energy_balance_with_forces_recomputed_on_the_trajectory():
    """Thrust work - drag work = change of M v^2/2 + M g h: the code's quadratures, and the
    test's own integral of (T - D) v with T and D recomputed from the stepped states (the lift
    from M v dgamma/dt + W cos gamma, dgamma/dt by central differences)."""
    p, sep = CASES["lift_limited"]
    ind = Independent(p)
    dt = 0.001
    _, states = _stepped(p, sep, 10.0, dt)
    f = states[-1]
    m = p.uav.mass
    energy = 0.5 * m * (f.v**2 - sep.v**2) + m * G * (f.h - states[0].h)
    assert (f.w_thrust - f.w_drag - energy) / f.w_thrust == pytest.approx(0.0, abs=1e-12)  # measured 1e-14
    v = np.array([s.v for s in states])
    gamma = np.array([s.gamma for s in states])
    dgamma = np.gradient(gamma, dt, edge_order=2)
    qs = 0.5 * ind.rho * v * v * ind.s
    cl = (m * v * dgamma + ind.w * np.cos(gamma)) / qs
    power = np.array([ind.thrust(a) for a in v]) * v - qs * (ind.cd0 + ind.k * cl * cl) * v
    # Simpson's rule over the 10 000 steps
    work = dt / 3.0 * (power[0] + power[-1] + 4.0 * power[1:-1:2].sum() + 2.0 * power[2:-1:2].sum())
    assert work == pytest.approx(energy, rel=1e-7), (work, energy)  # measured 5.6e-9
    r = fly_out(p, sep, 10.0)
    assert r.energy_balance_rel == pytest.approx(0.0, abs=1e-12)


def test_steady_climb_matches_the_closed_form():
    """t >> tau (and >> the speed's own time constant, ~16 s here): gamma = gamma_c, dv/dt = 0, and
    sin gamma = (T - D) / W with T and D from the final state (eq. 15.9); the speed is the root
    of that equation, found here by brentq."""
    p = _cfg(**{"flyout.duration": 300.0})
    ind = Independent(p)
    r = fly_out(p, SEP)
    f = r.final
    assert not r.stalled and f.h > 0
    assert f.gamma == pytest.approx(ind.gamma_c, abs=1e-10)
    qs = 0.5 * ind.rho * f.v**2 * ind.s
    cl = ind.w * math.cos(f.gamma) / qs
    assert f.lift_coefficient == pytest.approx(cl, rel=1e-9)
    assert math.sin(f.gamma) == pytest.approx((ind.thrust(f.v) - ind.drag(f.v, cl)) / ind.w, abs=1e-10)  # measured 4e-12

    def excess(v):
        c = ind.w * math.cos(ind.gamma_c) / (0.5 * ind.rho * v * v * ind.s)
        return ind.thrust(v) - ind.drag(v, c) - ind.w * math.sin(ind.gamma_c)

    v_trim = brentq(excess, 15.0, 25.0, xtol=1e-13)  # the front side (the back side is near stall)
    assert f.v == pytest.approx(v_trim, abs=1e-8)  # measured 6e-10 m/s
    assert f.climb_rate == pytest.approx(v_trim * math.sin(ind.gamma_c), abs=1e-9)


def test_slow_launch_stalls_and_sinks_as_an_outcome():
    """Speed margin ~0.7: below the 1 g stall speed sqrt(2 W / (rho S C_L,max)) = 12.7 m/s the
    UAV stalls at once and sinks to the ground; the stepper and the result say so, no error."""
    p = _cfg(**{"flyout.duration": 20.0})
    ind = Independent(p)
    v_stall = math.sqrt(2 * ind.w / (ind.rho * ind.s * ind.cl_max))
    slow = Separation(0.5, 4.49, 11.0, 3e5)
    assert slow.v < v_stall
    r = fly_out(p, slow)
    assert r.stalled and r.stall_time == 0.0
    assert r.min_height == pytest.approx(-p.flyout.release_height, abs=1e-9)  # the ground
    assert 0.0 < r.ground_time < 20.0 and r.final.on_ground
    st, states = _stepped(p, slow, 20.0)
    assert st.stall_time == 0.0 and st.state.stalled is False and st.state.on_ground
    assert st.ground_contact.t == pytest.approx(r.ground_time, abs=1e-6)
    assert st.ground_contact.h == pytest.approx(-p.flyout.release_height, abs=1e-9)
    assert min(s.h for s in states) >= -p.flyout.release_height - 1e-9
    # through the offline model: a weak charge, speed margin below 1
    weak = replace(p, receiver=replace(p.receiver, charge_pressure_gauge=0.3e6))
    res = simulate(weak, series=False, compiled=False).result
    assert res.speed_margin < 0.8
    assert res.flyout_stalled == 1.0 and res.flyout_min_height < 0 and res.flyout_ground_time > 0


def test_fast_launch_climbs():
    p = _cfg(**{"flyout.duration": 10.0})
    res = simulate(p, series=False, compiled=False).result
    assert res.speed_margin > 1.1
    assert res.flyout_stalled == 0.0 and math.isnan(res.flyout_stall_time) and math.isnan(res.flyout_ground_time)
    assert res.flyout_min_height == 0.0  # gamma >= 0 throughout: never below the separation point
    assert res.flyout_check_height > 1.0 and res.flyout_check_climb_rate > 0.3


def test_duration_zero_is_todays_result_and_the_flyout_only_adds_its_fields():
    for name in FLYOUT_FIELDS:
        assert math.isnan(getattr(simulate(BASE, series=False, compiled=False).result, name)), name
    on_p = _cfg(**{"flyout.duration": 6.0})
    for kw in ({"series": False, "compiled": False}, {"series": True}, {"series": False, "compiled": False, "until": "separation"}):
        off, on = simulate(BASE, **kw).result, simulate(on_p, **kw).result
        for name in NUMERIC_FIELDS:
            if name not in FLYOUT_FIELDS:
                assert np.float64(getattr(on, name)).tobytes() == np.float64(getattr(off, name)).tobytes(), (kw, name)
        assert on.outcome == off.outcome
        # to separation: nothing more than before, whatever the duration
        flown = kw.get("until") != "separation"
        assert all(math.isnan(getattr(on, n)) != flown for n in FLYOUT_FIELDS if n not in ("flyout_stall_time", "flyout_ground_time")), kw


def test_batch_flies_out_as_the_scalar_run():
    ps = [_cfg(**{"flyout.duration": 6.0}), BASE, _cfg(**{"flyout.duration": 6.0, "receiver.charge_pressure_gauge": 0.3e6})]
    batch = simulate_batch(ps, workers=1, compiled=False)
    for i, p in enumerate(ps):
        want = simulate(p, series=False, compiled=False).result
        for name in FLYOUT_FIELDS:
            np.testing.assert_allclose(getattr(batch, name)[i], getattr(want, name), rtol=1e-9, atol=1e-9, equal_nan=True, err_msg=f"{i} {name}")
    assert math.isnan(batch.flyout_min_height[1])
    sep = simulate_batch(ps, until="separation", workers=1, compiled=False)
    assert np.isnan(sep.flyout_min_height).all()


def test_interface_for_the_vehicle():
    s0 = initial_state(BASE, SEP)
    assert isinstance(s0, FlightState) and s0.t == 0.0 and not s0.stalled
    assert (s0.x, s0.h, s0.v, s0.gamma) == (SEP.s, 0.0, SEP.v, 0.0)
    up = _cfg(**{"launcher.elevation_deg": 20.0})
    s1 = initial_state(up, SEP)
    phi = math.radians(20.0)
    assert (s1.x, s1.h, s1.gamma) == pytest.approx((SEP.s * math.cos(phi), SEP.s * math.sin(phi), phi), rel=1e-15)
    st = FlyoutStepper(BASE, SEP, 0.001)
    assert st.state == s0
    nxt = st.step()
    assert nxt is st.state and nxt.t == pytest.approx(0.001) and nxt.x > s0.x
    with pytest.raises(dataclasses.FrozenInstanceError):
        nxt.h = 0.0  # type: ignore[misc]


def test_config_errors_name_key_and_range():
    with pytest.raises(ConfigError) as e:
        _cfg(**{"uav.max_lift_coefficient": 0.8})
    assert e.value.key == "uav.max_lift_coefficient" and "[0.865, 5]" in str(e.value) and "uav.lift_coefficient" in str(e.value)
    steepest = Independent(BASE).steepest_climb_deg()  # ~2.96 deg
    assert 2.0 < steepest < 4.0
    _cfg(**{"flyout.duration": 10.0, "flyout.climb_angle_deg": steepest - 0.01})  # holdable: fine
    with pytest.raises(ConfigError) as e:
        _cfg(**{"flyout.duration": 10.0, "flyout.climb_angle_deg": steepest + 0.01})
    assert e.value.key == "flyout.climb_angle_deg" and e.value.value == pytest.approx(steepest + 0.01)
    upper = float(str(e.value).split("allowed [-20, ")[1].split("]")[0])
    assert upper == pytest.approx(steepest, abs=2e-3), str(e.value)
    # with the fly-out off the climb law is not flown, so not checked; the node's set goes through build too
    _cfg(**{"flyout.climb_angle_deg": 10.0})
    with pytest.raises(ConfigError) as e:
        config.build({"flyout.duration": 5.0}, _cfg(**{"flyout.climb_angle_deg": 10.0}))
    assert e.value.key == "flyout.climb_angle_deg"
    glider = _cfg(**{"uav.static_thrust_ratio": 0.0, "uav.cd0": 0.5})  # no thrust, a brick's drag
    with pytest.raises(ConfigError) as e:
        config.build({"flyout.duration": 5.0, "flyout.climb_angle_deg": -20.0}, glider)
    assert e.value.key == "flyout.climb_angle_deg" and "cannot hold even -20 deg" in str(e.value), str(e.value)
    for key, value, allowed in (("flyout.response_time", 0.0, "[0.05, 60] s"), ("flyout.duration", -1.0, "[0, 3600] s"), ("uav.cd0", 0.0, "(0, 1]")):
        with pytest.raises(ConfigError) as e:
            _cfg(**{key: value})
        assert e.value.key == key and allowed in str(e.value), str(e.value)


def test_arm_refuses_a_launch_that_would_sink():
    weak = _cfg(**{"receiver.charge_pressure_gauge": 0.3e6})
    limits = ArmLimits(min_speed_margin=0.0, min_flyout_height=-0.5)
    run, reason = predict(weak, limits)
    assert reason is not None and "uav.min_flyout_height = -0.5 m" in reason and "stalled" in reason, reason
    assert f"{run.result.flyout_min_height:.2f} m" in reason
    run, reason = predict(BASE, limits)  # the preset climbs out: accepted, the fly-out predicted
    assert reason is None and run.result.flyout_min_height == 0.0
    run, reason = predict(weak, ArmLimits(min_speed_margin=0.0))  # off by default: no fly-out predicted
    assert reason is None and math.isnan(run.result.flyout_min_height)
