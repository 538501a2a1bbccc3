"""Integration tier: whole launches against independent computations (docs/model.md §3-§9, §12)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from independent import solve
from numpy.testing import assert_allclose

from catapult_twin.model import LaunchStepper, simulate
from catapult_twin.model.config import build, load

G, K, GAS_R = 9.80665, 1.4, 287.3


def preset(name="paper_50kg", **overrides):
    return load(f"config/{name}.yaml", overrides)


CASES = {
    "50 kg": dict(),
    "250 kg": dict(name="paper_250kg"),
    "elevated, no thrust": {"launcher.elevation_deg": 15.0, "uav.static_thrust_ratio": 0.0},
    "paper separation": {"solver.separation": "paper", "receiver.charge_pressure_gauge": 1.2e6},
    "leak 0.5 mm": {"cylinder.piston_gap": 0.0005},
    "piston 3 kg, 10 deg": {"cylinder.piston_mass": 3.0, "launcher.elevation_deg": 10.0},
}


@pytest.mark.parametrize("case", CASES)
def test_launch_matches_independent_solve_ivp(case):
    """The independent derivation (test/independent.py: closed-form geometry, DOP853 at rtol 1e-11)."""
    overrides = dict(CASES[case])
    p = preset(overrides.pop("name", "paper_50kg"), **overrides)
    ind = solve(p)
    if p.cylinder.piston_gap > 0:  # the leak drains the gas spring: later swings go further than the first
        _, samples = ind.settling(p.solver.dt, p.solver.t_max)
        brake_ref = max(q["s"] for q in samples if q["t"] > ind.t_sep) - ind.y_sep[0]
    else:
        brake_ref = ind.first_stop()
    v_ref, t_ref = ind.launch_speed, ind.t_sep
    res = simulate(p, series=False).result
    assert_allclose(res.launch_speed, v_ref, rtol=1e-6)
    assert_allclose(res.separation_time, t_ref, atol=1e-6)
    # Braking path is the sampled maximum at 1 ms: within 0.05 %.
    assert_allclose(res.braking_distance, brake_ref, rtol=5e-4)


ENERGY_CASES = {
    "50 kg": {},
    "250 kg": {"uav.mass": 250.0, "uav.wing_area": 19.0, "receiver.charge_pressure_gauge": 2.92e6},
    "leak 0.5 mm": {"cylinder.piston_gap": 0.0005},
    "piston 3 kg, 10 deg": {"cylinder.piston_mass": 3.0, "launcher.elevation_deg": 10.0},
}


@pytest.mark.parametrize("case", ENERGY_CASES)
def test_energy_balance_closes(case):
    p = build(ENERGY_CASES[case], preset())
    ref = simulate(p, dt=p.solver.dt / 8, series=False).result
    # 0.5 % would be a loose bound: the located separation and RK4 give ~1e-8 at 1 ms (docs/model.md §12,
    # which holds the offline kernel to 1e-6 too), so a lost or doubled work term cannot hide below 1e-6.
    assert abs(ref.energy_balance_rel) <= 1e-6
    assert abs(simulate(p, series=False).result.energy_balance_rel) <= 1e-6


@pytest.mark.parametrize("case", ENERGY_CASES)
def test_step_halving_changes_speed_and_braking_path_below_0_1_percent(case):
    p = build(ENERGY_CASES[case], preset())
    full = simulate(p, series=False).result
    half = simulate(p, dt=p.solver.dt / 2, series=False).result
    assert abs(full.launch_speed / half.launch_speed - 1) < 1e-3
    assert abs(full.braking_distance / half.braking_distance - 1) < 1e-3


def test_adiabatic_p_v_kappa_is_constant_without_leak():
    p = preset()
    s = simulate(p).series
    volume = p.receiver.volume + (p.cylinder.dead_length + s["x_p"]) * p.piston_area
    invariant = s["p"] * volume**K
    assert_allclose(invariant, invariant[0], rtol=1e-7)
    assert_allclose(s["T"] * volume ** (K - 1), s["T"][0] * volume[0] ** (K - 1), rtol=1e-7)


def test_gas_work_matches_closed_form_adiabatic_work():
    # W = (p1 V1 - p2 V2) / (k - 1) - p0 (V2 - V1) along any adiabatic path without leak.
    p = preset()
    run = simulate(p)
    s = run.series
    vol = p.receiver.volume + (p.cylinder.dead_length + s["x_p"]) * p.piston_area
    closed = (s["p"][0] * vol[0] - s["p"][-1] * vol[-1]) / (K - 1) - p.environment.ambient_pressure * (vol[-1] - vol[0])
    assert_allclose(run.result.gas_work, closed, rtol=1e-6)


def test_leak_costs_speed_and_its_mass_matches_the_pressure_drop():
    base = preset()
    leaky = build({"cylinder.piston_gap": 0.001}, base)
    tight, loose = simulate(base).result, simulate(leaky)
    assert loose.result.launch_speed < tight.launch_speed
    # Air mass lost from the volume equals the integrated leak (mass conservation, eq. 22).
    s = loose.series
    assert_allclose(s["air_mass"][0] - s["air_mass"][-1], loose.result.leaked_air_mass, rtol=1e-5)
    assert loose.result.leaked_air_mass > 0.01


def test_contact_separation_is_later_than_the_papers_a_le_0():
    contact = simulate(preset(), series=False).result
    paper = simulate(build({"solver.separation": "paper"}, preset()), series=False).result
    # Drag exceeds thrust at take-off speed, so a_uav < 0: the contact force vanishes after a = 0.
    assert paper.separation_time < contact.separation_time
    assert paper.launch_speed > contact.launch_speed
    assert paper.launch_speed - contact.launch_speed < 0.05


def test_separation_is_where_the_contact_force_vanishes():
    p = preset()
    stepper = LaunchStepper(p)
    stepper.run()
    sep = stepper.separation
    # Contact force by hand at the separation state: N = M a - (T - R_x - M g sin phi) with the
    # common acceleration a of eq. 7, all recomputed here from (s, v, p).
    x = p.trolley.start_distance - sep.s
    r, h = p.pulley_radius, p.trolley.attach_height
    rr = math.hypot(x - r, h)
    beta = math.atan2(x - r, h) + math.asin(r / rr)
    f_gas = (sep.p - p.environment.ambient_pressure) * p.piston_area
    lift = 0.5 * 0.865 * 1.225 * sep.v**2 * 3.8
    f_y = f_gas * math.cos(beta) + 10 * G + max(0.0, 50 * G - lift)
    fric = (0.03 * f_y + 0.002 * f_gas) * math.tanh(sep.v / 0.01)
    drag = 0.5 * 0.865 / 3 * 1.225 * sep.v**2 * 3.8
    thrust = p.static_thrust * (1 - sep.v / p.zero_thrust_speed)
    a = (f_gas * math.sin(beta) + thrust - drag - fric) / 60.0
    assert 50.0 * a - (thrust - drag) == pytest.approx(0.0, abs=1e-4)  # N


def test_trolley_settles_near_the_pulley():
    run = simulate(preset("paper_250kg"))
    assert run.settled
    s = run.series
    assert abs(s["v"][-1]) < 0.05 and abs(s["a"][-1]) < 0.5
    # Equilibrium of F_p sin(beta) with friction: the trolley rests close to x = 0.
    assert abs(s["x"][-1]) < 0.05
    res = run.result
    assert res.settle_time > 0 and res.braking_distance > 0


def test_piston_end_stop_is_reported_not_a_crash():
    # The stepper runs unvalidated parameters: a 3.0 m stroke is too short for this start distance.
    p = preset()
    short = replace(p, cylinder=replace(p.cylinder, stroke=3.0))
    run = simulate(short, series=False)
    assert run.end_stop is not None
    assert run.end_stop.x_p > 3.0 and run.end_stop.v_p > 0
    assert math.isfinite(run.result.launch_speed)


def test_heun_at_the_papers_step_is_far_less_accurate():
    p = preset()
    heun = simulate(build({"solver.method": "heun", "solver.dt": 0.01}, p), series=False).result
    ref = simulate(p, dt=p.solver.dt / 8, series=False).result
    rk4 = simulate(p, series=False).result
    assert abs(rk4.launch_speed - ref.launch_speed) < abs(heun.launch_speed - ref.launch_speed)
    assert abs(heun.launch_speed / ref.launch_speed - 1) < 0.05  # still a launch, just coarse


def test_no_launch_when_the_gas_cannot_push():
    p = build({"receiver.charge_pressure_gauge": 2000.0}, preset())
    res = simulate(p, series=False).result
    assert res.launch_speed == pytest.approx(0.0, abs=1e-9)
    assert res.separation_time == 0.0


def test_series_are_consistent():
    run = simulate(preset())
    s = run.series
    dt = np.diff(s["t"])
    assert_allclose(dt, 0.001, rtol=1e-9)
    # v_p = v sin(beta) sample by sample; tension = F_p without piston mass.
    assert_allclose(s["v_p"], s["v"] * np.sin(s["beta"]), atol=1e-9)
    assert_allclose(s["tension"], s["f_p"])
    assert s["attached"][0] == 1.0 and s["attached"][-1] == 0.0


def test_leaking_launcher_on_a_slope_ends_on_the_rear_buffer():
    # A 0.5 mm gap drains the gas during the braking swings and the trolley rolls back down a
    # 15 deg slope: the run ends when it reaches its start buffer, and the batch agrees.
    from catapult_twin.model import LaunchStepper, simulate_batch

    p = preset(**{"cylinder.piston_gap": 0.0005, "launcher.elevation_deg": 15.0})
    stepper = LaunchStepper(p)
    res = stepper.run()
    assert stepper.rear_stop is not None and stepper.rear_stop.v < 0
    assert stepper.settled and stepper.y[0] < 0.0  # the run has ended ...
    assert res.outcome == "rear_stop" and math.isnan(res.settle_time)  # ... at the buffer, not settled
    assert abs(res.energy_balance_rel) < 1e-6  # the impact energy is the trolley's final KE
    fast = simulate(p, series=False)  # the adaptive kernel ends there too
    assert fast.result.outcome == "rear_stop" and fast.rear_stop.v < 0
    assert fast.rear_stop.t == pytest.approx(stepper.rear_stop.t, abs=2e-3)  # the stepper sees it at its 1 ms step
    assert abs(fast.result.energy_balance_rel) < 1e-6
    res = fast.result
    batch = simulate_batch([p]).result(0)
    for name, value in res.to_dict().items():
        if value is None:
            assert math.isnan(getattr(batch, name)), name
        elif isinstance(value, str):
            assert getattr(batch, name) == value, name
        else:
            assert getattr(batch, name) == pytest.approx(value, rel=1e-9), name
