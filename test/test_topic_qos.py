"""Every topic's QoS as msg_docs/topics.md states it, read from the running node's publishers
and from a launch file's ``offered_qos_profiles``; and a taken name's single stderr line.

The expectation is written here literally (reliability, durability, depth), and the page's
table is checked against it, so a changed publisher or a changed page each fail.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import free_udp_port, next_domain_id, release_domain

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe, stamp_ns

DOCS = Path(__file__).resolve().parents[1] / "msg_docs"
LATCHED = ("reliable", "transient_local", 1)
HISTORY = ("reliable", "transient_local", 100)
STREAM = ("reliable", "volatile", 10)
#: msg_docs/topics.md's topic table, row by row: (reliability, durability, keep-last depth).
DOC_QOS = {
    "~/state": LATCHED,
    "~/transitions": HISTORY,
    "~/joint_states": STREAM,
    "~/pressure": STREAM,
    "~/temperature": STREAM,
    "~/trolley_accel": STREAM,
    "~/piston_accel": STREAM,
    "~/cable_angle": STREAM,
    "~/uav_aero": STREAM,
    "~/launch_speed": LATCHED,
    "~/launch_report": LATCHED,
    "~/predicted_launch": LATCHED,
    "~/markers": STREAM,
    "~/uav/odometry": STREAM,
    "~/uav/fix": STREAM,
    "/diagnostics": STREAM,
    "/clock": ("reliable", "volatile", 1),
}


def _qos_words(cell: str) -> tuple[str, str, int]:
    """(reliability, durability, depth) of a QoS cell of the topics table."""
    if cell.startswith("latched"):
        return LATCHED
    if cell.startswith("history"):
        return HISTORY
    if cell.startswith("stream"):
        return STREAM
    m = re.fullmatch(r"(\w+), (\w+), depth (\d+)", cell)
    assert m, f"a QoS cell the test does not know: {cell!r}"
    return m[1], m[2], int(m[3])


def test_the_page_states_these_qos():
    text = (DOCS / "topics.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and len(cells) == 4:
            rows[cells[0].strip("`")] = _qos_words(cells[2])
    assert rows == DOC_QOS
    # the QoS names as the page defines them
    assert "**latched** = reliable, transient_local, keep last 1" in text
    assert "**history** = reliable,\ntransient_local, keep last 100" in text
    assert "**stream** = reliable,\nvolatile, keep last 10" in text


def _resolved(topic: str) -> str:
    return topic.replace("~/", "/catapult/")


@pytest.fixture(scope="module")
def live_node():
    """One node at the paper's compressor (CHARGING lasts 111 s), log off, MAVLink to nowhere."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import String

    domain = next_domain_id()
    args = ["-p", "time_scale:=2.0", "-p", "log.enabled:=false", "-p", f"mavlink.url:=udpout:127.0.0.1:{free_udp_port()}"]
    try:
        with RawTwinProcess(domain, args) as twin, RosProbe(domain) as ros:
            ros.subscribe_latched("/catapult/state", String)
            ros.subscribe("/catapult/pressure", FluidPressure)
            ros.subscribe("/diagnostics", DiagnosticArray)
            ros.wait_for_service("/catapult/arm", 30.0)
            ros.wait_for_state("/catapult/state", "SAFE", 30.0)
            yield twin, ros, domain, args
    finally:
        release_domain(domain)


@pytest.mark.ros
def test_every_publisher_offers_the_documented_reliability_and_durability(live_node):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    twin, ros, _, _ = live_node
    reliability = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort"}
    durability = {DurabilityPolicy.TRANSIENT_LOCAL: "transient_local", DurabilityPolicy.VOLATILE: "volatile"}

    def offered():
        got = {}
        for topic in DOC_QOS:
            infos = [i for i in ros.node.get_publishers_info_by_topic(_resolved(topic)) if i.node_name == "catapult"]
            if not infos:
                return None
            got[topic] = infos
        return got

    infos = ros.wait_for(offered, 20.0, "a publisher of the node on every documented topic")
    for topic, want in DOC_QOS.items():
        (info,) = infos[topic]
        q = info.qos_profile
        # DDS discovery carries reliability and durability, not the history depth (the graph
        # reports depth 0 for a remote writer): the depth is judged from a launch file below
        got = (reliability.get(q.reliability), durability.get(q.durability))
        assert got == want[:2], f"{topic}: the node offers {got}, msg_docs/topics.md says {want[:2]}"
    assert twin.alive(), twin.stderr()


