"""The real node over real Fast DDS on localhost (a private domain per test).

Fast on 2 cores: a high compressor flow (a charge of ~0.1 s instead of 111 s) and a
time_scale above 1 (the 50 kg trolley brakes ~6.7 s of node time). Launch speeds and the
prediction are judged against the independent derivation (test/independent.py) at the
documented accuracy (``shared.SPEED_RTOL_NODE``, ``SPEED_RTOL_PREDICTION``); times and
distances against the offline model (``simulate``) at their looser bounds; never against the node.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import time

import numpy as np
import psutil
import pytest
from conftest import free_udp_port
from diagnostic_msgs.msg import DiagnosticArray
from host_probe import HostStallProbe
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, JointState
from shared import (
    FAST_FLOW,
    PEAK_RTOL_PREDICTION,
    QUIET,
    REPO,
    SPEED_RTOL_NODE,
    SPEED_RTOL_PREDICTION,
    START_TIMEOUT,
    attached_peak_g,
    deep_idle_entries,
    independent_run,
    start_client,
)
from std_msgs.msg import Float64, String

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe, stamp_ns
from catapult_twin.model import LaunchResult, config, simulate
from catapult_twin.twin.cpu_latency import DEVICE

pytestmark = [pytest.mark.ros]



def offline(**overrides) -> LaunchResult:
    """The offline model of the default preset (the node's default) with overrides."""
    return simulate(config.load(overrides=overrides), series=False).result


def diag_values(msg: DiagnosticArray) -> dict[str, str]:
    assert len(msg.status) == 1, msg
    return {kv.key: kv.value for kv in msg.status[0].values}


def release_and_stall(twin: RawTwinProcess, ros: RosProbe, stops: int, seconds: float) -> None:
    """arm, release, then SIGSTOP the node ``stops`` times for ``seconds`` while it brakes (as a
    host freeze would), 0.5 s apart."""
    r = ros.trigger("/catapult/arm")
    assert r.success, r.message
    ros.wait_for_state("/catapult/state", "ARMED", 20.0)
    assert ros.trigger("/catapult/release").success
    ros.wait_for_state("/catapult/state", "BRAKING", 10.0)
    for _ in range(stops):
        ros.spin_for(0.5)
        os.kill(twin.pid, signal.SIGSTOP)
        try:
            time.sleep(seconds)  # the freeze itself: nothing to wait for
        finally:
            os.kill(twin.pid, signal.SIGCONT)


def launch(ros: RosProbe, ns: str = "/catapult", timeout: float = 30.0) -> None:
    """arm -> ARMED -> release -> LAUNCHED through the services."""
    r = ros.trigger(f"{ns}/arm")
    assert r.success, r.message
    ros.wait_for_state(f"{ns}/state", "ARMED", timeout)
    r = ros.trigger(f"{ns}/release")
    assert r.success, r.message
    ros.wait_for_state(f"{ns}/state", "LAUNCHED", timeout)


def test_full_launch_through_services(ros_domain, tmp_path):
    # msg_docs/services.md: ~/arm (predicts, then SAFE -> CHARGING -> ARMED by itself), ~/release
    # (ARMED -> LAUNCHING; at separation -> BRAKING; settled -> LAUNCHED)
    # msg_docs/state_machine.md: ARMED (charged to receiver.charge_pressure_gauge), BRAKING
    # (separation to settled)
    # msg_docs/topics.md: ~/state (every change), ~/joint_states (stamped on the physics grid),
    # ~/launch_speed (once per launch), ~/launch_report (every LaunchResult field, stamped at
    # separation), ~/predicted_launch (at arm, before the charge)
    plugins_on = ["-p", f"log.directory:={tmp_path}", "-p", f"mavlink.url:=udpout:127.0.0.1:{free_udp_port()}"]
    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, "-p", "time_scale:=5.0", *plugins_on]) as twin, RosProbe(ros_domain) as ros:
        logs = start_client(ros)
        expected = offline()
        reference = independent_run()  # the launch speed and peak by test/independent.py
        r = ros.trigger("/catapult/arm")
        assert r.success, r.message
        ros.wait_for_state("/catapult/state", "ARMED", 20.0)
        # the prediction came with the arm, before release
        pred = diag_values(ros.wait_for_message("/catapult/predicted_launch", lambda m: True, 5.0))
        assert pred["accepted"] == "true"
        assert float(pred["launch_speed"]) == pytest.approx(reference.launch_speed, rel=SPEED_RTOL_PREDICTION)
        assert float(pred["peak_launch_accel_g"]) == pytest.approx(attached_peak_g(reference), rel=PEAK_RTOL_PREDICTION)
        # charged: the receiver shows the charge pressure (absolute, FluidPressure convention)
        p_abs = 0.70e6 + 101325.0
        ros.wait_for_message("/catapult/pressure", lambda m: abs(m.fluid_pressure - p_abs) < 1.0, 5.0, "pressure at charge")
        r = ros.trigger("/catapult/release")
        assert r.success, r.message
        ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
        states = [m.data for _, m in logs["state"]]
        assert states == ["SAFE", "CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED"], states

        speed = ros.wait_for_message("/catapult/launch_speed", lambda m: True, 5.0).data
        assert speed == pytest.approx(reference.launch_speed, rel=SPEED_RTOL_NODE)
        assert len(logs["launch_speed"]) == 1, "launch_speed is published once per launch"

        report_msg = ros.wait_for_message("/catapult/launch_report", lambda m: True, 5.0)
        report = diag_values(report_msg)
        assert set(report) == set(expected.to_dict()), "every LaunchResult field under its JSON key"
        assert float(report["launch_speed"]) == pytest.approx(speed, rel=1e-12)
        assert float(report["settle_time"]) == pytest.approx(expected.settle_time, rel=0.02)
        assert float(report["braking_distance"]) == pytest.approx(expected.braking_distance, rel=0.02)

        # joint_states: stamped at physics time; the trolley moves forward, the piston rearward
        moving = [m for _, m in logs["joint_states"] if m.velocity and m.velocity[0] > 0.0]
        assert moving, "no moving joint_states"
        assert list(moving[0].name) == ["trolley", "piston"]
        stamps = [stamp_ns(m.header.stamp) for _, m in logs["joint_states"]]
        assert all(b >= a for a, b in itertools.pairwise(stamps)), "joint_states stamps go back"
        # while the physics runs, telemetry goes out on its grid: every time_scale / publish_rate
        # = 25 ms of physics (not at wall-clock instants), after the first moving sample; the
        # held final sample (LAUNCHED, stamped now) is the settled one, repeated
        final = logs["joint_states"][-1][1]
        running = [
            stamp_ns(m.header.stamp)
            for _, m in logs["joint_states"]
            if m.velocity[0] > 0.0 and (list(m.position), list(m.velocity)) != (list(final.position), list(final.velocity))
        ]
        assert len(running) > 100, f"only {len(running)} joint_states while the physics ran"
        off_grid = [b - a for a, b in itertools.pairwise(running[1:]) if (b - a) % 25_000_000]
        assert not off_grid, f"joint_states stamps not 25 ms of physics apart: {off_grid[:5]} ns"
        peak_v = max(m.velocity[0] for _, m in logs["joint_states"])
        assert peak_v <= speed * 1.05 and peak_v > 0.8 * speed
        # the report is stamped at separation: first moving sample + (separation_time - its physics time)
        # the release stamp follows from the first moving sample: its travel gives its physics time
        # in the offline series (s rises monotonically while attached)
        first = moving[0]
        series = simulate(config.load(), series=True).series
        attached = series["attached"] > 0.5
        t_first = float(np.interp(first.position[0], series["s"][attached], series["t"][attached]))
        release_ns = stamp_ns(first.header.stamp) - t_first * 1e9
        gap = (stamp_ns(report_msg.header.stamp) - release_ns) * 1e-9
        assert gap == pytest.approx(expected.separation_time, abs=0.0005), "report stamp is not the separation time"
        assert twin.alive()
    assert list(tmp_path.glob("*.mcap")), "the MCAP plug-in wrote no launch log beside the node"


