"""Fault injection on the live node (msg_docs/faults.md): each ``fault.*`` parameter and what it does.

One node (250 kg preset, fast compressor, time_scale 10) serves the module; every test
starts from SAFE with no fault switched on and leaves it so. Expected launch values come
from the offline model of the same parameters; the timing limits from faults.py's
documented constants.
"""

from __future__ import annotations

import math
import statistics
import time

import pytest
from conftest import free_udp_port, next_domain_id
from fault_node import (
    NODE,
    PRESET,
    START_TIMEOUT,
    client_logs,
    launch,
    node,
    offline,
    report_values,
    values,
    wait_status,
)
from shared import SPEED_RTOL_NODE, SPEED_RTOL_PREDICTION, independent_run

from catapult_twin.client.gcs import GroundStation
from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.log.reader import read
from catapult_twin.twin.faults import FAULT_KEYS

pytestmark = [pytest.mark.ros]

AMBIENT = 101325.0  # Pa, the preset's environment.ambient_pressure
DEFAULTS = {k.name: k.default for k in FAULT_KEYS}


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    domain = next_domain_id()
    directory = tmp_path_factory.mktemp("faults")
    with node(domain, directory) as proc, RosProbe(domain) as ros:
        logs = client_logs(ros)
        yield proc, ros, logs


@pytest.fixture
def live(twin):
    """The module's node in SAFE with no fault on; restores that afterwards."""
    proc, ros, logs = twin
    assert proc.alive(), proc.stderr()
    yield ros, logs
    results = ros.set_parameters(NODE, DEFAULTS)
    assert all(r.successful for r in results), [r.reason for r in results]
    state = logs["state"][-1][1].data
    if state != "SAFE":
        command = {"FAULT": "clear_fault", "LAUNCHED": "reset", "CHARGING": "abort", "ARMED": "abort"}.get(state)
        if command:
            ros.trigger(f"{NODE}/{command}")
        ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
    assert proc.alive(), proc.stderr()


def set_ok(ros: RosProbe, **values) -> None:
    names = {k.replace("__", "."): v for k, v in values.items()}
    results = ros.set_parameters(NODE, names)
    assert all(r.successful for r in results), [r.reason for r in results]


def fault_diag(ros, text: str, after: float, timeout: float = 5.0):
    """The ': faults' status at ERROR whose message contains ``text``."""
    return wait_status(ros, ": faults", lambda s: s.level == b"\x02" and text in s.message, timeout, f"/diagnostics faults ERROR with {text!r}", after)


def states_since(logs, t0: float) -> list[str]:
    return [m.data for t, m in logs["state"] if t >= t0]


def test_piston_gap_leaks_from_the_next_launch(live):
    # msg_docs/faults.md: fault.piston_gap
    ros, logs = live
    gap = 0.5e-3  # m: a worn seal
    nominal, leaky = offline(), offline(**{"cylinder.piston_gap": gap})
    assert leaky.launch_speed < nominal.launch_speed * 0.97  # the model's leak is big enough to see
    set_ok(ros, fault__piston_gap=gap)
    t0 = time.monotonic()
    # WARN (not in FAULT): the fault is shown while it waits for the next launch
    st = wait_status(ros, ": faults", lambda s: s.level == b"\x01" and "0.50 mm" in s.message, 5.0, "faults WARN", t0)
    assert values(st)["fault.piston_gap"].startswith("worn piston seal")
    launch(ros)
    pred = {kv.key: kv.value for kv in logs["predicted"][-1][1].status[0].values}
    reference = independent_run(str(PRESET), **{"cylinder.piston_gap": gap}).launch_speed  # test/independent.py
    assert float(pred["launch_speed"]) == pytest.approx(reference, rel=SPEED_RTOL_PREDICTION)
    speed = logs["launch_speed"][-1][1].data
    assert speed == pytest.approx(reference, rel=SPEED_RTOL_NODE)
    report = ros.wait_for(lambda: [m for t, m in logs["launch_report"] if t >= t0], 5.0, "the launch report")[-1]
    assert report_values(report)["launch_speed"] == speed


def test_valve_stuck_closed_times_out_into_fault_and_clear_fault_waits_for_the_repair(live):
    # msg_docs/faults.md: fault.valve_stuck_closed
    # msg_docs/services.md: ~/clear_fault (refused while the cause is set, then -> SAFE)
    # msg_docs/state_machine.md: FAULT (charge_timeout; the clear_fault guard)
    ros, logs = live
    set_ok(ros, fault__valve_stuck_closed=True)
    t0 = time.monotonic()
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "FAULT", 20.0)
    assert states_since(logs, t0) == ["CHARGING", "FAULT"]
    # node-clock charge of 2.92 MPa gauge into the receiver + dead volume at the fast flow
    st = fault_diag(ros, "charge_timeout", t0)
    p0, q = AMBIENT, 10.0
    volume = 0.040 + 0.05 * math.pi * 0.075**2 / 4
    nominal = 2.92e6 * volume / (p0 * q)
    # msg_docs/faults.md: the charge times out after 1.5 x the nominal charge + 2 s (typed here)
    assert f"within {1.5 * nominal + 2.0:.2f} s" in st.message, st.message
    assert "valve stuck closed" in st.message
    refused = ros.trigger(f"{NODE}/clear_fault")
    assert not refused.success and "fault.valve_stuck_closed" in refused.message, refused.message
    set_ok(ros, fault__valve_stuck_closed=False)
    ok = ros.trigger(f"{NODE}/clear_fault")
    assert ok.success, ok.message
    ros.wait_for_state(f"{NODE}/state", "SAFE", 5.0)