@pytest.mark.ros
def test_the_pressure_rises_linearly_while_charging(live_node):
    """msg_docs/topics.md ``~/pressure``: "rising linearly while CHARGING", at p0 Q / (V_r + l0 f_p)
    (msg_docs/parameters.md), by hand for the default preset: 0.040 m^3 receiver, 0.05 m dead
    length of a 75 mm bore, 150 L/min of free air at 101325 Pa, time_scale 2."""
    twin, ros, _, _ = live_node
    rate = 101325.0 * 150e-3 / 60 / (0.040 + 0.05 * math.pi * 0.075**2 / 4)  # Pa per second of node time
    pressure = ros.messages["/catapult/pressure"]
    assert ros.trigger("/catapult/arm").success
    try:
        ros.wait_for_state("/catapult/state", "CHARGING", 10.0)
        start = len(pressure)
        ros.wait_for(lambda: len(pressure) - start >= 200, 20.0, "200 pressure samples while CHARGING")
        samples = [(stamp_ns(m.header.stamp) * 1e-9, m.fluid_pressure) for _, m in pressure[start + 1 :]]
    finally:
        assert ros.trigger("/catapult/abort").success
    t = np.array([s[0] for s in samples])
    p = np.array([s[1] for s in samples])
    slope, offset = np.polyfit(t - t[0], p, 1)
    assert slope == pytest.approx(rate, rel=1e-3), f"{slope:.1f} Pa/s, by hand {rate:.1f} Pa/s"
    residual = float(np.max(np.abs(p - (offset + slope * (t - t[0])))))
    # a sample is the charge at its own stamp: off the line by rounding only (0.0015 Pa measured);
    # a value 10 µs of node time older than its stamp would be 0.06 Pa off (one 1 ms tick: 6 Pa)
    assert residual < 0.05, f"{residual:.3f} Pa off the line: a sample is not the charge at its stamp"
    assert twin.alive(), twin.stderr()


@pytest.mark.ros
def test_a_taken_name_leaves_one_stderr_line(live_node):
    twin, ros, domain, args = live_node
    # a second twin under the taken name, once the first has passed its own 5 s start check
    # (a clash inside it would stop the first too): exit 2, one sim: error: line

    def start_check_done(msg) -> bool:
        return any(s.name == "/catapult: name" and {"start_check": "done"}.items() <= {v.key: v.value for v in s.values}.items() for s in msg.status)

    ros.wait_for_message("/diagnostics", start_check_done, 20.0, "the first twin's start check done")
    second = RawTwinProcess(domain, args).start()
    try:
        code = second.wait(timeout=60.0)
    finally:
        second.stop()
    err = second.stderr()
    assert code == 2, err
    lines = err.strip("\n").splitlines()
    errors = [line for line in lines if line.startswith("sim: error:")]
    assert len(errors) == 1 and lines[-1] == errors[0], f"stderr must end in one sim: error: line:\n{err}"
    # the first twin's start stamp says it is older: the newcomer leaves (topics.md, the name status)
    pattern = rf"sim: error: a node named /catapult that started earlier is on the ROS graph \(ROS_DOMAIN_ID {domain}, process \S+\): .+ --ros-args -r __node:=NAME"
    assert re.fullmatch(pattern, errors[0]), errors[0]
    log_line = re.compile(r"\[(INFO|WARN|ERROR)\] \[\d+\.\d+\] \[catapult\]: .+")
    others = [line for line in lines if line != errors[0]]
    assert others and all(log_line.fullmatch(line) for line in others), f"stderr holds more than the node's log lines:\n{err}"
    assert any(errors[0].removeprefix("sim: error: ") in line for line in others if "[ERROR]" in line), err
    assert twin.alive(), twin.stderr()


@pytest.mark.ros
def test_a_launch_file_records_the_documented_qos(tmp_path):
    """``offered_qos_profiles`` of every topic channel (msg_docs/log_format.md, rosbag2's YAML):
    the node's own publisher profiles, depth included."""
    from mcap.records import Channel
    from mcap_stream import stream_records
    from twin_log import record_launch

    domain = next_domain_id()
    try:
        path = record_launch(domain, tmp_path, {"mavlink.url": f"udpout:127.0.0.1:{free_udp_port()}"})
    finally:
        release_domain(domain)
    channels = {r.topic: r for r in stream_records(path) if isinstance(r, Channel)}
    for topic, (rel, dur, depth) in DOC_QOS.items():
        name = _resolved(topic)
        assert name in channels, f"no channel {name} in {path.name}: {sorted(channels)}"
        (profile,) = yaml.safe_load(channels[name].metadata["offered_qos_profiles"])
        got = (profile["reliability"], profile["durability"], profile["depth"], profile["history"])
        assert got == (rel, dur, depth, "keep_last"), f"{name}: recorded {got}, msg_docs/topics.md says {(rel, dur, depth)}"
