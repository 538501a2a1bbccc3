"""The launch logic on the core, in-process and in virtual time (no DDS, no wall clock).

Every expectation is written here from msg_docs/ (the state table, faults.md's timeouts, the
charge formula of twin/charging.py's docstring worked by hand) or computed independently
(``independent.solve``, the settling criterion applied to the recorded samples), never read
from the code's own tables or constants.
"""

from __future__ import annotations

import math

import independent
import pytest

from catapult_twin.client.errors import ParameterRefusedError, TwinFaultError
from catapult_twin.client.in_process import InProcessTwin
from catapult_twin.model import config
from catapult_twin.plugin_api.events import TwinObserver

pytestmark = pytest.mark.timeout(60)

STATES = ("SAFE", "CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "FAULT")
COMMANDS = ("arm", "release", "abort", "reset", "clear_fault")
#: msg_docs/state_machine.md, "Commands": the accepted (state, command) pairs and where they lead.
ACCEPTED = {
    ("SAFE", "arm"): "CHARGING",
    ("CHARGING", "abort"): "SAFE",
    ("ARMED", "release"): "LAUNCHING",
    ("ARMED", "abort"): "SAFE",
    ("LAUNCHED", "reset"): "SAFE",
    ("FAULT", "clear_fault"): "SAFE",
}
#: msg_docs/faults.md: a charge that has not completed after 1.5 x its nominal duration + 2 s.
CHARGE_TIMEOUT_FACTOR, CHARGE_TIMEOUT_MARGIN_S = 1.5, 2.0
#: msg_docs/faults.md: locks that hold are a FAULT 1 s after the release.
LOCK_RELEASE_TIMEOUT_S = 1.0
#: The paper's compressor (150 L/min of free air), m^3/s; the node's default compressor.free_air_flow.
PAPER_FLOW = 150e-3 / 60
#: docs/model.md, settling: |v| < 0.05 m/s and |a| < 0.5 m/s^2 held for 0.1 s.
SETTLE_SPEED, SETTLE_ACCEL, SETTLE_WINDOW = 0.05, 0.5, 0.1


class Samples(TwinObserver):
    """Every physics sample with its stamp, and the state changes with theirs."""

    def __init__(self):
        self.samples, self.states = [], []

    def on_sample(self, sample, stamp_ns):
        self.samples.append((stamp_ns, sample))

    def on_state(self, state, previous, reason, stamp_ns):
        self.states.append((stamp_ns, state, reason))


def _in_state(state: str, **values) -> InProcessTwin:
    """A twin driven into ``state`` (instant charge unless ``values`` say otherwise)."""
    if state == "CHARGING":  # the paper's compressor: about two minutes of charge
        tw = InProcessTwin({"compressor.free_air_flow": PAPER_FLOW, **values})
        assert tw.arm()
        return tw
    tw = InProcessTwin({"charge.instant": True, **values})
    if state == "SAFE":
        return tw
    if state == "FAULT":
        tw.inject_fault("lock_release_fails", True)
    assert tw.arm()
    tw.wait_for_state("ARMED")
    if state == "ARMED":
        return tw
    assert tw.release()
    if state == "FAULT":
        tw.wait_for_state("FAULT", timeout=3.0)
        tw.inject_fault("lock_release_fails", False)
        return tw
    if state == "LAUNCHING":
        return tw
    tw.wait_for_state("BRAKING" if state == "BRAKING" else "LAUNCHED", timeout=30.0)
    return tw


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("command", COMMANDS)
def test_every_cell_of_the_state_table(state, command):
    tw = _in_state(state)
    assert tw.state == state
    result = tw.command(command)
    target = ACCEPTED.get((state, command))
    assert result.success == (target is not None), result.message
    assert tw.state == (target or state), result.message


def test_charge_takes_the_isothermal_time_and_its_timeout_is_1_5x_plus_2_s():
    p = config.load()
    p0, gauge = p.environment.ambient_pressure, p.receiver.charge_pressure_gauge
    gas_volume = p.receiver.volume + p.cylinder.dead_length * math.pi * p.cylinder.bore**2 / 4
    nominal = gauge * gas_volume / (p0 * PAPER_FLOW)  # dp/dt = p0 Q / V, by hand
    tw = InProcessTwin({"compressor.free_air_flow": PAPER_FLOW})
    start = tw.time
    assert tw.arm()
    tw.wait_for_state("ARMED", timeout=nominal + 1.0)
    assert tw.time - start == pytest.approx(nominal, abs=0.011)  # one 10 ms charge tick
    tw.abort()

    # half the flow: the charge would take twice as long, past 1.5 x nominal + 2 s: FAULT then
    tw.inject_fault("compressor_flow_factor", 0.5)
    start = tw.time
    assert tw.arm()
    with pytest.raises(TwinFaultError, match="charge_timeout"):
        tw.wait_for_state("ARMED", timeout=3 * nominal)
    assert tw.time - start == pytest.approx(CHARGE_TIMEOUT_FACTOR * nominal + CHARGE_TIMEOUT_MARGIN_S, abs=0.011)
    assert tw.clear_fault().success is False  # the cause is still switched on
    tw.inject_fault("compressor_flow_factor", 1.0)
    assert tw.clear_fault()


def test_valve_stuck_closed_times_out_an_instant_charge_at_the_2_s_margin():
    tw = InProcessTwin({"charge.instant": True})
    tw.inject_fault("valve_stuck_closed", True)
    start = tw.time
    assert tw.arm()
    with pytest.raises(TwinFaultError, match="valve stuck closed"):
        tw.wait_for_state("ARMED", timeout=5.0)
    assert tw.time - start == pytest.approx(CHARGE_TIMEOUT_MARGIN_S, abs=0.011)


def test_locks_that_hold_fault_after_the_lock_release_timeout():
    tw = InProcessTwin({"charge.instant": True})
    tw.inject_fault("lock_release_fails", True)
    assert tw.arm()
    tw.wait_for_state("ARMED")
    start = tw.time
    assert tw.release()
    with pytest.raises(TwinFaultError, match="locks did not release"):
        tw.wait_for_state("BRAKING", timeout=3.0)
    assert tw.time - start == pytest.approx(LOCK_RELEASE_TIMEOUT_S, abs=0.011)
    assert not tw.clear_fault()
    tw.inject_fault("lock_release_fails", False)
    assert tw.clear_fault() and tw.state == "SAFE"


def test_faults_are_read_at_arm_not_at_release():
    # a worn seal switched on after arm changes the next launch, not this one
    nominal = InProcessTwin({"charge.instant": True})
    nominal.arm()
    nominal.wait_for_state("ARMED")
    nominal.release()
    v_nominal = nominal.launch_speed(timeout=5.0)

    tw = InProcessTwin({"charge.instant": True})
    tw.arm()
    tw.wait_for_state("ARMED")
    tw.inject_fault("piston_gap", 0.0001)
    tw.inject_fault("uav_hang_up", True)
    tw.release()
    assert tw.launch_speed(timeout=5.0) == v_nominal
    tw.wait_for_state("LAUNCHED", timeout=30.0)
    tw.reset()
    tw.inject_fault("uav_hang_up", False)
    tw.arm()
    tw.wait_for_state("ARMED")
    tw.release()
    assert tw.launch_speed(timeout=5.0) < v_nominal  # the leak of the worn seal from this launch on


def test_the_launch_speed_is_the_independent_solvers():
    p = config.load()
    expected = independent.solve(p).launch_speed
    tw = InProcessTwin({"charge.instant": True})
    tw.arm()
    tw.wait_for_state("ARMED")
    tw.release()
    # the node's fixed RK4 at 1 ms agrees with DOP853 at rtol 1e-11 to ~1e-9 (README, the offline model)
    assert tw.launch_speed(timeout=5.0) == pytest.approx(expected, rel=1e-8)
    report = tw.report(timeout=30.0)
    assert report["outcome"] == "settled"
    assert report["launch_speed"] == tw.launch_speed()


def test_launched_comes_when_the_settling_window_has_passed():
    obs = Samples()
    tw = InProcessTwin({"charge.instant": True}, observers=[obs])
    tw.arm()
    tw.wait_for_state("ARMED")
    tw.release()
    tw.wait_for_state("LAUNCHED", timeout=30.0)
    launched_ns = next(stamp for stamp, state, _ in obs.states if state == "LAUNCHED")
    # the first sample after separation from which |v| and |a| stay below the thresholds for 0.1 s
    after = [(stamp, s) for stamp, s in obs.samples if not s.attached]
    quiet_since = None
    settle_ns = None
    for stamp, s in after:
        if abs(s.d.v) < SETTLE_SPEED and abs(s.d.a) < SETTLE_ACCEL:
            quiet_since = stamp if quiet_since is None else quiet_since
            if stamp - quiet_since >= SETTLE_WINDOW * 1e9 - 1e3:
                settle_ns = stamp
                break
        else:
            quiet_since = None
    assert settle_ns is not None, "the samples never settled"
    # LAUNCHED is stamped at the wake-up that ran the settling step: within one loop period (2 ms)
    assert 0 <= launched_ns - settle_ns <= 2_000_000


@pytest.mark.parametrize(
    ("values", "reason"),
    [
        ({"uav.max_accel_g": 1.0}, "uav.max_accel_g"),
        ({"uav.min_launch_speed": 30.0}, "uav.min_launch_speed"),
        ({"uav.mass": 80.0}, "uav.min_speed_margin"),
    ],
    ids=["peak_g", "min_speed", "margin"],
)
def test_arm_refusals_name_the_limit(values, reason):
    tw = InProcessTwin({"charge.instant": True, **values})
    result = tw.arm()
    assert not result.success and reason in result.message
    assert tw.state == "SAFE"
    assert tw.prediction()["accepted"] is False


def test_parameter_refusals():
    tw = _in_state("ARMED")
    with pytest.raises(ParameterRefusedError, match=r"uav.mass can be set only in SAFE \(state is ARMED\)"):
        tw.set_params({"uav.mass": 60.0})
    with pytest.raises(ParameterRefusedError, match="time_scale is read at start only"):
        tw.set_params({"time_scale": 2.0})
    with pytest.raises(ParameterRefusedError, match=r"did you mean uav\.mass"):
        tw.set_params({"uav.mas": 60.0})
    with pytest.raises(ParameterRefusedError, match=r"publish_rate = 0.5: out of range, allowed \[1, 1000\] Hz"):
        tw.set_params({"publish_rate": 0.5})
    tw.set_params({"publish_rate": 100.0})  # any state
    assert tw.get_params("publish_rate") == {"publish_rate": 100.0}


@pytest.mark.parametrize(("fault", "name"), [("cable_break_at", "cable_break"), ("uav_hang_up", "uav_hang_up")])
def test_physics_faults_end_in_fault(fault, name):
    tw = InProcessTwin({"charge.instant": True})
    tw.inject_fault(fault, 1.0 if fault == "cable_break_at" else True)
    tw.arm()
    tw.wait_for_state("ARMED")
    tw.release()
    with pytest.raises(TwinFaultError, match=name):
        tw.wait_for_state("LAUNCHED", timeout=30.0)
    assert not tw.clear_fault()  # the cause is still switched on


def test_the_same_inputs_give_the_same_samples_bit_for_bit():
    def run():
        obs = Samples()
        tw = InProcessTwin({"charge.instant": True, "uav.mass": 40.0}, observers=[obs])
        tw.arm()
        tw.wait_for_state("ARMED")
        tw.advance(0.123)
        tw.release()
        tw.wait_for_state("LAUNCHED", timeout=30.0)
        return [(stamp, s.t, tuple(float(x) for x in (s.d.s, s.d.v, s.d.p, s.d.T, s.d.a))) for stamp, s in obs.samples], tw.report()

    first, second = run(), run()
    assert first[0] == second[0]
    assert first[1] == second[1]


def test_a_launch_that_would_stall_is_refused_when_the_climb_out_is_checked():
    # 0.3 MPa gauge: 11.35 m/s, speed margin 0.73, below the polar's 1 g stall speed (docs/model.md
    # eq. 15.10: sqrt(2 W / (rho S C_L,max)), 12.7 m/s for 50 kg, 3.8 m^2, 1.3): it sinks to the ground
    values = {"charge.instant": True, "uav.min_speed_margin": 0.0, "receiver.charge_pressure_gauge": 300000.0}
    p = config.load()
    v_stall = math.sqrt(2 * p.uav.mass * 9.80665 / (p.environment.air_density * p.uav.wing_area * p.uav.max_lift_coefficient))
    assert InProcessTwin(values).arm(), "unchecked, the arm is accepted"
    tw = InProcessTwin({**values, "uav.check_flyout": True, "uav.min_flyout_height": -0.5})
    result = tw.arm()
    assert not result.success and "uav.min_flyout_height = -0.5 m" in result.message
    prediction = tw.prediction()
    assert prediction["launch_speed"] < v_stall
    assert prediction["flyout_min_height"] == pytest.approx(-p.flyout.release_height)  # on the ground
    # the nominal launch (17.5 m/s) climbs away: accepted with the check on
    assert InProcessTwin({"charge.instant": True, "uav.check_flyout": True, "uav.min_flyout_height": -0.5}).arm()
