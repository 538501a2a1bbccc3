"""The node against the rows of msg_docs/: topics, QoS, telemetry fields, reports,
the parameter tables and faults taken at arm. One node (default preset, fast compressor,
time_scale 10) serves the module; each test starts from SAFE and leaves it so.

Each test names the rows it checks in a ``# msg_docs/<page>: <row>`` comment
(test_msg_docs.py checks that every behaviour row of the pages is named by some test).
Expected physics comes from the model's own stepper at the node's step (the node's plumbing
is what is checked here; the model is checked against independent computations elsewhere),
and from closed forms where one exists.
"""

from __future__ import annotations

import ast
import functools
import itertools
import math
import re
import statistics
import time

import pytest
from conftest import next_domain_id
from diagnostic_msgs.msg import DiagnosticArray
from fault_node import report_values, values, wait_status
from geometry_msgs.msg import AccelStamped, Vector3Stamped, WrenchStamped
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, JointState, Temperature
from shared import REPO
from std_msgs.msg import Float64, String

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe, stamp_ns
from catapult_twin.model import LaunchStepper, config

pytestmark = [pytest.mark.ros]

NODE = "/catapult"
TIME_SCALE = 10.0
FLOW = 2.5  # m^3/s of free air: the 0.70 MPa charge in ~0.11 s of node time (test speed)
#: Parameters this node is started with, not at their documented defaults.
OVERRIDDEN = {"compressor.free_air_flow": FLOW, "time_scale": TIME_SCALE, "log.enabled": False, "mavlink.enabled": False}
ARGS = [arg for name, value in OVERRIDDEN.items() for arg in ("-p", f"{name}:={str(value).lower() if isinstance(value, bool) else value}")]
DT = 0.001  # s: physics_dt default
AMBIENT, T0 = 101325.0, 293.15  # Pa, K: the default preset's environment
KELVIN = 273.15
G = 9.80665
STREAMS = {
    "joint_states": JointState, "pressure": FluidPressure, "temperature": Temperature, "trolley_accel": AccelStamped,
    "piston_accel": AccelStamped, "cable_angle": Vector3Stamped, "uav_aero": WrenchStamped,
}  # fmt: skip
LATCHED_TOPICS = {"state": String, "launch_speed": Float64, "launch_report": DiagnosticArray, "predicted_launch": DiagnosticArray}


def to_separation(**overrides):
    """The model's stepper at the node's step, run to separation (what the arm-time prediction covers)."""
    st = LaunchStepper(config.load(overrides=overrides), DT)
    while st.separation is None:
        st.step()
    return st


@functools.cache
def expected_samples() -> tuple:
    """The default preset's launch by the model's stepper at the node's step: every sample from release."""
    st = LaunchStepper(config.load(), DT)
    samples = [st.sample]
    st.run(record=samples.append)
    return st, samples


@pytest.fixture(scope="module")
def twin():
    domain = next_domain_id()
    with RawTwinProcess(domain, ARGS) as proc, RosProbe(domain) as ros:
        logs = {key: ros.subscribe_latched(f"{NODE}/{key}", kind) for key, kind in LATCHED_TOPICS.items()}
        logs |= {key: ros.subscribe(f"{NODE}/{key}", kind) for key, kind in STREAMS.items()}
        logs["diagnostics"] = ros.subscribe("/diagnostics", DiagnosticArray)
        logs["clock"] = ros.subscribe("/clock", Clock)
        ros.wait_for_service(f"{NODE}/arm", 30.0)
        ros.wait_for_state(f"{NODE}/state", "SAFE", 30.0)
        yield proc, ros, logs


@pytest.fixture
def live(twin):
    """The module's node in SAFE, no fault on and the preset's t_max; restored afterwards."""
    proc, ros, logs = twin
    assert proc.alive(), proc.stderr()
    yield ros, logs
    state = logs["state"][-1][1].data
    if state in ("LAUNCHING", "BRAKING"):
        ros.wait_for(lambda: logs["state"][-1][1].data in ("LAUNCHED", "FAULT"), 30.0, "the launch to end")
        state = logs["state"][-1][1].data
    command = {"FAULT": "clear_fault", "LAUNCHED": "reset", "CHARGING": "abort", "ARMED": "abort"}.get(state)
    from catapult_twin.twin.faults import FAULT_KEYS

    results = ros.set_parameters(NODE, {k.name: k.default for k in FAULT_KEYS})
    assert all(r.successful for r in results), [r.reason for r in results]
    if command:
        assert ros.trigger(f"{NODE}/{command}").success
    ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
    restore = {"solver.t_max": 30.0, "compressor.free_air_flow": FLOW, "receiver.charge_pressure_gauge": 0.7e6, "uav.min_speed_margin": 1.1}
    results = ros.set_parameters(NODE, restore)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert proc.alive(), proc.stderr()