def test_refused_commands(ros_domain):
    # msg_docs/services.md: ~/arm (refused: peak acceleration, launch speed; CHARGING "already
    # charging"), ~/release (refused in CHARGING: retry later), ~/abort (CHARGING -> SAFE, vents at once)
    # msg_docs/state_machine.md: CHARGING (the compressor fills the receiver: p0 Q / V Pa/s)
    # msg_docs/topics.md: ~/pressure (rising linearly while CHARGING, ambient when vented),
    # /clock (only when time_scale != 1: none here)
    # slow compressor (the paper's 150 L/min: 111 s) so CHARGING lasts
    with RawTwinProcess(ros_domain, ["-p", "time_scale:=1.0", *QUIET]) as twin, RosProbe(ros_domain) as ros:
        logs = start_client(ros)
        clock = ros.subscribe("/clock", Clock)
        for cmd in ("release", "abort", "reset", "clear_fault"):
            r = ros.trigger(f"/catapult/{cmd}")
            assert not r.success and "SAFE" in r.message, (cmd, r.message)
        # the page's example, word for word
        assert ros.trigger("/catapult/release").message == "release refused in SAFE: release is accepted only in ARMED"
        # arm refused by the prediction: the limits are below / above the prediction
        expected = offline()
        limit = round(0.5 * expected.peak_launch_accel_g, 1)
        assert ros.set_parameters("/catapult", {"uav.max_accel_g": limit})[0].successful
        r = ros.trigger("/catapult/arm")
        assert r.message == f"arm refused: predicted peak launch acceleration {expected.peak_launch_accel_g:.2f} g exceeds uav.max_accel_g = {limit:g} g", r.message
        refused = diag_values(ros.wait_for_message("/catapult/predicted_launch", lambda m: True, 5.0))
        assert refused["accepted"] == "false"
        results = ros.set_parameters("/catapult", {"uav.max_accel_g": 10.0, "uav.min_launch_speed": expected.launch_speed + 1.0})
        assert len(results) == 2 and all(r.successful for r in results), [r.reason for r in results]
        r = ros.trigger("/catapult/arm")
        assert not r.success and "uav.min_launch_speed" in r.message, r.message
        assert ros.set_parameters("/catapult", {"uav.min_launch_speed": 12.0})[0].successful
        assert [m.data for _, m in logs["state"]] == ["SAFE"], "refused arms changed the state"

        r = ros.trigger("/catapult/arm")
        assert r.success, r.message
        ros.wait_for_state("/catapult/state", "CHARGING", 5.0)
        for cmd in ("arm", "release", "reset", "clear_fault"):
            r = ros.trigger(f"/catapult/{cmd}")
            assert not r.success and "CHARGING" in r.message, (cmd, r.message)
        assert ros.trigger("/catapult/arm").message == "arm refused in CHARGING: arm is accepted only in SAFE (already charging)"
        assert ros.trigger("/catapult/release").message.endswith("(charging: try again when ARMED)")
        # the pressure rises at the compressor's rate: p0 Q / V = 101325 * 0.0025 / 0.04022 Pa/s
        rate = 101325.0 * 0.0025 / (0.040 + 0.05 * math.pi * 0.075**2 / 4)
        ros.spin_for(1.0)
        samples = [(stamp_ns(m.header.stamp) * 1e-9, m.fluid_pressure) for _, m in logs["pressure"][-100:]]
        (t0, p0), (t1, p1) = samples[0], samples[-1]
        assert (p1 - p0) / (t1 - t0) == pytest.approx(rate, rel=0.05)
        r = ros.trigger("/catapult/abort")
        assert r.success, r.message
        ros.wait_for_state("/catapult/state", "SAFE", 5.0)
        ros.wait_for_message("/catapult/pressure", lambda m: m.fluid_pressure == 101325.0 and m is logs["pressure"][-1][1], 5.0, "vented")
        assert twin.alive()
        assert clock == [], "/clock published with time_scale 1"


