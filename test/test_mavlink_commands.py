"""The MAVLink link plug-in: what it does with what a ground station sends (msg_docs "Messages accepted").

The link is driven directly, as the node drives it (test/mavlink_rig.py: a fake context
whose ``request`` is answered by a small stand-in state machine, and a real
``LaunchStepper`` run producing the samples and the separation, so every value on the
wire is physical). It is heard by ``test/mavlink_gcs.py`` (pymavlink ``mavutil`` in a
spawned process) or by a raw socket decoded here. Expected values are computed here from
the stepper, the MAVLink spec and msg_docs/mavlink.md, not read back from the link.
What it sends: test_mavlink_link.py.
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import mavlink_rig
from conftest import free_udp_port
from mavlink_gcs import GCS_COMPONENT, GCS_SYSTEM
from mavlink_rig import (
    COMP,
    DEADLINE_S,
    SYS,
    acks,
    frame,
    make_link,
    pump,
    start_gcs,
    texts,
)
from pymavlink.dialects.v20 import common as mav2

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "msg_docs" / "mavlink.md"

rig = mavlink_rig.rig  # the fixture: (clock, twin, started ground stations)


# --- commands and set-up requests -----------------------------------------------------------------
def test_arm_abort_takeoff_acks_in_each_state(rig):
    clock, twin, started = rig
    port = free_udp_port()
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    gcs.wait_ready()
    link = make_link(twin, f"udpout:127.0.0.1:{port}")
    pump(link, clock, gcs, lambda: gcs.of("HEARTBEAT"), "first heartbeat")
    ARM, TKO = mav2.MAV_CMD_COMPONENT_ARM_DISARM, mav2.MAV_CMD_NAV_TAKEOFF

    def send(cmd, p1=0.0, target=SYS):
        n = len(gcs.of("COMMAND_ACK"))
        gcs.command_long(target, COMP, cmd, p1)
        pump(link, clock, gcs, lambda: len(gcs.of("COMMAND_ACK")) > n, f"ack of {cmd}")
        ack = gcs.of("COMMAND_ACK")[-1]
        assert ack["command"] == cmd and ack["target_system"] == GCS_SYSTEM and ack["target_component"] == GCS_COMPONENT
        return ack["result"]

    assert send(TKO) == mav2.MAV_RESULT_DENIED  # release from SAFE
    pump(link, clock, gcs, lambda: any("Release refused" in t for _, t in texts(gcs)), "refusal text")
    sev, text = next((s, t) for s, t in texts(gcs) if "Release refused" in t)
    assert sev <= mav2.MAV_SEVERITY_WARNING and "SAFE" in text  # the reason travels
    assert send(ARM, 0.0) == mav2.MAV_RESULT_DENIED  # abort from SAFE
    twin.busy = True
    assert send(ARM, 1.0) == mav2.MAV_RESULT_TEMPORARILY_REJECTED
    twin.busy = False
    assert send(ARM, 1.0) == mav2.MAV_RESULT_ACCEPTED
    assert send(ARM, 1.0) == mav2.MAV_RESULT_DENIED  # arm when armed
    assert send(ARM, 0.0) == mav2.MAV_RESULT_ACCEPTED  # abort from ARMED
    assert twin.state == "SAFE"
    assert send(ARM, 0.5) == mav2.MAV_RESULT_DENIED  # param1 neither 0 nor 1: refused by the link itself
    assert send(mav2.MAV_CMD_DO_SET_MODE, 1.0) == mav2.MAV_RESULT_UNSUPPORTED
    assert twin.calls == [("release", "mavlink"), ("abort", "mavlink"), ("arm", "mavlink"), ("arm", "mavlink"), ("arm", "mavlink"), ("abort", "mavlink")]

    # Another system's command: ignored (no ack, no request); the next command to us is answered.
    n_acks, n_calls = len(gcs.of("COMMAND_ACK")), len(twin.calls)
    gcs.command_long(SYS + 41, COMP, ARM, 1.0)
    assert send(TKO) == mav2.MAV_RESULT_DENIED
    assert len(gcs.of("COMMAND_ACK")) == n_acks + 1 and twin.calls[n_calls:] == [("release", "mavlink")]
    assert link.diagnostics()[0].values["commands_other_target"] == "1"

    # A retransmission (confirmation 1) of an answered command is re-acked, not executed twice.
    assert send(ARM, 1.0) == mav2.MAV_RESULT_ACCEPTED
    calls = len(twin.calls)
    n = len(gcs.of("COMMAND_ACK"))
    gcs.command_long(SYS, COMP, ARM, 1.0, confirmation=1)
    pump(link, clock, gcs, lambda: len(gcs.of("COMMAND_ACK")) > n, "re-ack")
    assert gcs.of("COMMAND_ACK")[-1]["result"] == mav2.MAV_RESULT_ACCEPTED and len(twin.calls) == calls

    # Each STATUSTEXT for a command is sent once (the link dedups its own request's on_command echo).
    arm_texts = [t for _, t in texts(gcs) if t.startswith("Arm")]
    assert arm_texts.count("Arm: charging") == 2


def test_ground_station_setup_as_qgroundcontrol_asks(rig):
    """AUTOPILOT_VERSION on request, one read-only parameter, empty mission lists: QGC's connect sequence completes."""
    clock, twin, started = rig
    port = free_udp_port()
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    gcs.wait_ready()
    link = make_link(twin, f"udpout:127.0.0.1:{port}")
    pump(link, clock, gcs, lambda: gcs.of("HEARTBEAT"), "first heartbeat")
    gcs.command_long(SYS, COMP, mav2.MAV_CMD_REQUEST_MESSAGE, float(mav2.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    gcs.send("param_request_list", SYS, COMP)
    gcs.send("param_set", SYS, COMP, b"SYSID_THISMAV", 7.0, mav2.MAV_PARAM_TYPE_REAL32)
    gcs.send("param_request_read", SYS, COMP, b"NO_SUCH_PARAM", -1)
    gcs.send("mission_request_list", SYS, COMP, mav2.MAV_MISSION_TYPE_FENCE)
    pump(link, clock, gcs, lambda: gcs.of("AUTOPILOT_VERSION") and len(gcs.of("PARAM_VALUE")) >= 2 and gcs.of("MISSION_COUNT"), "set-up answers")
    assert acks(gcs, mav2.MAV_CMD_REQUEST_MESSAGE) == [mav2.MAV_RESULT_ACCEPTED]
    assert gcs.of("AUTOPILOT_VERSION")[0]["capabilities"] & mav2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    pv = gcs.of("PARAM_VALUE")
    assert all(r["param_id"] == "SYSID_THISMAV" and r["param_value"] == float(SYS) and r["param_count"] == 1 for r in pv)
    mc = gcs.of("MISSION_COUNT")[0]
    assert mc["count"] == 0 and mc["mission_type"] == mav2.MAV_MISSION_TYPE_FENCE and mc["target_system"] == GCS_SYSTEM
    assert twin.calls == []  # none of this touches the state machine
    pump(link, clock, gcs, lambda: len(gcs.of("HEARTBEAT")) >= 2, "one more heartbeat")
    assert len(gcs.of("PARAM_VALUE")) == 2  # the unknown parameter got no answer


def test_command_flood_is_rate_limited(rig):
    """A datagram of 20 ARM commands: at most COMMANDS_PER_POLL reach the state machine, the rest are told 'not now'."""
    clock, twin, _ = rig
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}")
    frames = b"".join(
        frame(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0))
        for _ in range(20)
    )
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    tx.settimeout(0.05)
    results = []
    try:
        tx.sendto(frames, ("127.0.0.1", port))
        parser = mav2.MAVLink(None)
        deadline = time.monotonic() + DEADLINE_S
        while len(results) < 20 and time.monotonic() < deadline:
            link.poll(clock.now())
            try:
                data = tx.recv(65536)
            except TimeoutError:
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "COMMAND_ACK":
                    results.append(m.result)
    finally:
        tx.close()
    assert len(twin.calls) == 4  # COMMANDS_PER_POLL: the first arms, the next three are refused by the twin
    assert results[0] == mav2.MAV_RESULT_ACCEPTED
    assert results[1:4] == [mav2.MAV_RESULT_DENIED] * 3
    assert results[4:] == [mav2.MAV_RESULT_TEMPORARILY_REJECTED] * 16
    assert link.diagnostics()[0].values["commands_rate_limited"] == "16"