def set_ok(ros: RosProbe, values: dict) -> None:
    results = ros.set_parameters(NODE, values)
    assert all(r.successful for r in results), [r.reason for r in results]


def since(log: list, t0: float) -> list:
    return [m for t, m in log if t >= t0]


def arm_and_release(ros: RosProbe, end: str = "LAUNCHED") -> None:
    r = ros.trigger(f"{NODE}/arm")
    assert r.success, r.message
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    r = ros.trigger(f"{NODE}/release")
    assert r.success, r.message
    ros.wait_for_state(f"{NODE}/state", end, 30.0)


# --- topics.md ------------------------------------------------------------------------------
def test_topic_qos_is_as_documented(live):
    # msg_docs/topics.md: ~/state, ~/launch_speed, ~/launch_report, ~/predicted_launch (latched:
    # reliable, transient_local); the seven streams and /diagnostics (stream: reliable, volatile);
    # /clock (reliable, volatile) -- history depth is not visible through discovery
    ros, _ = live
    expected = {f"{NODE}/{k}": DurabilityPolicy.TRANSIENT_LOCAL for k in LATCHED_TOPICS}
    expected |= {f"{NODE}/{k}": DurabilityPolicy.VOLATILE for k in STREAMS}
    expected |= {"/diagnostics": DurabilityPolicy.VOLATILE, "/clock": DurabilityPolicy.VOLATILE}
    for topic, durability in expected.items():
        infos = ros.wait_for(
            lambda topic=topic: [i for i in ros.node.get_publishers_info_by_topic(topic) if i.node_name == "catapult"], 10.0, f"the node's publisher of {topic}"
        )
        qos = infos[0].qos_profile
        assert (qos.reliability, qos.durability) == (ReliabilityPolicy.RELIABLE, durability), topic


def test_telemetry_before_release_is_at_rest_and_ambient(live):
    # msg_docs/topics.md: ~/joint_states (all zeros before release), ~/pressure (ambient when
    # vented), ~/temperature (°C: T0 - 273.15 = 20.0 until release), ~/uav_aero (zeros at rest)
    ros, logs = live
    t0 = time.monotonic()
    got = ros.wait_for(lambda: all(len(since(logs[k], t0)) >= 3 for k in STREAMS) and {k: since(logs[k], t0) for k in STREAMS}, 10.0, "3 rounds of every stream")
    for m in got["joint_states"]:
        assert list(m.name) == ["trolley", "piston"]
        assert list(m.position) == list(m.velocity) == list(m.effort) == [0.0, 0.0]
    for m in got["pressure"]:
        assert (m.fluid_pressure, m.variance, m.header.frame_id) == (AMBIENT, 0.0, "receiver")
    for m in got["temperature"]:
        assert m.temperature == pytest.approx(T0 - KELVIN, abs=1e-12) and m.temperature == pytest.approx(20.0, abs=1e-12)
        assert (m.variance, m.header.frame_id) == (0.0, "receiver")
    for m in got["uav_aero"]:
        f, tq = m.wrench.force, m.wrench.torque
        assert (f.x, f.y, f.z, tq.x, tq.y, tq.z, m.header.frame_id) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, "uav")