def test_refused_in_armed_launching_launched(ros_domain):
    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, "-p", "time_scale:=2.0", *QUIET]), RosProbe(ros_domain) as ros:
        start_client(ros)
        assert ros.trigger("/catapult/arm").success
        ros.wait_for_state("/catapult/state", "ARMED", 10.0)
        for cmd in ("arm", "reset", "clear_fault"):
            r = ros.trigger(f"/catapult/{cmd}")
            assert not r.success and "ARMED" in r.message, (cmd, r.message)
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "BRAKING", 10.0)
        for cmd in ("arm", "release", "abort", "reset"):
            r = ros.trigger(f"/catapult/{cmd}")
            assert not r.success and "BRAKING" in r.message, (cmd, r.message)
        res = ros.set_parameters("/catapult", {"uav.mass": 60.0})[0]
        assert not res.successful and "SAFE" in res.reason and "BRAKING" in res.reason, res.reason
        ros.wait_for_state("/catapult/state", "LAUNCHED", 20.0)
        for cmd in ("arm", "release", "abort"):
            r = ros.trigger(f"/catapult/{cmd}")
            assert not r.success and "LAUNCHED" in r.message, (cmd, r.message)
        assert ros.trigger("/catapult/reset").success
        ros.wait_for_state("/catapult/state", "SAFE", 5.0)


