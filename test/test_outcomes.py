"""How a launch ends, whether it flies, and the slack cable (docs/model.md §7, §9, §10).

Expected values come from docs/model.md's closed forms (lift-off speed, forces at a state) or
from the time series sample by sample, never from the fields under test.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from catapult_twin.model import config, simulate, simulate_batch
from catapult_twin.model.arm import ArmLimits, arm_check
from catapult_twin.model.coefficients import coefficients
from catapult_twin.model.constants import FRICTION_SIGN_VELOCITY, GRAVITY
from catapult_twin.model.dynamics import evaluate
from catapult_twin.model.results import OUTCOMES

BASE = config.load(config.config_dir() / "paper_50kg.yaml")


def _cfg(**values):
    return config.build(values, BASE)


#: One configuration per outcome of docs/model.md §10, with what makes it that outcome.
CASES = {
    "settled": _cfg(),
    # 1 Pa: the gas cannot push the trolley ahead of the UAV, which leaves at release at 0 m/s
    "no_launch_release": _cfg(**{"receiver.charge_pressure_gauge": 1.0}),
    # 250 kg, 0.15 MPa, 30 deg: the gas cannot hold the trolley; it rolls back with the UAV at once
    "no_launch_rollback": _cfg(**{"uav.mass": 250.0, "receiver.charge_pressure_gauge": 0.15e6, "launcher.elevation_deg": 30.0}),
    # 250 kg, 0.2 MPa, 30 deg: it creeps 0.4 m and stops, the UAV aboard, until t_max
    "no_launch_stuck": _cfg(**{"uav.mass": 250.0, "receiver.charge_pressure_gauge": 0.2e6, "launcher.elevation_deg": 30.0}),
    # a 0.5 mm gap drains the gas while braking; on a 15 deg slope the trolley rolls back to its start
    "rear_stop": _cfg(**{"cylinder.piston_gap": 0.5e-3, "launcher.elevation_deg": 15.0}),
    "not_settled": _cfg(**{"solver.t_max": 1.0}),
}
WANT = {"settled": "settled", "no_launch_release": "no_launch", "no_launch_rollback": "no_launch", "no_launch_stuck": "no_launch",
        "rear_stop": "rear_stop", "not_settled": "not_settled"}  # fmt: skip


@pytest.fixture(scope="module")
def runs():
    return {name: simulate(p, series=True) for name, p in CASES.items()}


def _strict_loads(text: str):
    def refuse(token):
        raise ValueError(f"non-strict JSON constant {token}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.process
def test_cli_json_is_strict_when_the_uav_leaves_at_release():
    """Item 17: 1 Pa charge: peak_launch_accel_g was -inf and --json printed -Infinity."""
    done = subprocess.run(
        [sys.executable, "-m", "catapult_twin", "simulate", "--json", "--set", "receiver.charge_pressure_gauge=1.0",
         "--set", "solver.t_max=1.0"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    data = _strict_loads(done.stdout)
    assert data["peak_launch_accel_g"] is None  # no sample had the UAV aboard: undefined
    assert data["launch_speed"] == 0.0 and data["outcome"] == "no_launch"


def test_to_dict_is_strict_json_for_a_uav_that_never_lifts():
    res = simulate(_cfg(**{"uav.lift_coefficient": 0.0, "solver.t_max": 1.0}), series=False).result
    assert res.lift_off_speed == math.inf and res.speed_margin == 0.0
    text = json.dumps(res.to_dict(), allow_nan=False)
    assert _strict_loads(text)["lift_off_speed"] is None


@pytest.mark.parametrize("name", list(CASES))
def test_every_run_has_its_outcome(runs, name):
    res, run = runs[name].result, runs[name]
    assert res.outcome in OUTCOMES
    assert res.outcome == WANT[name]
    s = run.series
    if res.outcome == "rear_stop":
        # the series ends with the trolley behind its start, moving back; not settled
        assert s["s"][-1] < 0.0 and s["v"][-1] < 0.0 and math.isnan(res.settle_time)
        assert run.rear_stop is not None and run.rear_stop.t == pytest.approx(s["t"][-1])
    if res.outcome == "settled":
        assert abs(s["v"][-1]) < 0.05 and abs(s["a"][-1]) < 0.5 and res.settle_time > 0.0
    if res.outcome == "not_settled":
        assert s["t"][-1] == pytest.approx(1.0) and math.isnan(res.settle_time)


def test_rolling_back_is_no_end_stop_impact(runs):
    """Item 18: the 250 kg no-launch showed 'piston end-stop impact': x_p < 0 is the rear stop.

    x_p = l(L0) - l(L0 - s) (docs/model.md §3) is negative exactly when s < 0, since the cable
    length grows with x: the piston's rear end is reached with the trolley's start buffer."""
    run = runs["no_launch_rollback"]
    s = run.series
    assert run.separation is None and math.isnan(run.result.launch_speed)
    assert s["s"][-1] < 0.0 and s["x_p"][-1] < 0.0 and run.rear_stop is not None
    assert np.all((s["x_p"] < 0.0) == (s["s"] < 0.0))
    assert run.end_stop is None


def test_end_stop_outcome():
    # The stepper runs unvalidated parameters: a 3.0 m stroke is too short for this start distance.
    short = replace(BASE, cylinder=replace(BASE.cylinder, stroke=3.0), solver=replace(BASE.solver, t_max=2.0))
    run = simulate(short, series=True)
    assert run.result.outcome == "end_stop"
    first = np.nonzero(run.series["x_p"] > 3.0)[0][0]
    assert run.end_stop.t == pytest.approx(run.series["t"][first])


def test_lift_off_speed_and_margin_are_the_closed_form():
    """Item 20: lift = weight's normal component: v = sqrt(2 M g cos phi / (rho S Cy))."""
    for over in ({}, {"launcher.elevation_deg": 20.0, "uav.mass": 120.0, "uav.wing_area": 0.0, "environment.air_density": 1.0}):
        p = _cfg(**over)
        mass, phi = p.uav.mass, math.radians(p.launcher.elevation_deg)
        area = p.uav.wing_area if p.uav.wing_area > 0 else 3.8 * mass / 50.0
        want = math.sqrt(2.0 * mass * 9.80665 * math.cos(phi) / (p.environment.air_density * area * p.uav.lift_coefficient))
        res = simulate(config.build({"solver.t_max": 1.0}, p), series=False).result
        assert res.lift_off_speed == pytest.approx(want, rel=1e-12)
        assert res.speed_margin == pytest.approx(res.launch_speed / want, rel=1e-12)
    assert math.sqrt(2 * 50 * 9.80665 / (1.225 * 3.8 * 0.865)) == pytest.approx(15.6, abs=0.05)  # docs/model.md §10's number