def test_launch_telemetry_is_the_models_sample_at_its_physics_stamp(live):
    # msg_docs/topics.md: ~/joint_states, ~/pressure, ~/temperature, ~/trolley_accel,
    # ~/piston_accel, ~/cable_angle, ~/uav_aero -- each field of each stream while the physics
    # runs is the model's quantity at the sample its stamp names (release + k dt); the
    # temperature in °C; ~/launch_speed and ~/launch_report once per launch, the report stamped
    # at separation
    ros, logs = live
    lost_before = int(ros.loop_status(time.monotonic() - 2.0, "before the launch")["lost_steps"])
    t0 = time.monotonic()
    arm_and_release(ros)
    launched = logs["state"][-1][0]
    st, samples = expected_samples()
    report_msg = ros.wait_for(lambda: since(logs["launch_report"], t0), 5.0, "the launch report")[-1]
    assert len(since(logs["launch_speed"], t0)) == 1 and len(since(logs["launch_report"], t0)) == 1
    assert since(logs["launch_speed"], t0)[0].data == st.separation.v
    lost = int(ros.loop_status(time.monotonic(), "after the launch")["lost_steps"]) - lost_before
    final_k = len(samples) - 1
    # the settled sample goes out right after the report: on a loaded host it may still be on its way
    final_key = (samples[final_k].d.s, samples[final_k].d.v)
    ros.wait_for(
        lambda: any((m.position[0], m.velocity[0]) == final_key for m in since(logs["joint_states"], t0)), 10.0, "the settled sample on ~/joint_states"
    )
    # each telemetry round is one sample of the model: its (s, v) names it exactly (the node runs
    # the same stepper); k = 0 (at rest, all zeros) is what goes out before release
    index = {(q.d.s, q.d.v): k for k, q in enumerate(samples) if k > 0}
    rounds: dict[int, int] = {}  # stamp -> sample index
    for m in since(logs["joint_states"], t0):
        key = (m.position[0], m.velocity[0])
        if key == (0.0, 0.0) or (rounds and max(rounds.values()) == final_k):
            continue  # at rest before release, or the final sample held after settling
        assert key in index, f"joint_states {key} is no sample of the model's launch"
        rounds[stamp_ns(m.header.stamp)] = index[key]
    # stamped on the physics grid, release + k dt: one offset for the whole launch, but for the
    # jumps of steps given up under load (lost_steps on /diagnostics), exactly that many ms
    offsets = [stamp - k * 1_000_000 for stamp, k in sorted(rounds.items())]
    jumps = [b - a for a, b in itertools.pairwise(offsets) if b != a]
    assert all(j > 0 and j % 1_000_000 == 0 for j in jumps) and sum(jumps) == lost * 1_000_000, (jumps, lost)
    if lost == 0:
        assert offsets[0] == stamp_ns(report_msg.header.stamp) - round(st.separation.t * 1e9), "the report is not stamped at separation"
    params = config.load()
    masses = params.uav.mass + params.trolley.mass, params.trolley.mass
    checked = dict.fromkeys(STREAMS, 0)
    for key in STREAMS:
        for m in since(logs[key], t0):
            k = rounds.get(stamp_ns(m.header.stamp))
            if k is None:
                continue  # before release, or the held final sample after settling (both stamped now)
            d, attached = samples[k].d, samples[k].attached
            checked[key] += 1
            if key == "joint_states":
                mass = masses[0] if attached else masses[1]
                assert list(m.position) == pytest.approx([d.s, d.x_p], rel=1e-12, abs=1e-15)
                assert list(m.velocity) == pytest.approx([d.v, d.v_p], rel=1e-12, abs=1e-15)
                assert list(m.effort) == pytest.approx([mass * d.a, d.tension], rel=1e-12, abs=1e-12)
            elif key == "pressure":
                assert m.fluid_pressure == pytest.approx(d.p, rel=1e-12)  # absolute Pa
            elif key == "temperature":
                assert m.temperature == pytest.approx(d.T - KELVIN, rel=1e-12)  # °C
            elif key in ("trolley_accel", "piston_accel"):
                lin, ang = m.accel.linear, m.accel.angular
                assert lin.x == pytest.approx(d.a if key == "trolley_accel" else d.a_p, rel=1e-12)
                assert (lin.y, lin.z, ang.x, ang.y, ang.z, m.header.frame_id) == (0.0, 0.0, 0.0, 0.0, 0.0, "guides")
            elif key == "cable_angle":
                v = m.vector
                assert (v.x, v.y, v.z) == pytest.approx((d.beta, math.degrees(d.beta), 0.0), rel=1e-12, abs=1e-15)
                assert m.header.frame_id == "guides"
            else:
                f = m.wrench.force
                want = (d.thrust - d.drag, d.drag, d.lift) if attached else (0.0, 0.0, 0.0)
                assert (f.x, f.y, f.z) == pytest.approx(want, rel=1e-12, abs=1e-12)
    n_rounds = final_k * DT * 200.0 / TIME_SCALE  # publish_rate 200 Hz of wall time on the physics grid
    for key, n in checked.items():
        assert n >= 0.8 * n_rounds, (key, n, n_rounds)
    assert max(rounds.values()) == final_k, "no round with the settled sample"
    held = ros.wait_for(lambda: [m for t, m in logs["joint_states"] if t > launched + 0.1], 5.0, "a round after settling")
    assert all(m.position[0] == samples[-1].d.s and stamp_ns(m.header.stamp) >= max(rounds) for m in held), "after settling the final sample is held"
    # temperature, independently: 20.0 °C at release; never below the adiabat at the largest volume
    temps = [m.temperature for m in since(logs["temperature"], t0)]
    assert min(temps) >= st.result().min_temperature - KELVIN - 1e-9
    assert max(temps) == pytest.approx(20.0, abs=1e-9)
    # the report: every LaunchResult field, the model's values, level OK
    (report,) = report_msg.status
    assert report.level == b"\x00" and re.fullmatch(r"launch \d+", report.message), (report.level, report.message)
    assert report.name == f"{NODE}: launch report" and report.hardware_id == "catapult"
    got = report_values(report_msg)
    assert list(got) == list(st.result().to_dict()), "every LaunchResult field, in its order"
    for name, value in st.result().to_dict().items():
        if name == "outcome":  # text: one of settled, rear_stop, end_stop, not_settled, no_launch
            assert got[name] == value == "settled", got[name]
        else:
            assert got[name] == pytest.approx(value if value is not None else math.nan, rel=1e-12, nan_ok=True), name