def test_parameter_validation(ros_domain, tmp_path):
    # msg_docs/state_machine.md: SAFE (parameters may be set), CHARGING (physics keys refused)
    # started from a params file: the default one with the UAV mass changed
    params = (REPO / "config" / "catapult.params.yaml").read_text().replace("mass: 50.0", "mass: 55.0")
    assert "mass: 55.0" in params
    (tmp_path / "p.yaml").write_text(params)
    with RawTwinProcess(ros_domain, ["--params-file", str(tmp_path / "p.yaml"), *QUIET]), RosProbe(ros_domain) as ros:
        start_client(ros)
        names = ros.list_parameters("/catapult")
        for key in config.SCHEMA:
            assert key in names, key
        got = ros.get_parameters("/catapult", ["uav.mass", "receiver.charge_pressure_gauge", "solver.t_max", "compressor.free_air_flow"])
        assert got == {"uav.mass": 55.0, "receiver.charge_pressure_gauge": 0.70e6, "solver.t_max": 30.0, "compressor.free_air_flow": 0.0025}
        assert ros.set_parameters("/catapult", {"uav.mass": 50.0})[0].successful
        # out of range: rejected naming the value and the range
        res = ros.set_parameters("/catapult", {"uav.mass": -5.0})[0]
        assert not res.successful and "-5" in res.reason, res.reason
        res = ros.set_parameters("/catapult", {"uav.mass": 0.0})[0]  # open bound: (0, 10000] kg
        assert not res.successful and "uav.mass" in res.reason and "(0, 10000]" in res.reason, res.reason
        # cross-check: the attachment must be above the pulley radius (0.075 m)
        res = ros.set_parameters("/catapult", {"trolley.attach_height": 0.05})[0]
        assert not res.successful and "trolley.attach_height" in res.reason, res.reason
        res = ros.set_parameters("/catapult", {"receiver.charge_pressure_gauge": 3.5e6})[0]
        assert not res.successful and "max_pressure_gauge" in res.reason, res.reason
        res = ros.set_parameters("/catapult", {"solver.method": "euler"})[0]
        assert not res.successful and "rk4" in res.reason, res.reason
        # wrong type
        res = ros.set_parameters("/catapult", {"uav.mass": 60})[0]
        assert not res.successful
        # read-only at start
        res = ros.set_parameters("/catapult", {"time_scale": 2.0})[0]
        assert not res.successful
        # atomic: one bad value and nothing is applied
        res = ros.set_parameters("/catapult", {"uav.mass": 70.0, "pulley.diameter": -1.0}, atomically=True)[0]
        assert not res.successful
        assert ros.get_parameters("/catapult", ["uav.mass"])["uav.mass"] == 50.0
        # a good value in SAFE is taken and used by the next prediction
        # (70 kg on the scaled wing: 15.4 m/s against a 18.5 m/s lift-off speed, refused at the
        # default speed margin 1.1; the margin is lowered so the prediction can be read)
        results = ros.set_parameters("/catapult", {"uav.mass": 70.0, "uav.wing_area": 0.0, "uav.min_speed_margin": 0.5})
        assert len(results) == 3 and all(r.successful for r in results), [r.reason for r in results]
        assert ros.get_parameters("/catapult", ["uav.mass"])["uav.mass"] == 70.0
        expected = independent_run(**{"uav.mass": 70.0, "uav.wing_area": 0.0})
        assert ros.trigger("/catapult/arm").success
        pred = diag_values(ros.wait_for_message("/catapult/predicted_launch", lambda m: True, 5.0))
        assert float(pred["launch_speed"]) == pytest.approx(expected.launch_speed, rel=SPEED_RTOL_PREDICTION)
        ros.wait_for_state("/catapult/state", "CHARGING", 5.0)
        res = ros.set_parameters("/catapult", {"uav.mass": 50.0})[0]
        assert not res.successful and "SAFE" in res.reason and "CHARGING" in res.reason, res.reason
        res = ros.set_parameters("/catapult", {"publish_rate": 50.0})[0]
        assert res.successful, res.reason  # telemetry rate: any state