def test_below_ambient_the_cable_goes_slack():
    """Item 19: at p < p0 the cable carries nothing: tension 0, no bearing load, and the
    trolley alone decelerates by roller friction on its own weight only."""
    p = _cfg(**{"cylinder.piston_gap": 0.5e-3})
    c = coefficients(p)
    v = 1.0
    rates, d = evaluate((2.0, v, 0.9 * p.environment.ambient_pressure, 280.0), c, 0.0, full=True)
    assert d.tension == 0.0 and d.f_p == 0.0
    m, kf = p.trolley.mass, p.trolley.roller_friction
    want = -(kf * m * GRAVITY) * math.tanh(v / FRICTION_SIGN_VELOCITY) / m
    assert rates[1] == pytest.approx(want, rel=1e-12)
    # above ambient: the bearing term k_fp |F_p| is there
    p1 = 2.0 * p.environment.ambient_pressure
    rates, d = evaluate((2.0, v, p1, 280.0), c, 0.0, full=True)
    assert d.f_p == pytest.approx((p1 - p.environment.ambient_pressure) * math.pi * 0.075**2 / 4, rel=1e-12)
    want_fric = (kf * abs(d.f_p * math.cos(d.beta) + m * GRAVITY) + p.pulley.bearing_friction * d.f_p) * math.tanh(v / FRICTION_SIGN_VELOCITY)
    assert d.friction == pytest.approx(want_fric, rel=1e-12)


def test_slack_cable_is_reported_how_often_and_how_long():
    p = _cfg(**{"cylinder.piston_gap": 0.5e-3})
    run = simulate(p, series=True)
    s = run.series
    below = s["p"] < p.environment.ambient_pressure
    assert below.any(), "the case must go below ambient"
    assert s["tension"].min() >= 0.0  # was -43 N: the cable pushed
    assert run.result.slack_cable_time == pytest.approx(below.sum() * p.solver.dt, rel=1e-9)
    starts = int(np.count_nonzero(below[1:] & ~below[:-1]) + below[0])
    assert run.result.slack_cable_intervals == starts >= 1
    assert simulate(BASE, series=False).result.slack_cable_time == 0.0