def test_reset_vents_and_holds_nothing(live):
    # msg_docs/services.md: ~/reset (vents, re-engages the locks: -> SAFE); msg_docs/state_machine.md:
    # LAUNCHED (held until reset), SAFE (receiver vented to ambient)
    ros, logs = live
    arm_and_release(ros)
    final = logs["joint_states"][-1][1]
    assert final.position[0] > 4.0  # the settled trolley near the pulley, held
    r = ros.trigger(f"{NODE}/reset")
    assert r.success and r.message == "reset: LAUNCHED -> SAFE", r.message
    t1 = time.monotonic()
    ros.wait_for_state(f"{NODE}/state", "SAFE", 5.0)
    # what was in flight at the reset may still come; then the vented receiver, the trolley at rest
    vented = ros.wait_for(lambda: next((t for t, m in logs["pressure"] if t >= t1 and m.fluid_pressure == AMBIENT), None), 5.0, "the vented pressure")
    ros.wait_for(lambda: len(since(logs["pressure"], vented)) >= 5 and len(since(logs["joint_states"], vented + 0.05)) >= 5, 5.0, "telemetry after reset")
    assert all(m.fluid_pressure == AMBIENT for m in since(logs["pressure"], vented))
    assert all(list(m.position) == [0.0, 0.0] for m in since(logs["joint_states"], vented + 0.05))


def test_launch_report_warns_when_t_max_passes_unsettled(live):
    # msg_docs/topics.md: ~/launch_report (level WARN if not settled by solver.t_max);
    # msg_docs/state_machine.md: LAUNCHED (the trolley has settled, or solver.t_max passed);
    # msg_docs/parameters.md notes: solver.t_max bounds a launch in the node (settle_time = nan)
    ros, logs = live
    set_ok(ros, {"solver.t_max": 1.0})  # separation at 0.44 s, settling ~7 s
    t0 = time.monotonic()
    arm_and_release(ros)
    assert [m.data for m in since(logs["state"], t0)] == ["CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED"]
    msg = ros.wait_for(lambda: since(logs["launch_report"], t0), 5.0, "the launch report")[-1]
    (report,) = msg.status
    assert report.level == b"\x01", report.level  # WARN
    assert report.message.endswith(": not settled by solver.t_max"), report.message
    got = report_values(msg)
    assert math.isnan(got["settle_time"]) and got["outcome"] == "not_settled", got["outcome"]
    st, _ = expected_samples()
    assert got["launch_speed"] == st.separation.v
    # the physics ran exactly to t_max: the held sample is the model's at t = 1.000 s
    _, samples = expected_samples()
    at_t_max = samples[round(1.0 / DT)].d
    assert abs(samples[round(1.0 / DT)].t - 1.0) < 1e-9
    held = ros.wait_for(lambda: [m for t, m in logs["joint_states"] if t > logs["state"][-1][0] + 0.1], 5.0, "a round after LAUNCHED")
    assert all((m.position[0], m.velocity[0]) == (at_t_max.s, at_t_max.v) for m in held)