def test_late_subscriber_gets_state_and_launch_speed(ros_domain):
    # msg_docs/topics.md: ~/state, ~/launch_speed (latched: a late subscriber gets the last one)
    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, "-p", "time_scale:=10.0", *QUIET]):
        with RosProbe(ros_domain) as ros:
            start_client(ros)
            launch(ros)
            speed = ros.messages["/catapult/launch_speed"][-1][1].data
        with RosProbe(ros_domain, name="late_client") as late:  # joins after the launch
            state = late.subscribe_latched("/catapult/state", String)
            speeds = late.subscribe_latched("/catapult/launch_speed", Float64)
            late.wait_for(lambda: state and speeds, START_TIMEOUT, "the latched state and launch speed")
            assert state[-1][1].data == "LAUNCHED"
            assert speeds[-1][1].data == speed
            assert len(speeds) == 1


def test_two_twins_side_by_side(ros_domain):
    pad2_args = [*QUIET, "-r", "__node:=pad2", "-p", FAST_FLOW, "-p", "time_scale:=10.0", "-p", "receiver.charge_pressure_gauge:=0.8e6"]
    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, *QUIET]), RawTwinProcess(ros_domain, pad2_args), RosProbe(ros_domain) as ros:
        start_client(ros, "/catapult")
        start_client(ros, "/pad2")
        launch(ros, "/pad2")
        assert [m.data for _, m in ros.messages["/catapult/state"]] == ["SAFE"], "pad2's launch moved /catapult"
        speed = ros.messages["/pad2/launch_speed"][-1][1].data
        assert speed == pytest.approx(independent_run(**{"receiver.charge_pressure_gauge": 0.8e6}).launch_speed, rel=SPEED_RTOL_NODE)
        assert ros.messages["/catapult/launch_speed"] == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_clean_exit_on_signal(ros_domain, sig):
    twin = RawTwinProcess(ros_domain, ["-p", FAST_FLOW, "-p", "time_scale:=1.0", *QUIET]).start()
    try:
        with RosProbe(ros_domain) as ros:
            start_client(ros)
            assert ros.trigger("/catapult/arm").success
            ros.wait_for_state("/catapult/state", "ARMED", 10.0)
            assert ros.trigger("/catapult/release").success
            ros.wait_for_state("/catapult/state", "BRAKING", 10.0)  # mid-launch
        status = twin.stop(sig, timeout=10.0)
    finally:
        if twin.alive():
            twin.stop(signal.SIGKILL)
    err = twin.stderr()
    assert status == 0, f"exit status {status}\n{err}"
    assert "Traceback" not in err, err


def test_bad_parameter_at_start_one_line_no_traceback(ros_domain):
    twin = RawTwinProcess(ros_domain, ["-p", "trolley.attach_height:=0.05", *QUIET]).start()
    status = twin.wait(timeout=START_TIMEOUT)
    err = twin.stderr()
    twin.stop()
    assert status == 2, err
    assert "Traceback" not in err, err
    assert "trolley.attach_height" in err and "0.05" in err, err


def robust_slope(x: list[float], y: list[float]) -> float:
    """dy/dx as the median of the slopes between the points half a record apart: a host stall
    delays a few consecutive points, which tilts a few of the slopes but not their median."""
    half = len(x) // 2
    return float(np.median([(y[i + half] - y[i]) / (x[i + half] - x[i]) for i in range(half)]))