def test_dead_compressor_times_out_and_a_slow_one_still_charges(live):
    # msg_docs/faults.md: fault.compressor_flow_factor
    ros, logs = live
    set_ok(ros, fault__compressor_flow_factor=0.0)
    t0 = time.monotonic()
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "FAULT", 20.0)
    st = fault_diag(ros, "compressor at 0 % flow", t0)
    assert "receiver at 0 Pa gauge" in st.message, st.message  # nothing was delivered
    assert not ros.trigger(f"{NODE}/clear_fault").success
    # half flow: twice the nominal charge, inside the 1.5 x + 2 s timeout
    set_ok(ros, fault__compressor_flow_factor=0.5)
    assert ros.trigger(f"{NODE}/clear_fault").success
    ros.wait_for_state(f"{NODE}/state", "SAFE", 5.0)
    t1 = time.monotonic()
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    assert states_since(logs, t1) == ["CHARGING", "ARMED"]


def test_lock_release_fails_goes_to_fault_after_the_timeout_without_motion(live):
    # msg_docs/faults.md: fault.lock_release_fails
    ros, logs = live
    set_ok(ros, fault__lock_release_fails=True)
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    t0 = time.monotonic()
    r = ros.trigger(f"{NODE}/release")
    assert r.success, r.message  # accepted: the locks were told to open
    ros.wait_for_state(f"{NODE}/state", "FAULT", 20.0)
    t_fault = next(t for t, m in logs["state"] if t >= t0 and m.data == "FAULT")
    assert states_since(logs, t0) == ["LAUNCHING", "FAULT"]
    # not before the documented 1 s of node time (msg_docs/faults.md; time_scale 10: wall >= 0.1 s)
    assert t_fault - t0 >= 1.0 / 10.0 * 0.9
    moved = [m for t, m in logs["joint_states"] if t >= t0 and m.velocity and abs(m.velocity[0]) > 0.0]
    assert not moved, "the trolley moved with its locks holding"
    st = fault_diag(ros, "lock_release_fails", t0)
    assert "no trolley motion within 1 s of release" in st.message, st.message  # faults.md, word for word
    assert not [m for t, m in logs["launch_speed"] if t >= t0]
    assert not ros.trigger(f"{NODE}/clear_fault").success


def test_cable_break_faults_with_the_travel_and_no_launch_speed(live):
    # msg_docs/faults.md: fault.cable_break_at
    ros, logs = live
    set_ok(ros, fault__cable_break_at=2.0)
    t0 = time.monotonic()
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    assert ros.trigger(f"{NODE}/release").success
    ros.wait_for_state(f"{NODE}/state", "FAULT", 20.0)
    assert states_since(logs, t0) == ["CHARGING", "ARMED", "LAUNCHING", "FAULT"]
    st = fault_diag(ros, "cable parted at 2.000 m", t0)
    assert "cable_break" in st.message
    ros.spin_for(0.3)
    assert not [m for t, m in logs["launch_speed"] if t >= t0], "no launch speed without a separation"
    # the last published travel is at the break (start at 0, the break at 2 m, +- one step)
    travel = [m.position[0] for t, m in logs["joint_states"] if t >= t0 and m.position]
    assert max(travel) == pytest.approx(2.0, abs=0.05)


def test_uav_hang_up_faults_without_a_takeoff(live):
    # msg_docs/faults.md: fault.uav_hang_up (never BRAKING)
    ros, logs = live
    set_ok(ros, fault__uav_hang_up=True)
    t0 = time.monotonic()
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    assert ros.trigger(f"{NODE}/release").success
    ros.wait_for_state(f"{NODE}/state", "FAULT", 30.0)
    assert states_since(logs, t0) == ["CHARGING", "ARMED", "LAUNCHING", "FAULT"]  # never BRAKING
    fault_diag(ros, "did not leave the trolley", t0)
    assert not [m for t, m in logs["launch_speed"] if t >= t0]
    refused = ros.trigger(f"{NODE}/clear_fault")
    assert not refused.success and "fault.uav_hang_up" in refused.message