def test_arm_is_refused_without_a_separation_within_t_max(live):
    # msg_docs/services.md: ~/arm (refused: no separation within solver.t_max);
    # msg_docs/topics.md: ~/predicted_launch (at every arm that reaches the prediction, refused too)
    ros, logs = live
    set_ok(ros, {"solver.t_max": 0.2})  # the UAV leaves at 0.44 s
    t0 = time.monotonic()
    r = ros.trigger(f"{NODE}/arm")
    assert not r.success and "no separation within solver.t_max = 0.2 s" in r.message, r.message
    pred = ros.wait_for(lambda: since(logs["predicted_launch"], t0), 5.0, "the refused prediction")[-1]
    (st,) = pred.status
    assert st.level == b"\x02" and st.message.startswith("arm refused: ") and values(st)["accepted"] == "false"
    assert math.isnan(float(values(st)["launch_speed"]))
    assert [m.data for _, m in logs["state"]][-1] == "SAFE"


def test_predicted_launch_carries_the_documented_values(live):
    # msg_docs/topics.md: ~/predicted_launch (values up to separation, accepted, the limits used;
    # stamped at the arm request)
    ros, logs = live
    t0 = time.monotonic()
    r = ros.trigger(f"{NODE}/arm")
    assert r.success, r.message
    pred = ros.wait_for(lambda: since(logs["predicted_launch"], t0), 5.0, "the prediction")[-1]
    (st,) = pred.status
    assert st.level == b"\x00" and st.message == "arm accepted" and st.name == f"{NODE}: predicted launch"
    v = values(st)
    documented = [
        "launch_speed", "peak_launch_accel_g", "separation_time", "separation_travel", "pressure_at_separation",
        "peak_cable_tension", "peak_piston_accel", "min_temperature", "lift_off_speed", "speed_margin", "flyout_min_height",
        "accepted", "receiver.charge_pressure_gauge", "uav.max_accel_g", "uav.min_speed_margin", "uav.min_launch_speed",
        "uav.min_flyout_height",
    ]  # fmt: skip
    assert list(v) == documented
    assert v["flyout_min_height"] == "nan" and v["uav.min_flyout_height"] == "-inf"  # uav.check_flyout off: not flown
    # The prediction is the adaptive kernel's (model.arm.predict), the launch the fixed 1 ms
    # steps: they agree to the offline model's accuracy, not to the bit. Launch speed: 1e-7
    # relative to the exact solution documented, 2.8e-7 measured against the 1 ms steps for
    # this preset (the kernel's RTOL_PREDICTION); separation time within the step's location
    # (8e-7); peaks and the lowest temperature are read on the 1 ms grid by the stepper and
    # inside the step by the kernel (1e-5..1e-4).
    tolerance = {"launch_speed": 1e-6, "speed_margin": 1e-6, "separation_time": 1e-5, "separation_travel": 1e-6,
                 "pressure_at_separation": 1e-6, "peak_launch_accel_g": 1e-6, "peak_cable_tension": 1e-6,
                 "peak_piston_accel": 1e-3, "min_temperature": 1e-3, "lift_off_speed": 1e-12}  # fmt: skip
    result = to_separation().result()
    for key in documented[:10]:
        assert float(v[key]) == pytest.approx(getattr(result, key), rel=tolerance[key]), key
    # docs/model.md eq. 10.4: lift-off speed sqrt(2 M g cos(phi) / (rho S Cy)), here from the preset's numbers
    # (M 50 kg, S 3.8 m^2, Cy 0.865, rho 1.225 kg/m^3, phi 0)
    lift_off = math.sqrt(2.0 * 50.0 * G * math.cos(0.0) / (1.225 * 3.8 * 0.865))
    assert float(v["lift_off_speed"]) == pytest.approx(lift_off, rel=1e-12)
    assert float(v["speed_margin"]) == pytest.approx(float(v["launch_speed"]) / lift_off, rel=1e-12)
    assert (v["accepted"], float(v["receiver.charge_pressure_gauge"]), float(v["uav.max_accel_g"])) == ("true", 0.7e6, 10.0)
    assert (float(v["uav.min_speed_margin"]), float(v["uav.min_launch_speed"])) == (1.1, 0.0)