def test_time_scale_runs_faster_and_publishes_clock(ros_domain):
    # msg_docs/topics.md: /clock (only when time_scale != 1: the node's scaled clock, every 1 ms wall)
    # msg_docs/parameters.md notes: time_scale (node-clock seconds per wall second)
    scale = 10.0
    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, "-p", f"time_scale:={scale}", *QUIET]), RosProbe(ros_domain) as ros, HostStallProbe() as probe:
        logs = start_client(ros)
        clock = ros.subscribe("/clock", Clock)
        ros.wait_for(lambda: len(clock) > 10 and clock[-1][0] - clock[10][0] > 1.0, 10.0, "a second of /clock")
        received, ticks = [t for t, _ in clock[10:]], [stamp_ns(m.clock) * 1e-9 for _, m in clock[10:]]
        # node-clock seconds per wall second of reception, judged beside the host's own stalls
        allowance = probe.max_stall(received[0], received[-1]) / (0.5 * (received[-1] - received[0]))
        assert robust_slope(received, ticks) == pytest.approx(scale, rel=0.05 + allowance)
        # ticks 1 ms of wall apart (the node throttles at 0.9 ms): 10 ms of its clock, by the median
        gaps = np.diff(ticks)
        assert np.all(gaps > 0.0)
        assert 0.0009 * scale <= float(np.median(gaps)) <= 0.002 * scale, np.median(gaps)
        expected = offline()
        assert ros.trigger("/catapult/arm").success
        ros.wait_for_state("/catapult/state", "ARMED", 10.0)
        t0 = time.monotonic()
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
        t1 = time.monotonic()
        wall = t1 - t0
        node_time = expected.separation_time + expected.settle_time + 0.1  # + the settle window
        # never a step before its time: the launch cannot take less than its node time / scale;
        # and it runs well ahead of real time, but for what the host itself took away meanwhile
        assert wall >= 0.95 * node_time / scale, f"launch took {wall:.3f} s wall for {node_time:.2f} s of node time"
        lost = probe.lost(t0, t1)
        assert wall < 0.6 * node_time + lost, f"launch took {wall:.2f} s wall for {node_time:.2f} s of node time ({lost:.2f} s host stalls)"
        assert logs["launch_speed"][-1][1].data == pytest.approx(independent_run().launch_speed, rel=SPEED_RTOL_NODE)


