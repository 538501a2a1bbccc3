"""End to end: the real node process with its MAVLink link, a pymavlink ground station, rclpy.

A bounded fuzz hits the node's MAVLink port first; then a full launch is commanded over
MAVLink (ARM_DISARM 1, NAV_TAKEOFF) and LAUNCH_SPD must equal, as float32, what the node
publishes on ``~/launch_speed``. A node in a namespace names the plug-ins' /diagnostics
statuses as the core does, and says MAV_STATE_POWEROFF when stopped. DDS stays on this
host in a private domain.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import free_udp_port
from mavlink_gcs import Gcs
from mavlink_rig import fuzz_datagrams
from node_process import NodeProcess, RosClient  # the node helpers (test/node_process.py)
from pymavlink.dialects.v20 import common as mav2

import catapult_twin.node.main  # noqa: F401  (the node's entry point: a broken node fails here, never a skip)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SYS, COMP = 1, 1
#: Fast compressor so CHARGING takes a fraction of a second (compressor.free_air_flow, m^3/s of free air).
FAST_COMPRESSOR = 10.0


def _wait(gcs: Gcs, ros: RosClient, until, what: str, timeout: float = 20.0) -> None:
    """Drain the GCS and spin the ROS client until ``until()``, or fail naming ``what``."""
    deadline = time.monotonic() + timeout
    while not until():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; last messages {[r['type'] for r in gcs.records][-8:]}")
        gcs.drain(wait=0.005)
        ros.executor.spin_once(timeout_sec=0.0)


def _joined_texts(gcs: Gcs) -> list[tuple[int, str]]:
    """(severity, text) of every STATUSTEXT, chunks (same id != 0, in chunk_seq order) joined."""
    out, chunks = [], {}
    for r in gcs.of("STATUSTEXT"):
        if r["id"] == 0:
            out.append((r["severity"], r["text"]))
        else:
            chunks.setdefault(r["id"], []).append(r)
    for parts in chunks.values():
        out.append((parts[0]["severity"], "".join(c["text"] for c in sorted(parts, key=lambda c: c["chunk_seq"]))))
    return out


@pytest.fixture
def rig(ros_domain, tmp_path):
    port = free_udp_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    try:
        gcs.wait_ready()
        args = [
            "-p", f"mavlink.url:=udpout:127.0.0.1:{port}",
            "-p", f"compressor.free_air_flow:={FAST_COMPRESSOR}",
            "-p", f"log.directory:={tmp_path / 'launches'}",  # the MCAP log of this launch stays in the test's dir
        ]
        with NodeProcess(ros_domain, args) as twin, RosClient(ros_domain, "mavlink_e2e") as ros:
            yield twin, ros, gcs
            assert twin.alive(), f"the node died: {twin.stderr()[-3000:]}"
    finally:
        gcs.stop()


def test_launch_commanded_over_mavlink_matches_launch_speed_topic(rig):
    twin, ros, gcs = rig
    from std_msgs.msg import Float64

    speeds = ros.subscribe_latched("/catapult/launch_speed", Float64)
    _wait(gcs, ros, lambda: gcs.of("HEARTBEAT"), "the node's first HEARTBEAT", timeout=30.0)

    # Bounded fuzz at the node's port (the GCS sends back to the node's source address).
    for d in fuzz_datagrams(seed=7, n=400):
        gcs.raw(d)
    n_hb = len(gcs.of("HEARTBEAT"))
    _wait(gcs, ros, lambda: len(gcs.of("HEARTBEAT")) >= n_hb + 2, "heartbeats after the fuzz")
    assert twin.alive()

    # msg_docs STATUSTEXT: an injected fault switched on, and at each arm while it is on: CRITICAL. A sensor
    # fault changes only ~/pressure, so the launch below stays the same (msg_docs/faults.md).
    assert all(r.successful for r in ros.set_parameters("/catapult", {"fault.pressure_sensor": "noisy"}))
    injected = "Fault fault.pressure_sensor: injected: pressure sensor noisy"
    _wait(gcs, ros, lambda: (mav2.MAV_SEVERITY_CRITICAL, injected) in _joined_texts(gcs), repr(injected))

    gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    _wait(gcs, ros, lambda: gcs.of("COMMAND_ACK"), "ARM ack")
    assert gcs.of("COMMAND_ACK")[-1]["result"] == mav2.MAV_RESULT_ACCEPTED, gcs.of("STATUSTEXT")
    # CHARGING first (not armed yet), then ARMED: custom_mode 2 with the armed flag.
    _wait(gcs, ros, lambda: any(r["custom_mode"] == 2 for r in gcs.of("HEARTBEAT")), "ARMED heartbeat", timeout=60.0)
    armed = next(r for r in gcs.of("HEARTBEAT") if r["custom_mode"] == 2)
    assert armed["base_mode"] & mav2.MAV_MODE_FLAG_SAFETY_ARMED
    active = "Fault fault.pressure_sensor: active: pressure sensor noisy"
    _wait(gcs, ros, lambda: (mav2.MAV_SEVERITY_CRITICAL, active) in _joined_texts(gcs), repr(active))

    gcs.command_long(SYS, COMP, mav2.MAV_CMD_NAV_TAKEOFF)
    _wait(gcs, ros, lambda: len(gcs.of("COMMAND_ACK")) >= 2, "TAKEOFF ack")
    assert gcs.of("COMMAND_ACK")[-1]["result"] == mav2.MAV_RESULT_ACCEPTED
    _wait(gcs, ros, lambda: gcs.of("NAMED_VALUE_FLOAT") and speeds, "LAUNCH_SPD and ~/launch_speed")

    value = gcs.of("NAMED_VALUE_FLOAT")[0]
    launch_speed = speeds[-1][1].data
    assert value["name"] == "LAUNCH_SPD"
    assert np.float32(value["value"]) == np.float32(launch_speed)
    text = f"Launch: takeoff {launch_speed:.2f} m/s, peak "
    # Sent right after LAUNCH_SPD, then EXTENDED_SYS_STATE IN_AIR: wait for them, they may still be in flight.
    _wait(gcs, ros, lambda: any(r["text"].startswith(text) for r in gcs.of("STATUSTEXT")), f"STATUSTEXT {text!r}...")
    assert all(r["severity"] == mav2.MAV_SEVERITY_NOTICE for r in gcs.of("STATUSTEXT") if r["text"].startswith(text))
    _wait(
        gcs, ros, lambda: any(r["landed_state"] == mav2.MAV_LANDED_STATE_IN_AIR for r in gcs.of("EXTENDED_SYS_STATE")), "landed_state IN_AIR"
    )
    seq = [r["landed_state"] for r in gcs.of("EXTENDED_SYS_STATE")]
    changes = [s for i, s in enumerate(seq) if i == 0 or s != seq[i - 1]]
    assert changes == [mav2.MAV_LANDED_STATE_ON_GROUND, mav2.MAV_LANDED_STATE_TAKEOFF, mav2.MAV_LANDED_STATE_IN_AIR]
    # A second arm while launched is refused by the node's state machine, over MAVLink, with the reason.
    gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    _wait(gcs, ros, lambda: len(gcs.of("COMMAND_ACK")) >= 3, "refused ARM ack")
    assert gcs.of("COMMAND_ACK")[-1]["result"] in (mav2.MAV_RESULT_DENIED, mav2.MAV_RESULT_TEMPORARILY_REJECTED)
    _wait(gcs, ros, lambda: any("refused" in r["text"] for r in gcs.of("STATUSTEXT")), "refusal STATUSTEXT")


def test_plugin_statuses_use_the_full_node_name_and_poweroff_at_shutdown(ros_domain, tmp_path):
    """Named by the full node name: in namespace /pad7 the core writes "/pad7/catapult: state"; the MAVLink link and the
    launch log must name theirs the same way (they wrote "catapult: ..."). msg_docs HEARTBEAT: one with
    MAV_STATE_POWEROFF (7 in common.xml) when the node is stopped (SIGINT), and the node exits 0."""
    from diagnostic_msgs.msg import DiagnosticArray

    port = free_udp_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    twin = NodeProcess(ros_domain, ["-r", "__ns:=/pad7", "-p", f"mavlink.url:=udpout:127.0.0.1:{port}", "-p", f"log.directory:={tmp_path}"])
    try:
        gcs.wait_ready()
        twin.start()
        with RosClient(ros_domain, "mavlink_names") as ros:
            log = ros.subscribe("/diagnostics", DiagnosticArray)
            want = {"/pad7/catapult: state", "/pad7/catapult: mavlink", "/pad7/catapult: launch log"}
            ros.wait_for(lambda: want <= {st.name for _, m in log for st in m.status}, 30.0, f"statuses {sorted(want)}")
            names = {st.name for _, m in log for st in m.status}
            assert not [n for n in names if not n.startswith("/pad7/catapult: ")], names
            _wait(gcs, ros, lambda: gcs.of("HEARTBEAT"), "the node's first HEARTBEAT")
        assert twin.stop() == 0, twin.stderr()[-3000:]
        deadline = time.monotonic() + 10.0
        while not any(r["system_status"] == 7 for r in gcs.of("HEARTBEAT")):
            assert time.monotonic() < deadline, f"no POWEROFF heartbeat after the stop: {[r['system_status'] for r in gcs.of('HEARTBEAT')]}"
            gcs.drain(wait=0.05)
        assert gcs.of("HEARTBEAT")[-1]["system_status"] == 7 and gcs.of("HEARTBEAT")[-1]["custom_mode"] == 0  # SAFE, the last word
    finally:
        twin.stop()
        gcs.stop()