def test_arm_is_refused_below_the_speed_margin(live):
    # msg_docs/services.md: ~/arm (refused: predicted speed margin below uav.min_speed_margin,
    # default 1.1; the absolute floor uav.min_launch_speed is off by default)
    ros, logs = live
    set_ok(ros, {"receiver.charge_pressure_gauge": 0.4e6})  # the default UAV flies at 15.6 m/s; this gives ~13 m/s
    t0 = time.monotonic()
    r = ros.trigger(f"{NODE}/arm")
    speed = to_separation(**{"receiver.charge_pressure_gauge": 0.4e6}).separation.v
    lift_off = math.sqrt(2.0 * 50.0 * G / (1.225 * 3.8 * 0.865))
    assert speed / lift_off < 1.0
    assert not r.success
    assert r.message == (
        f"arm refused: predicted speed margin {speed / lift_off:.3f} (launch speed {speed:.2f} m/s over "
        f"lift-off speed {lift_off:.2f} m/s) is below uav.min_speed_margin = 1.1"
    ), r.message
    pred = values(ros.wait_for(lambda: since(logs["predicted_launch"], t0), 5.0, "the refused prediction")[-1].status[0])
    assert pred["accepted"] == "false" and float(pred["speed_margin"]) == pytest.approx(speed / lift_off, rel=1e-6)
    # the margin is a setting: 0.8 lets this launch through
    set_ok(ros, {"uav.min_speed_margin": 0.8})
    r = ros.trigger(f"{NODE}/arm")
    assert r.success, r.message


def test_a_fault_set_while_charging_or_armed_applies_to_the_next_launch_only(live):
    # msg_docs/faults.md: faults are taken when the launch is armed; a change while CHARGING/ARMED
    # applies to the next launch (fault.valve_stuck_closed set while CHARGING, fault.cable_break_at
    # and fault.piston_gap set while ARMED)
    ros, logs = live
    # the worn seal's launch (16.3 m/s) is below the default speed margin 1.1 (17.2 m/s): let it through
    set_ok(ros, {"compressor.free_air_flow": 0.01, "uav.min_speed_margin": 1.0})  # a 28 s charge of node time: CHARGING lasts ~2.8 s wall
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "CHARGING", 5.0)
    set_ok(ros, {"fault.valve_stuck_closed": True})
    assert logs["state"][-1][1].data == "CHARGING", "the set was not made while CHARGING"
    ros.wait_for_state(f"{NODE}/state", "ARMED", 30.0)  # this charge ignores the stuck valve
    set_ok(ros, {"fault.cable_break_at": 2.0, "fault.piston_gap": 0.5e-3})
    t1 = time.monotonic()
    assert ros.trigger(f"{NODE}/release").success
    ros.wait_for_state(f"{NODE}/state", "LAUNCHED", 30.0)  # no cable break in this launch
    st, _ = expected_samples()
    assert since(logs["launch_speed"], t1)[-1].data == st.separation.v  # and no leak either
    # the next launch takes them all: the valve first
    assert ros.trigger(f"{NODE}/reset").success
    ros.wait_for_state(f"{NODE}/state", "SAFE", 5.0)
    set_ok(ros, {"compressor.free_air_flow": FLOW})
    t2 = time.monotonic()
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "FAULT", 20.0)
    wait_status(ros, ": faults", lambda s: "charge_timeout" in s.message and "valve stuck closed" in s.message, 5.0, "the charge timeout", t2)
    set_ok(ros, {"fault.valve_stuck_closed": False})
    assert ros.trigger(f"{NODE}/clear_fault").success
    ros.wait_for_state(f"{NODE}/state", "SAFE", 5.0)
    # then the worn seal (in the prediction) and the cable
    t3 = time.monotonic()
    assert ros.trigger(f"{NODE}/arm").success
    pred = values(ros.wait_for(lambda: since(logs["predicted_launch"], t3), 5.0, "the prediction")[-1].status[0])
    leaky = to_separation(**{"cylinder.piston_gap": 0.5e-3})
    # the adaptive prediction against the 1 ms launch: the model's accuracy (1e-7 measured here)
    assert float(pred["launch_speed"]) == pytest.approx(leaky.separation.v, rel=1e-6)
    assert leaky.separation.v < 0.97 * st.separation.v
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    assert ros.trigger(f"{NODE}/release").success
    ros.wait_for_state(f"{NODE}/state", "FAULT", 20.0)
    wait_status(ros, ": faults", lambda s: "cable parted at 2.000 m" in s.message, 5.0, "the cable break", t3)


