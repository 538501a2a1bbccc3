"""End to end: the real node process writes its launches to MCAP; rosbags decodes them.

A live subscriber records what the node publishes during a launch; every message it got
must be in the file, in order, with exactly the same values (rosbags' own Jazzy typestore
and CDR decoder). SIGTERM in the middle of a launch must leave a complete file.
"""

from __future__ import annotations

import os
import signal
import subprocess
from itertools import pairwise
from pathlib import Path

import pytest
from launch_driver import plain
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import catapult_twin.node.main  # noqa: F401  (the node's entry point: a broken node fails here)
from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.log.reader import read

pytestmark = [pytest.mark.ros, pytest.mark.slow]

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
#: Fast compressor so CHARGING takes a fraction of a second (compressor.free_air_flow, m^3/s of free air).
FAST_COMPRESSOR = 10.0
#: Topics the live probe records and compares with the file.
COMPARED = (
    ("/catapult/joint_states", "sensor_msgs.msg", "JointState"),
    ("/catapult/pressure", "sensor_msgs.msg", "FluidPressure"),
    ("/catapult/trolley_accel", "geometry_msgs.msg", "AccelStamped"),
    ("/catapult/launch_speed", "std_msgs.msg", "Float64"),
)


def msg_type(module: str, name: str):
    import importlib

    return getattr(importlib.import_module(module), name)


def node(domain: int, log_dir: Path, *extra: str) -> RawTwinProcess:
    args = ["-p", f"log.directory:={log_dir}", "-p", f"compressor.free_air_flow:={FAST_COMPRESSOR}", *extra]
    env = {"ROS_HOME": str(log_dir.parent / "ros_home"), "PYTHONFAULTHANDLER": "1"}  # stacks on SIGABRT if it hangs
    return RawTwinProcess(domain, args, env=env)


def decoded(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def stamp_of(m: dict) -> int:
    return m["header"]["stamp"]["sec"] * 1_000_000_000 + m["header"]["stamp"]["nanosec"]


def finished(directory: Path) -> list[Path]:
    return sorted(p for p in directory.iterdir() if p.name.endswith(".mcap"))


@pytest.fixture(scope="module")
def live_launch(tmp_path_factory):
    """One launch of the real node: (its MCAP file, what a live subscriber received, the state topic)."""
    from conftest import next_domain_id
    from std_msgs.msg import String

    domain = next_domain_id()
    log_dir = tmp_path_factory.mktemp("live") / "launches"
    with node(domain, log_dir) as twin, RosProbe(domain) as ros:
        state = ros.subscribe_latched("/catapult/state", String)
        live = {topic: ros.subscribe(topic, msg_type(mod, name)) for topic, mod, name in COMPARED[:-1]}
        live["/catapult/launch_speed"] = ros.subscribe_latched("/catapult/launch_speed", msg_type(*COMPARED[-1][1:]))
        ros.wait_for_service("/catapult/arm")
        ros.wait_for_state("/catapult/state", "SAFE", 20)
        for topic, _mod, _name in COMPARED[:-1]:  # the node sends to us: the file opens at arm
            ros.wait_for(lambda topic=topic: live[topic], 20, f"a first message on {topic}")
        assert ros.trigger("/catapult/arm").success
        ros.wait_for_state("/catapult/state", "ARMED", 30)
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 60)
        ros.wait_for(lambda: finished(log_dir), 20, "the finished launch file")
        ros.spin_for(0.2)
        assert twin.alive(), twin.stderr()
    (path,) = finished(log_dir)
    return path, live, state


def test_live_launch_to_mcap_decodes_to_what_subscribers_received(live_launch):
    path, live, state = live_launch
    content = decoded(path)
    for topic, _mod, _name in COMPARED[:-1]:  # stamped streams
        logged = [plain(m) for _, m in content[topic]]
        assert logged, f"nothing logged on {topic}"
        lo, hi = stamp_of(logged[0]), stamp_of(logged[-1])
        got = [plain(m) for _, m in live[topic] if lo <= stamp_of(plain(m)) <= hi]
        # while the file was open, the file has exactly what the live subscriber received
        assert got == logged, f"{topic}: {len(got)} received live, {len(logged)} logged"
    # topics nobody subscribed to (the node then sends nothing to DDS) are logged all the same
    for topic in ("/catapult/uav_aero", "/catapult/cable_angle", "/catapult/piston_accel", "/catapult/temperature"):
        assert len(content.get(topic, [])) == len(content["/catapult/joint_states"]), f"{topic} not logged in full"
    physics = content["/catapult/physics"]
    ts = [m.t for _, m in physics]
    steps = [round((b - a) * 1e6) for a, b in pairwise(ts)]
    assert len(physics) > 300 and set(steps) == {1000}, "the physics channel must hold every 1 ms step"
    phases = [m.phase for _, m in physics]
    assert phases[0] == 0 and 1 in phases and phases == sorted(phases)
    log = read(path, with_messages=False)
    meta = log.latest_metadata("catapult_twin")
    assert meta["end_reason"] in ("settled", "launched")
    speed = [m for _, m in live["/catapult/launch_speed"]][-1].data
    assert float(meta["result.launch_speed"]) == speed == [m for _, m in content["/catapult/launch_speed"]][-1].data
    assert [m.data for _, m in state][-1] == "LAUNCHED"