def test_pressure_sensor_noisy_dropout_stuck_change_only_what_is_published(live):
    # msg_docs/faults.md: fault.pressure_sensor, fault.pressure_noise_std, fault.seed
    # msg_docs/topics.md: ~/pressure (fault.pressure_sensor changes only this topic)
    ros, logs = live
    std = 2000.0  # Pa
    set_ok(ros, fault__pressure_sensor="noisy", fault__pressure_noise_std=std, fault__seed=7)
    t0 = time.monotonic() + 0.2
    got = ros.wait_for(lambda: [m.fluid_pressure for t, m in logs["pressure"] if t >= t0][:300] if len([1 for t, _ in logs["pressure"] if t >= t0]) >= 300 else None, 20.0, "300 noisy pressures")
    mean, sd = statistics.fmean(got), statistics.stdev(got)
    assert abs(mean - AMBIENT) < 5 * std / math.sqrt(len(got)), mean
    assert 0.8 * std < sd < 1.2 * std, sd
    # the physics still sees the vented receiver: diagnostics' true gauge pressure is 0
    st = wait_status(ros, ": state", lambda s: True, 5.0, "a state status", time.monotonic())
    assert float(values(st)["pressure_gauge"]) == 0.0

    set_ok(ros, fault__pressure_sensor="dropout")
    t1 = time.monotonic() + 0.1  # messages in flight when it switched
    # 50 telemetry rounds after the switch (the other topics go on), none of them with a pressure
    ros.wait_for(lambda: len([t for t, _ in logs["joint_states"] if t >= t1]) >= 50, 10.0, "50 telemetry rounds with the sensor dropped out")
    assert not [t for t, _ in logs["pressure"] if t >= t1], "dropout still publishes pressure"

    set_ok(ros, fault__pressure_sensor="stuck")
    t2 = time.monotonic() + 0.1
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    armed_at = logs["state"][-1][0]
    # 20 rounds after ARMED arrived: every pressure sent while the receiver charged is in by then
    ros.wait_for(lambda: len([t for t, _ in logs["pressure"] if t >= armed_at]) >= 20, 10.0, "20 pressures after ARMED")
    stuck = {m.fluid_pressure for t, m in logs["pressure"] if t >= t2}
    assert stuck and len(stuck) == 1, stuck  # one value repeated while the receiver charged
    st = wait_status(ros, ": state", lambda s: values(s)["state"] == "ARMED", 5.0, "ARMED state status")
    assert float(values(st)["pressure_gauge"]) == pytest.approx(2.92e6, rel=1e-6)
    assert stuck.pop() != pytest.approx(2.92e6 + AMBIENT, rel=1e-3)


def test_fault_values_are_checked_in_any_state(live):
    ros, _ = live
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    bad = ros.set_parameters(NODE, {"fault.compressor_flow_factor": 1.5})[0]
    assert not bad.successful and "fault.compressor_flow_factor" in bad.reason and "1.5" in bad.reason, bad.reason
    bad = ros.set_parameters(NODE, {"fault.pressure_sensor": "broken"})[0]
    assert not bad.successful and "broken" in bad.reason and "dropout" in bad.reason, bad.reason
    good = ros.set_parameters(NODE, {"fault.pressure_sensor": "dropout"})[0]
    assert good.successful, good.reason  # settable while ARMED
    assert ros.get_parameters(NODE, ["fault.pressure_sensor", "fault.compressor_flow_factor"]) == {
        "fault.pressure_sensor": "dropout",
        "fault.compressor_flow_factor": 1.0,
    }


def test_faults_reach_mavlink_statustext_and_the_launch_log(ros_domain, tmp_path):
    port = free_udp_port()
    gcs = GroundStation(f"udpin:127.0.0.1:{port}")  # the kit's ground station (client/gcs.py)
    log_dir = tmp_path / "launches"
    try:
        extra = ["-p", f"mavlink.url:=udpout:127.0.0.1:{port}", "-p", f"log.directory:={log_dir}"]
        with node(ros_domain, tmp_path, *extra, quiet=False) as proc, RosProbe(ros_domain) as ros:
            client_logs(ros)
            set_ok(ros, fault__cable_break_at=1.5, fault__pressure_sensor="stuck")
            assert ros.trigger(f"{NODE}/arm").success
            ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
            assert ros.trigger(f"{NODE}/release").success
            ros.wait_for_state(f"{NODE}/state", "FAULT", 20.0)
            ros.wait_for(lambda: [p for p in log_dir.glob("*.mcap")], 20.0, "the launch's MCAP file")

            def texts():
                return [(t.severity, t.text) for t in gcs.statustexts()]  # MAVLink 2 chunks joined

            ros.wait_for(lambda: any("cable parted" in t for _, t in texts()), START_TIMEOUT, "STATUSTEXT of the cable break")
            injected = [(s, t) for s, t in texts() if "fault." in t]
            assert any("pressure_sensor" in t for _, t in injected), injected
            assert all(s <= 4 for s, t in texts() if "ault" in t), texts()  # MAV_SEVERITY_WARNING = 4 or worse
            assert proc.alive()
        (path,) = sorted(log_dir.glob("*.mcap"))
        meta = read(path, with_messages=False).latest_metadata("catapult_twin")
        assert meta["end_reason"] == "fault"
        assert "cable parted at 1.500 m" in meta["faults"], meta["faults"]
        assert "fault.cable_break_at" in meta["faults"] and "fault.pressure_sensor" in meta["faults"]
    finally:
        gcs.close()