# --- parameters.md --------------------------------------------------------------------------
def parameter_rows() -> list[dict[str, str]]:
    """Every row of the generated tables of msg_docs/parameters.md, as header -> cell."""
    rows, header = [], None
    for line in (REPO / "msg_docs" / "parameters.md").read_text().splitlines():
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))] if line.startswith("|") else None
        if cells and cells[0] == "name":
            header = cells
        elif cells and header and cells[0].startswith("`"):
            rows.append(dict(zip(header, cells, strict=True)))
        elif not cells:
            header = None
    return rows


def documented_default(cell: str):
    text = cell.strip("`")
    return {"true": True, "false": False}[text] if text in ("true", "false") else ast.literal_eval(text)


NUMBER = r"-?\d+(?:\.\d*)?(?:e[+-]?\d+)?"


def numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(NUMBER, text)]


def bounds(rng: str) -> tuple[float, float, bool, bool] | None:
    """(lo, hi, lo open, hi open) of a documented range cell ("(0, 10000] kg", "[0, 5]"), or None."""
    m = re.match(rf"([\[(])({NUMBER}), ({NUMBER})([\])])", rng)
    return (float(m[2]), float(m[3]), m[1] == "(", m[4] == ")") if m else None


def outside(rng: str, kind: type) -> list:
    """Values just outside a documented range cell."""
    if bounds(rng) is None:
        return []
    lo, hi, lo_open, hi_open = bounds(rng)
    if kind is int:  # the page prints bounds with %g (2.14748e+09): step well past the rounding
        return [int(lo) - 1, int(hi * 1.001) + 1]
    step = 1e-3 * max(1.0, hi - lo)
    return [lo if lo_open else lo - step, hi if hi_open else hi + step]


def test_every_parameter_row_default_range_and_when_settable(live):
    # msg_docs/parameters.md: every row of the name table (all four generated tables: physics
    # keys, node keys, fault.*, plug-in keys): the default the node starts with, a refusal just
    # outside the documented range naming key, value and bounds, and when it may be set
    ros, _ = live
    rows = parameter_rows()
    names = [r["name"].strip("`") for r in rows]
    assert len(names) == len(set(names)) > 50
    live_values = ros.get_parameters(NODE, names)
    for row, name in zip(rows, names, strict=True):
        default = documented_default(row.get("default (preset)", row.get("default")))
        want = OVERRIDDEN.get(name, default)
        assert live_values[name] == want and type(live_values[name]) is type(want), (name, live_values[name], want)
    for row, name in zip(rows, names, strict=True):
        when, rng, kind = row["when settable"], row["range"], type(live_values[name])
        if when.startswith("at start only"):
            (res,) = ros.set_parameters(NODE, {name: live_values[name]})
            assert not res.successful and name in res.reason, (name, res.reason)
            continue
        for bad in outside(rng, kind):
            (res,) = ros.set_parameters(NODE, {name: bad})
            assert not res.successful, f"{name} = {bad!r} outside {rng} was accepted"
            assert name in res.reason and any(n == pytest.approx(bad, rel=1e-9) for n in numbers(res.reason)), (name, bad, res.reason)
            assert all(any(n == pytest.approx(b, rel=1e-5) for n in numbers(res.reason)) for b in bounds(rng)[:2]), (name, rng, res.reason)
        if rng.startswith("one of "):
            (res,) = ros.set_parameters(NODE, {name: "no_such_choice"})
            choices = rng.removeprefix("one of ").split(" | ")
            assert not res.successful and all(c in res.reason for c in choices), (name, res.reason)
    assert ros.get_parameters(NODE, names) == live_values, "a refused value was applied"
    # in ARMED: SAFE-only keys refused with the documented reason, any-state keys taken
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    for row, name in zip(rows, names, strict=True):
        when = row["when settable"]
        if when.startswith("at start only"):
            continue
        (res,) = ros.set_parameters(NODE, {name: live_values[name]})
        if when == "SAFE only":
            assert not res.successful and res.reason == f"{name} can be set only in SAFE (state is ARMED); abort or reset first", (name, res.reason)
        else:
            assert when == "any state" and res.successful, (name, when, res.reason)