def test_live_file_ends_in_launched_with_the_report_logged_when_published(live_launch):
    """A regression test: the node's last transition (BRAKING -> LAUNCHED) comes after on_launch_end; the file
    must still hold it, and the launch report (stamped at separation) is logged at settling."""
    path, _live, _state = live_launch
    log = read(path)  # messages in log-time order
    topic = {c.id: c.topic for c in log.channels.values()}
    states = [TYPESTORE.deserialize_cdr(d, "std_msgs/msg/String").data for _t, _p, cid, d in log.messages if topic[cid] == "/catapult/state"]
    assert states[-3:] == ["LAUNCHING", "BRAKING", "LAUNCHED"], states
    (report,) = [m for m in log.messages if topic[m[2]] == "/catapult/launch_report"]
    last_step = [m for m in log.messages if topic[m[2]] == "/catapult/physics"][-1]
    assert report[0] == report[1] == last_step[0], "the report is logged when it was published: at the settled step"
    header = TYPESTORE.deserialize_cdr(report[3], "diagnostic_msgs/msg/DiagnosticArray").header.stamp
    assert header.sec * 1_000_000_000 + header.nanosec == int(log.latest_metadata("catapult_twin")["separation.stamp_ns"])
    order = [(topic[cid], d) for _t, _p, cid, d in log.messages]
    braking = max(i for i, (t, d) in enumerate(order) if t == "/catapult/state" and TYPESTORE.deserialize_cdr(d, "std_msgs/msg/String").data == "BRAKING")
    assert order.index(("/catapult/launch_report", report[3])) > braking


def test_replay_of_a_live_launch_gives_a_subscriber_the_same_messages(live_launch, ros_domain):
    """A ground station subscribed to a replay of the file gets what it got from the live twin."""
    import subprocess
    import sys

    from conftest import ros_environment

    path, live, _ = live_launch
    content = decoded(path)
    with RosProbe(ros_domain, name="replay_probe") as ros:
        from rclpy.qos import QoSProfile

        deep = QoSProfile(depth=20000)  # the probe spins slower than a replay bursts; keep everything
        replayed = {topic: ros.subscribe(topic, msg_type(mod, name), deep) for topic, mod, name in COMPARED[:-1]}
        cmd = [sys.executable, "-m", "catapult_twin", "replay", str(path), "--rate", "2", "--wait-for-subscribers", "20", "--delay", "0.5"]
        proc = subprocess.Popen(cmd, cwd=Path(__file__).resolve().parents[1], env=ros_environment(ros_domain), stderr=subprocess.PIPE, text=True)
        try:
            want = {t: len(content[t]) for t in replayed}
            ros.wait_for(lambda: all(len(replayed[t]) >= n for t, n in want.items()), 60, f"the replayed messages {want}")
            assert proc.wait(timeout=30) == 0, proc.stderr.read()
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=10)
    for topic in replayed:
        got = [plain(m) for _, m in replayed[topic]]
        assert got == [plain(m) for _, m in content[topic]], topic
        lo, hi = stamp_of(got[0]), stamp_of(got[-1])
        assert got == [plain(m) for _, m in live[topic] if lo <= stamp_of(plain(m)) <= hi], topic


def test_sigterm_mid_launch_leaves_a_complete_file(ros_domain, tmp_path):
    from std_msgs.msg import String

    log_dir = tmp_path / "launches"
    twin = node(ros_domain, log_dir).start()  # (timeouts generous: on a loaded 2-core host a start can take 20 s)
    try:
        with RosProbe(ros_domain) as ros:
            ros.subscribe_latched("/catapult/state", String)
            ros.wait_for_service("/catapult/arm")
            assert ros.trigger("/catapult/arm").success
            ros.wait_for_state("/catapult/state", "ARMED", 30)
            assert ros.trigger("/catapult/release").success
            ros.wait_for_message("/catapult/state", lambda m: m.data in ("LAUNCHING", "BRAKING"), 20, "the launch to start")
        os.kill(twin.pid, signal.SIGTERM)
        try:
            twin.proc.wait(timeout=60)  # generous: a loaded 2-core host can take 20 s to start a node
        except subprocess.TimeoutExpired:
            os.kill(twin.pid, signal.SIGABRT)  # PYTHONFAULTHANDLER: the node's threads' stacks go to its stderr
            twin.proc.wait(timeout=10)
            raise AssertionError(f"the node did not exit within 60 s of SIGTERM; its stacks:\n{twin.stderr()[-15000:]}") from None
        assert twin.stop(signal.SIGTERM, timeout=60) in (0, -signal.SIGTERM, 128 + signal.SIGTERM), twin.stderr()  # already ended: its status
    finally:
        twin.stop()  # SIGINT + kill if still running; closes its output files either way
    assert not [p for p in log_dir.iterdir() if p.name.endswith(".part")], list(log_dir.iterdir())
    (path,) = finished(log_dir)
    content = decoded(path)  # a complete file: rosbags needs its summary and footer
    assert content["/catapult/physics"]
    assert read(path, with_messages=False).latest_metadata("catapult_twin")["end_reason"] == "shutdown"
