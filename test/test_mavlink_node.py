"""End to end: the real node process with its MAVLink link, a pymavlink ground station, rclpy.

A bounded fuzz hits the node's MAVLink port first; then a full launch is commanded over
MAVLink (ARM_DISARM 1, NAV_TAKEOFF) and LAUNCH_SPD must equal, as float32, what the node
publishes on ``~/launch_speed``. DDS stays on this host in a private domain.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import free_udp_port
from mavlink_gcs import Gcs
from pymavlink.dialects.v20 import common as mav2

pytest.importorskip("catapult_twin.node", reason="the ROS node (issue 3) is not on this branch yet")
rclpy = pytest.importorskip("rclpy")

from test_mavlink_link import _fuzz_datagrams  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SYS, COMP = 1, 1
#: Fast compressor so CHARGING takes a fraction of a second (compressor.free_air_flow, m^3/s of free air).
FAST_COMPRESSOR = 10.0


def _wait(gcs: Gcs, until, what: str, timeout: float = 20.0, spin=None) -> None:
    deadline = time.monotonic() + timeout
    while not until():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; last messages {[r['type'] for r in gcs.records][-8:]}")
        gcs.drain(wait=0.01)
        if spin is not None:
            spin()


@pytest.fixture
def node_and_gcs(ros_domain):
    port = free_udp_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    gcs.wait_ready()
    import os

    proc = subprocess.Popen(
        [sys.executable, "-m", "catapult_twin", "sim", "--ros-args",
         "-p", f"mavlink.url:=udpout:127.0.0.1:{port}", "-p", f"compressor.free_air_flow:={FAST_COMPRESSOR}"],
        cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        yield proc, gcs
    finally:
        gcs.stop()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        out = proc.stdout.read() if proc.stdout else ""
        assert "Traceback" not in out, out[-3000:]


def test_launch_commanded_over_mavlink_matches_launch_speed_topic(node_and_gcs):
    proc, gcs = node_and_gcs
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    rclpy.init()
    try:
        probe = rclpy.create_node("mavlink_e2e_probe")
        speeds: list[float] = []
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        probe.create_subscription(Float64, "/catapult/launch_speed", lambda m: speeds.append(m.data), qos)

        def spin():
            rclpy.spin_once(probe, timeout_sec=0.0)

        _wait(gcs, lambda: gcs.of("HEARTBEAT"), "the node's first HEARTBEAT", timeout=30.0, spin=spin)
        assert proc.poll() is None

        # Bounded fuzz at the node's port (the GCS sends back to the node's source address).
        for d in _fuzz_datagrams(seed=7, n=400):
            gcs.raw(d)
        n_hb = len(gcs.of("HEARTBEAT"))
        _wait(gcs, lambda: len(gcs.of("HEARTBEAT")) >= n_hb + 2, "heartbeats after the fuzz", spin=spin)

        gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        _wait(gcs, lambda: gcs.of("COMMAND_ACK"), "ARM ack", spin=spin)
        assert gcs.of("COMMAND_ACK")[-1]["result"] == mav2.MAV_RESULT_ACCEPTED, gcs.of("STATUSTEXT")
        # CHARGING first (not armed yet), then ARMED: custom_mode 2 with the armed flag.
        _wait(gcs, lambda: any(r["custom_mode"] == 2 for r in gcs.of("HEARTBEAT")), "ARMED heartbeat", timeout=60.0, spin=spin)
        armed = next(r for r in gcs.of("HEARTBEAT") if r["custom_mode"] == 2)
        assert armed["base_mode"] & mav2.MAV_MODE_FLAG_SAFETY_ARMED

        gcs.command_long(SYS, COMP, mav2.MAV_CMD_NAV_TAKEOFF)
        _wait(gcs, lambda: len(gcs.of("COMMAND_ACK")) >= 2, "TAKEOFF ack", spin=spin)
        assert gcs.of("COMMAND_ACK")[-1]["result"] == mav2.MAV_RESULT_ACCEPTED
        _wait(gcs, lambda: gcs.of("NAMED_VALUE_FLOAT") and speeds, "LAUNCH_SPD and ~/launch_speed", spin=spin)

        value = gcs.of("NAMED_VALUE_FLOAT")[0]
        assert value["name"] == "LAUNCH_SPD"
        assert np.float32(value["value"]) == np.float32(speeds[-1])
        text = f"Launch: takeoff at {speeds[-1]:.2f} m/s, peak "
        assert any(r["text"].startswith(text) and r["severity"] == mav2.MAV_SEVERITY_NOTICE for r in gcs.of("STATUSTEXT"))
        seq = [r["landed_state"] for r in gcs.of("EXTENDED_SYS_STATE")]
        changes = [s for i, s in enumerate(seq) if i == 0 or s != seq[i - 1]]
        assert changes == [mav2.MAV_LANDED_STATE_ON_GROUND, mav2.MAV_LANDED_STATE_TAKEOFF, mav2.MAV_LANDED_STATE_IN_AIR]
        assert proc.poll() is None
        probe.destroy_node()
    finally:
        rclpy.shutdown()