# --- /diagnostics (collected over the module's life: this test runs last) -------------------
def test_diagnostics_statuses_and_rate_as_documented(live):
    # msg_docs/topics.md: /diagnostics (1 Hz wall; statuses state, config, loop, faults with the
    # documented values); /clock (only with time_scale != 1: this node's scaled clock)
    ros, logs = live
    t0 = time.monotonic()
    ros.wait_for(lambda: len(logs["diagnostics"]) >= 4 and since(logs["diagnostics"], t0), 10.0, "4 /diagnostics messages, one in SAFE now")
    msgs = logs["diagnostics"]
    received = [t for t, _ in msgs]
    gaps = [b - a for a, b in itertools.pairwise(received)]
    assert statistics.median(gaps) == pytest.approx(1.0, abs=0.1), gaps  # a host freeze moves one, not the median
    stamps = [stamp_ns(m.header.stamp) * 1e-9 for _, m in msgs]
    node_gaps = [b - a for a, b in itertools.pairwise(stamps)]
    assert statistics.median(node_gaps) == pytest.approx(TIME_SCALE, rel=0.1), node_gaps  # stamped with the scaled clock
    last = msgs[-1][1]
    names = [s.name for s in last.status[:4]]
    assert names == [f"{NODE}: state", f"{NODE}: config", f"{NODE}: loop", f"{NODE}: faults"], names
    state, cfg, loop, faults = last.status[:4]
    assert list(values(state)) == ["state", "launch_number", "pressure_gauge", "faults"]
    assert values(state)["state"] == state.message == "SAFE" and values(state)["faults"] == "none"
    assert float(values(state)["pressure_gauge"]) == 0.0 and int(values(state)["launch_number"]) >= 1
    from catapult_twin.twin.keys import NODE_KEYS

    cfg_keys = ["uav.mass", "receiver.charge_pressure_gauge", "receiver.volume", "trolley.mass", "launcher.elevation_deg"]
    assert list(values(cfg)) == cfg_keys + [k.name for k in NODE_KEYS]
    assert float(values(cfg)["uav.mass"]) == 50.0 and float(values(cfg)["time_scale"]) == TIME_SCALE
    documented_loop = [
        "steps", "overruns", "lost_steps", "lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms", "own_lateness_p99_ms",
        "wake_stalls", "wake_stall_max_ms", "sleep_cpu_ms", "cpu_latency", "observer_errors", "internal_errors",
        "longest_steps_ms", "longest_jobs_ms", "longest_poll_ms", "longest_diagnostics_ms",
    ]  # fmt: skip
    assert sorted(values(loop)) == sorted(documented_loop)
    # the longest run of each part in this launch (~0.7 s of wall time at time_scale 10): the
    # steps and the 100 Hz poll ran; /diagnostics (1 Hz) maybe not; none took a whole second
    longest = {part: float(values(loop)[f"longest_{part}_ms"]) for part in ("steps", "jobs", "poll", "diagnostics")}
    assert longest["steps"] > 0.0 and longest["poll"] > 0.0, longest
    assert all(0.0 <= ms < 1000.0 for ms in longest.values()), longest
    assert int(values(loop)["steps"]) > 7000 and int(values(loop)["internal_errors"]) == 0
    assert loop.level == (b"\x01" if int(values(loop)["overruns"]) or int(values(loop)["lost_steps"]) else b"\x00")
    assert (faults.level, faults.message, values(faults)) == (b"\x00", "no faults", {"cause": "none"})
    # /clock: the node's scaled clock, many ticks a wall second (1 kHz, while idle at rest)
    clock = logs["clock"]
    assert len(clock) > 100
    ticks = [stamp_ns(m.clock) for _, m in clock]
    assert all(b >= a for a, b in itertools.pairwise(ticks))