def test_use_sim_time_steps_follow_clock(ros_domain):
    """With use_sim_time the physics advances exactly as far as /clock says, and no further."""
    # msg_docs/state_machine.md: LAUNCHING (release to separation: still LAUNCHING at 0.1 s)
    from builtin_interfaces.msg import Time

    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, "-p", "use_sim_time:=true", *QUIET]), RosProbe(ros_domain) as ros:
        clock_pub = ros.node.create_publisher(Clock, "/clock", 10)
        sim = {"ns": 100_000_000_000}

        def advance_to(ns: int, step_ns: int = 5_000_000) -> None:
            while sim["ns"] < ns:
                sim["ns"] = min(ns, sim["ns"] + step_ns)
                clock_pub.publish(Clock(clock=Time(sec=sim["ns"] // 10**9, nanosec=sim["ns"] % 10**9)))
                ros.spin_for(0.002)

        logs = start_client(ros)
        ros.wait_for(lambda: clock_pub.get_subscription_count() > 0, 20.0, "the node subscribing /clock")
        advance_to(sim["ns"] + 50_000_000)
        assert ros.trigger("/catapult/arm").success
        ros.wait_for_state("/catapult/state", "CHARGING", 5.0)
        advance_to(sim["ns"] + 200_000_000)  # the charge takes 0.11 s of (sim) node time
        ros.wait_for_state("/catapult/state", "ARMED", 10.0)
        ros.spin_for(0.1)
        release_ns = sim["ns"]
        assert ros.trigger("/catapult/release").success
        advance_to(release_ns + 100_000_000)  # 0.100 s of physics
        js = logs["joint_states"]
        target = release_ns + 100_000_000
        ros.wait_for(lambda: any(stamp_ns(m.header.stamp) == target for _, m in js), 10.0, "joint_states stamped release + 0.100 s")
        ros.spin_for(0.5)  # /clock holds: the physics must not run ahead
        launch_stamps = [stamp_ns(m.header.stamp) for _, m in js if stamp_ns(m.header.stamp) >= release_ns]
        assert max(launch_stamps) == target, "the physics ran past the clock"
        last = next(m for _, m in reversed(js) if stamp_ns(m.header.stamp) == target)
        series = simulate(config.load(), series=True).series
        s_expected = float(np.interp(0.100, series["t"], series["s"]))
        assert last.position[0] == pytest.approx(s_expected, rel=1e-6)
        assert [m.data for _, m in logs["state"]][-1] == "LAUNCHING"


def test_a_stalled_process_catches_up_and_reports_the_stall(ros_domain):
    """SIGSTOP the node three times for 100 ms while it brakes (as a host freeze would): no step
    is lost (100 ms < the 250 ms backlog), the catch-up is counted as overruns, and the loop
    status tells the stall from the loop's own lateness."""
    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, *QUIET]) as twin, RosProbe(ros_domain) as ros:
        start_client(ros)
        ros.subscribe("/diagnostics", DiagnosticArray)
        release_and_stall(twin, ros, stops=3, seconds=0.1)  # one lands while the thread sleeps (it does ~85 % of the time)
        ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
        loop = ros.loop_status(time.monotonic())
        cpu = psutil.Process(twin.pid).cpu_times()
        assert int(loop["lost_steps"]) == 0, loop
        assert int(loop["overruns"]) >= 1, loop  # 100 ms behind: more than 20 ms of catch-up at once
        assert int(loop["wake_stalls"]) >= 1, loop
        assert float(loop["wake_stall_max_ms"]) >= 80.0, loop
        assert float(loop["lateness_max_ms"]) >= 80.0, loop
        # the stalled steps are the late ones: without them the p99 can only fall
        assert float(loop["own_lateness_p99_ms"]) <= float(loop["lateness_p99_ms"]), loop
        # CPU billed inside the twin thread's sleeps: some for ~3 500 wake-ups, never more
        # than the whole process has used (a stopped process is billed nothing)
        assert 0.0 < float(loop["sleep_cpu_ms"]) < (cpu.user + cpu.system) * 1e3, (loop, cpu)


def test_cpu_latency_request_is_held_while_the_physics_runs_only(ros_domain):
    """cpu_latency_limit_us: held from release to settling, reported on /diagnostics; where
    this machine lets the node write /dev/cpu_dma_latency, the kernel keeps every CPU out of
    deep idle states meanwhile (test_cpu_latency.py has the kernel side alone)."""
    permitted = os.access(DEVICE, os.W_OK)
    watch_idle = permitted and deep_idle_entries() is not None

    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, *QUIET]), RosProbe(ros_domain) as ros:
        start_client(ros)
        ros.subscribe("/diagnostics", DiagnosticArray)
        r = ros.trigger("/catapult/arm")
        assert r.success, r.message
        ros.wait_for_state("/catapult/state", "ARMED", 20.0)
        armed = ros.loop_status(time.monotonic(), "while ARMED")["cpu_latency"]
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "BRAKING", 10.0)
        idle_before = deep_idle_entries() if watch_idle else None
        braking = ros.loop_status(time.monotonic(), "while BRAKING")["cpu_latency"]
        idle_after = deep_idle_entries() if watch_idle else None
        ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
        launched = ros.loop_status(time.monotonic(), "after the launch")["cpu_latency"]
    if permitted:
        assert (armed, braking, launched) == ("ready: 0 µs while the physics runs", "held: 0 µs", armed)
        if watch_idle:  # ~1 s of braking between the two counts, the request held throughout
            assert idle_after == idle_before, "a CPU entered a deep idle state while the node held 0 µs"
    else:
        assert armed == braking == launched and armed.startswith(f"unavailable: {DEVICE}: "), (armed, braking)

    with RawTwinProcess(ros_domain, ["-p", "cpu_latency_limit_us:=-1", *QUIET]), RosProbe(ros_domain) as ros:
        start_client(ros)
        ros.subscribe("/diagnostics", DiagnosticArray)
        assert ros.loop_status(time.monotonic(), "with -1")["cpu_latency"] == "off (cpu_latency_limit_us = -1)"