def test_batch_outcomes_and_new_fields_match_the_single_runs(runs):
    batch = simulate_batch(list(CASES.values()))
    for i, name in enumerate(CASES):
        want = simulate(CASES[name], series=False).result  # the same (adaptive) path, one at a time
        assert want.outcome == runs[name].result.outcome, name  # and the fixed-step run ends the same way
        got = batch.result(i)
        assert got.outcome == want.outcome, name
        assert got.slack_cable_intervals == want.slack_cable_intervals, name
        for field in ("lift_off_speed", "speed_margin", "slack_cable_time", "peak_launch_accel_g", "settle_time"):
            np.testing.assert_allclose(getattr(got, field), getattr(want, field), rtol=1e-9, equal_nan=True, err_msg=f"{name}: {field}")


def test_arm_check_refuses_a_short_margin():
    """The default 50 kg case flies at 17.5 m/s over a 15.6 m/s lift-off speed (margin 1.12);
    a lift coefficient of 0.7 raises the lift-off speed to 15.6 sqrt(0.865 / 0.7) = 17.35 m/s."""
    ok = simulate(config.build({"solver.t_max": 1.0}, BASE), series=False).result
    assert arm_check(BASE, ok) is None
    weak = config.build({"uav.lift_coefficient": 0.7, "solver.t_max": 1.0}, BASE)
    res = simulate(weak, series=False).result
    want_margin = res.launch_speed / math.sqrt(2 * 50 * 9.80665 / (1.225 * 3.8 * 0.7))
    assert want_margin < 1.1
    reason = arm_check(weak, res)
    assert reason is not None and "uav.min_speed_margin" in reason and f"{want_margin:.3f}" in reason
    assert arm_check(weak, res, ArmLimits(min_speed_margin=1.0)) is None
    floor = arm_check(BASE, ok, ArmLimits(min_launch_speed=18.0))
    assert floor is not None and "uav.min_launch_speed" in floor
    accel = arm_check(BASE, ok, ArmLimits(max_accel_g=5.0))
    assert accel is not None and "uav.max_accel_g" in accel
    none = simulate(CASES["no_launch_release"], series=False).result
    assert "no launch" in arm_check(CASES["no_launch_release"], none)


def test_arm_predict_names_value_and_limit_for_every_refusal():
    """model.arm.predict (the node's arm check): each refusal a sentence with the value and the
    limit. The rollback case ends at the rear stop at once, not at solver.t_max (30 s), so
    "no separation within solver.t_max" would be untrue."""
    from catapult_twin.model.arm import predict

    run, why = predict(CASES["no_launch_rollback"])
    assert run.separation is None and run.rear_stop is not None and run.rear_stop.t < 0.01
    assert why.startswith("predicted no launch: the trolley rolls back onto its start buffer (travel below 0 m) at t = 0.000 s"), why
    assert "launcher.elevation_deg = 30 deg" in why and "solver.t_max" not in why, why
    _, why = predict(CASES["no_launch_release"])
    assert why.startswith("predicted no launch: launch speed 0.00 m/s at separation is not above 0 m/s"), why
    _, why = predict(config.build({"solver.t_max": 0.2}, BASE))
    assert why == "predicted no separation within solver.t_max = 0.2 s", why
    # 0.4 MPa: launch speed ~13.2 m/s against the 15.6 m/s lift-off speed of docs/model.md §10
    low = config.build({"receiver.charge_pressure_gauge": 0.4e6}, BASE)
    run, why = predict(low)
    lift_off = math.sqrt(2 * 50 * GRAVITY / (1.225 * 3.8 * 0.865))
    margin = run.result.launch_speed / lift_off
    assert margin < 1.0 and run.result.speed_margin == pytest.approx(margin, rel=1e-12)
    assert why == (
        f"predicted speed margin {margin:.3f} (launch speed {run.result.launch_speed:.2f} m/s over "
        f"lift-off speed {lift_off:.2f} m/s) is below uav.min_speed_margin = 1.1"
    ), why
    assert predict(low, ArmLimits(min_speed_margin=0.8))[1] is None