def test_a_new_subscriber_gets_telemetry_within_a_round_of_subscribing(ros_domain):
    """Topics nobody listens to are not sent; a subscriber that joins is counted at once (the
    publisher's matched event), not at the next 0.1 s recount: its first message comes one
    telemetry round (5 ms at 200 Hz) after discovery, not up to 100 ms later."""
    from geometry_msgs.msg import AccelStamped, Vector3Stamped, WrenchStamped
    from sensor_msgs.msg import Temperature

    streams = [
        ("joint_states", JointState), ("pressure", FluidPressure), ("temperature", Temperature),
        ("trolley_accel", AccelStamped), ("piston_accel", AccelStamped), ("cable_angle", Vector3Stamped),
        ("uav_aero", WrenchStamped),
    ]  # fmt: skip
    with RawTwinProcess(ros_domain, QUIET), RosProbe(ros_domain) as ros, HostStallProbe() as probe:
        ros.subscribe_latched("/catapult/state", String)
        ros.wait_for_state("/catapult/state", "SAFE", START_TIMEOUT)
        # only the node has to learn of our subscriptions: its publishers are all known here first
        ros.wait_for(
            lambda: all(ros.node.get_publishers_info_by_topic(f"/catapult/{name}") for name, _ in streams), 10.0, "the node's seven stream publishers"
        )
        delays = []
        for name, msg_type in streams:
            t0 = time.monotonic()
            log = ros.subscribe(f"/catapult/{name}", msg_type)
            first = ros.wait_for(lambda log=log: log[0][0] if log else None, 5.0, f"a first message on /catapult/{name}")
            # less what the host itself stalled meanwhile (a freeze is not the node's delay)
            delays.append((first - t0 - probe.max_stall(t0, first)) * 1e3)
    # discovery plus one round is ~5 ms here; a recount every 0.1 s alone gave ~100 ms each
    assert np.median(delays) < 40.0, f"subscribe -> first message less host stalls, ms: {[round(d, 1) for d in delays]}"


def test_a_stall_past_the_backlog_loses_counted_steps_and_keeps_the_physics_exact(ros_domain):
    """SIGSTOP the node for 0.4 s while it launches: more than the 250 ms backlog, so the steps
    beyond it are given up and counted (lost_steps), the twin's time slips by exactly that much
    (one jump of the stamps), and every step that ran is still exactly dt: the launch speed is
    the offline model's."""
    offline_speed = independent_run().launch_speed  # test/independent.py
    with RawTwinProcess(ros_domain, ["-p", FAST_FLOW, *QUIET]) as twin, RosProbe(ros_domain) as ros:
        logs = start_client(ros)
        ros.subscribe("/diagnostics", DiagnosticArray)
        release_and_stall(twin, ros, stops=1, seconds=0.4)
        ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
        loop = ros.loop_status(time.monotonic())
        ros.wait_for(lambda: logs["launch_speed"], 5.0, "the launch speed")
    lost = int(loop["lost_steps"])
    assert 50 <= lost <= 400, loop  # ~0.4 s - 0.25 s backlog - the 20 ms catch-up, give or take the host
    assert logs["launch_speed"][-1][1].data == pytest.approx(offline_speed, rel=SPEED_RTOL_NODE)
    # the stamps on the physics grid (after the first-motion sample, before the settled one,
    # which is then held): 5 ms apart, but for the one jump of the lost steps
    msgs = [m for _, m in logs["joint_states"]]
    first = next(i for i, m in enumerate(msgs) if m.velocity[0] > 0.0)
    final = (msgs[-1].position[0], msgs[-1].velocity[0])
    settled = next(i for i, m in enumerate(msgs) if (m.position[0], m.velocity[0]) == final)
    stamps = [stamp_ns(m.header.stamp) for m in msgs[first + 1 : settled]]
    gaps_ms = [(b - a) / 1e6 for a, b in itertools.pairwise(stamps)]
    assert all(g >= 5.0 - 1e-6 and abs(g - round(g)) < 1e-6 for g in gaps_ms), sorted(set(gaps_ms))
    assert sum(g - 5.0 for g in gaps_ms) == pytest.approx(lost, abs=1e-6), (lost, [g for g in gaps_ms if g != 5.0])
