"""The MAVLink link plug-in: what it does with what a ground station sends (msg_docs "Messages accepted").

The link is driven directly, as the node drives it (test/mavlink_rig.py: a fake context
whose ``request`` is answered by a small stand-in state machine, and a real
``LaunchStepper`` run producing the samples and the separation, so every value on the
wire is physical). It is heard by the kit's ``GroundStation`` (catapult_twin/client/gcs.py:
pymavlink, receiving on its own thread) or by a raw socket decoded here. Expected values are computed here from
the stepper, the MAVLink spec and msg_docs/mavlink.md, not read back from the link.
What it sends: test_mavlink_link.py.
"""

from __future__ import annotations

import socket
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import mavlink_rig
import pytest
from conftest import free_udp_port
from mavlink_rig import (
    COMP,
    DEADLINE_S,
    SYS,
    MonoClock,
    Wire,
    acks,
    diag_values,
    frame,
    gcs_and_link,
    link_with_clock,
    make_link,
    pump,
    texts,
    wait_wire,
)
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.client.gcs import GCS_COMPONENT, GCS_SYSTEM
from catapult_twin.mavlink import messages
from catapult_twin.plugin_api.events import CommandAnswer

REPO = Path(__file__).resolve().parents[1]

rig = mavlink_rig.rig  # the fixture: (clock, twin, started ground stations)


# --- commands and set-up requests -----------------------------------------------------------------
def test_arm_abort_takeoff_acks_in_each_state(rig):
    """msg_docs "Messages accepted": COMMAND_LONG ARM_DISARM 1/0/other, NAV_TAKEOFF, other commands; COMMAND_ACK results in each
    state (retry_later -> TEMPORARILY_REJECTED); routing (another system ignored); a retransmission re-acked."""
    clock, twin, started = rig
    gcs, link = gcs_and_link(started, twin)
    pump(link, clock, lambda: gcs.messages("HEARTBEAT"), "first heartbeat")
    ARM, TKO = mav2.MAV_CMD_COMPONENT_ARM_DISARM, mav2.MAV_CMD_NAV_TAKEOFF

    def send(cmd, p1=0.0, target=SYS):
        n = len(gcs.messages("COMMAND_ACK"))
        gcs.send_command(cmd, [p1], target=(target, COMP))
        pump(link, clock, lambda: len(gcs.messages("COMMAND_ACK")) > n, f"ack of {cmd}")
        ack = gcs.messages("COMMAND_ACK")[-1]
        assert ack.command == cmd and ack.target_system == GCS_SYSTEM and ack.target_component == GCS_COMPONENT
        assert ack.progress == 0 and ack.result_param2 == 0  # msg_docs COMMAND_ACK fields
        return ack.result

    assert send(TKO) == mav2.MAV_RESULT_DENIED  # release from SAFE
    pump(link, clock, lambda: any("Release refused" in t for _, t in texts(gcs)), "refusal text")
    sev, text = next((s, t) for s, t in texts(gcs) if "Release refused" in t)
    assert sev == mav2.MAV_SEVERITY_WARNING and "SAFE" in text  # msg_docs: a refusal is WARNING, the reason travels
    assert send(ARM, 0.0) == mav2.MAV_RESULT_DENIED  # abort from SAFE
    twin.busy = True
    assert send(ARM, 1.0) == mav2.MAV_RESULT_TEMPORARILY_REJECTED
    twin.busy = False
    assert send(ARM, 1.0) == mav2.MAV_RESULT_ACCEPTED
    assert send(ARM, 1.0) == mav2.MAV_RESULT_DENIED  # arm when armed
    assert send(ARM, 0.0) == mav2.MAV_RESULT_ACCEPTED  # abort from ARMED
    assert twin.state == "SAFE"
    assert send(ARM, 0.5) == mav2.MAV_RESULT_DENIED  # param1 neither 0 nor 1: refused by the link itself
    pump(link, clock, lambda: any("ARM_DISARM refused" in t for _, t in texts(gcs)), "the param1 refusal text")
    assert (mav2.MAV_SEVERITY_WARNING, "ARM_DISARM refused: param1 0.5 is not 0 or 1") in texts(gcs)
    assert send(mav2.MAV_CMD_DO_SET_MODE, 1.0) == mav2.MAV_RESULT_UNSUPPORTED
    assert twin.calls == [("release", "mavlink"), ("abort", "mavlink"), ("arm", "mavlink"), ("arm", "mavlink"), ("arm", "mavlink"), ("abort", "mavlink")]

    # Another system's command: ignored (no ack, no request); the next command to us is answered.
    n_acks, n_calls = len(gcs.messages("COMMAND_ACK")), len(twin.calls)
    gcs.send_command(ARM, [1.0], target=(SYS + 41, COMP))
    assert send(TKO) == mav2.MAV_RESULT_DENIED
    assert len(gcs.messages("COMMAND_ACK")) == n_acks + 1 and twin.calls[n_calls:] == [("release", "mavlink")]
    assert link.diagnostics()[0].values["commands_other_target"] == "1"

    # A retransmission (confirmation 1) of an answered command is re-acked, not executed twice.
    assert send(ARM, 1.0) == mav2.MAV_RESULT_ACCEPTED
    calls = len(twin.calls)
    n = len(gcs.messages("COMMAND_ACK"))
    gcs.send_command(ARM, [1.0], target=(SYS, COMP), confirmation=1)
    pump(link, clock, lambda: len(gcs.messages("COMMAND_ACK")) > n, "re-ack")
    assert gcs.messages("COMMAND_ACK")[-1].result == mav2.MAV_RESULT_ACCEPTED and len(twin.calls) == calls

    # Each STATUSTEXT for a command is sent once (the link dedups its own request's on_command echo).
    arm_texts = [t for _, t in texts(gcs) if t.startswith("Arm")]
    assert arm_texts.count("Arm: charging") == 2
    assert (mav2.MAV_SEVERITY_NOTICE, "Arm: charging") in texts(gcs) and (mav2.MAV_SEVERITY_WARNING, "Abort: vented") in texts(gcs)


def test_ground_station_setup_as_qgroundcontrol_asks(rig):
    """AUTOPILOT_VERSION on request, one read-only parameter, empty mission lists: QGC's connect sequence completes."""
    clock, twin, started = rig
    gcs, link = gcs_and_link(started, twin)
    pump(link, clock, lambda: gcs.messages("HEARTBEAT"), "first heartbeat")
    gcs.send_command(mav2.MAV_CMD_REQUEST_MESSAGE, [float(mav2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)], target=(SYS, COMP))
    gcs.send("param_request_list", SYS, COMP)
    gcs.send("param_set", SYS, COMP, b"SYSID_THISMAV", 7.0, mav2.MAV_PARAM_TYPE_REAL32)
    gcs.send("param_request_read", SYS, COMP, b"NO_SUCH_PARAM", -1)
    gcs.send("param_request_read", SYS, COMP, b"SYSID_THISMAV", -1)  # by name
    gcs.send("param_request_read", SYS, COMP, b"", 0)  # by index
    gcs.send("param_request_read", SYS, COMP, b"", 1)  # no such index
    gcs.send("mission_request_list", SYS, COMP, mav2.MAV_MISSION_TYPE_FENCE)
    pump(link, clock, lambda: gcs.messages("AUTOPILOT_VERSION") and len(gcs.messages("PARAM_VALUE")) >= 4 and gcs.messages("MISSION_COUNT"), "set-up answers")
    assert acks(gcs, mav2.MAV_CMD_REQUEST_MESSAGE) == [mav2.MAV_RESULT_ACCEPTED]
    assert gcs.messages("AUTOPILOT_VERSION")[0].capabilities & mav2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    pv = gcs.messages("PARAM_VALUE")
    assert all(r.param_id == "SYSID_THISMAV" and r.param_value == float(SYS) and r.param_count == 1 for r in pv)
    assert all(r.param_index == 0 and r.param_type == mav2.MAV_PARAM_TYPE_REAL32 for r in pv)
    assert link.diagnostics()[0].values["param_set_refused"] == "1"  # read-only: answered with the unchanged value
    mc = gcs.messages("MISSION_COUNT")[0]
    assert mc.count == 0 and mc.mission_type == mav2.MAV_MISSION_TYPE_FENCE and mc.target_system == GCS_SYSTEM
    assert twin.calls == []  # none of this touches the state machine
    pump(link, clock, lambda: len(gcs.messages("HEARTBEAT")) >= 2, "one more heartbeat")
    assert len(gcs.messages("PARAM_VALUE")) == 4  # the unknown name and index got no answer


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


# --- msg_docs "Messages accepted", row by row ----------------------------------------------------
def _command_long(cmd: int, p1: float = 0.0, p2: float = 0.0, target=(SYS, COMP), confirmation: int = 0):
    return mav2.MAVLink_command_long_message(target[0], target[1], cmd, confirmation, p1, p2, 0, 0, 0, 0, 0)


class _Gcs:
    """A raw-socket ground station at a udpout link's destination: sends hand-packed frames back to the link."""

    def __init__(self, twin, clock=None, **values):
        self.wire = Wire()
        url = f"udpout:127.0.0.1:{self.wire.port}"
        self.link = link_with_clock(twin, url, clock, **values) if clock is not None else make_link(twin, url, **values)
        self.twin = twin
        wait_wire(self.link, twin.clock.now, [self.wire], lambda: self.wire.senders, "the link's first frame (its address)")
        self.link_port = next(iter(self.wire.senders))[1]

    def send(self, msg) -> None:
        self.wire.send(frame(msg), self.link_port)

    def ask(self, msg, mtype: str = "COMMAND_ACK"):
        """Send ``msg``; the first new ``mtype`` that comes back."""
        n = len(self.wire.of(mtype))
        self.send(msg)
        wait_wire(self.link, self.twin.clock.now, [self.wire], lambda: len(self.wire.of(mtype)) > n, f"a {mtype}")
        return self.wire.of(mtype)[n]

    def texts_between(self, first, marker: str) -> list:
        """STATUSTEXTs after message ``first`` up to our own ``marker`` text (sent now, so everything before it has gone out)."""
        self.link.statustext(mav2.MAV_SEVERITY_DEBUG, marker)
        wait_wire(self.link, self.twin.clock.now, [self.wire], lambda: any(m.get_type() == "STATUSTEXT" and m.text == marker for m in self.wire.msgs), marker)
        msgs = self.wire.msgs[self.wire.msgs.index(first) + 1 :]
        return [m.text for m in msgs[: [m.get_type() == "STATUSTEXT" and m.text == marker for m in msgs].index(True)] if m.get_type() == "STATUSTEXT"]

    def close(self) -> None:
        self.wire.close()


def test_command_int_broadcast_force_and_unsupported_commands(rig):
    """msg_docs: COMMAND_INT as COMMAND_LONG; target 0 (broadcast) is ours; param2 = 21196 (force) not honoured;
    REQUEST_AUTOPILOT_CAPABILITIES answered with AUTOPILOT_VERSION; any other command UNSUPPORTED, no STATUSTEXT."""
    _, twin, _ = rig
    g = _Gcs(twin)
    try:
        arm_int = mav2.MAVLink_command_int_message(0, 0, 0, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 1.0, 0, 0, 0, 0, 0, 0)
        ack = g.ask(arm_int)
        assert (ack.command, ack.result) == (mav2.MAV_CMD_COMPONENT_ARM_DISARM, mav2.MAV_RESULT_ACCEPTED) and twin.calls == [("arm", "mavlink")]
        assert g.ask(_command_long(mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 21196.0)).result == mav2.MAV_RESULT_DENIED  # armed already: force or not
        takeoff_int = mav2.MAVLink_command_int_message(SYS, 0, 0, mav2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0, 10.0)
        assert g.ask(takeoff_int).result == mav2.MAV_RESULT_ACCEPTED and twin.state == "LAUNCHING"
        calls = list(twin.calls)
        av_ack = g.ask(_command_long(mav2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0))
        assert av_ack.result == mav2.MAV_RESULT_ACCEPTED
        wait_wire(g.link, twin.clock.now, [g.wire], lambda: g.wire.of("AUTOPILOT_VERSION"), "AUTOPILOT_VERSION")
        for cmd, p1 in ((mav2.MAV_CMD_REQUEST_MESSAGE, float(mav2.MAVLINK_MSG_ID_RC_CHANNELS)), (mav2.MAV_CMD_DO_SET_MODE, 1.0)):
            ack = g.ask(_command_long(cmd, p1))
            assert (ack.command, ack.result) == (cmd, mav2.MAV_RESULT_UNSUPPORTED)
            assert g.texts_between(ack, f"after {cmd}") == [], "an unsupported command got a STATUSTEXT"
        assert twin.calls == calls and diag_values(g.link)["commands_unsupported"] == "2"
    finally:
        g.close()


def test_retransmission_within_3_s_is_answered_not_run_again(rig):
    """msg_docs: same command from the same sender with confirmation > 0 within 3 s of the answer: the cached result, not run twice."""
    _, twin, _ = rig
    mono = MonoClock(1000.0)
    g = _Gcs(twin, mono)
    arm = mav2.MAV_CMD_COMPONENT_ARM_DISARM
    try:
        assert g.ask(_command_long(arm, 1.0)).result == mav2.MAV_RESULT_ACCEPTED and len(twin.calls) == 1
        mono.t = 1000.0 + 2.9
        assert g.ask(_command_long(arm, 1.0, confirmation=1)).result == mav2.MAV_RESULT_ACCEPTED  # the cached answer
        assert len(twin.calls) == 1
        mono.t = 1000.0 + 3.1
        assert g.ask(_command_long(arm, 1.0, confirmation=2)).result == mav2.MAV_RESULT_DENIED  # run: already armed
        assert len(twin.calls) == 2
        assert g.ask(_command_long(arm, 1.0)).result == mav2.MAV_RESULT_DENIED and len(twin.calls) == 3  # confirmation 0: a new command
    finally:
        g.close()


def test_command_statustext_severity_per_command(rig):
    """msg_docs STATUSTEXT: a command accepted (any source): arm, release NOTICE; abort WARNING; reset, clear_fault INFO;
    refused: WARNING, with the node's reason."""
    _, twin, _ = rig
    g = _Gcs(twin)
    want = {"arm": 5, "release": 5, "abort": 4, "reset": 6, "clear_fault": 6}  # MAV_SEVERITY values (common.xml)
    try:
        for command in want:
            g.link.on_command(command, "ros", CommandAnswer(True, f"{command.replace('_', ' ')}: A -> B"), twin.clock.now())
            g.link.on_command(command, "ros", CommandAnswer(False, f"{command} refused in X: not now"), twin.clock.now())
        wait_wire(g.link, twin.clock.now, [g.wire], lambda: len(g.wire.of("STATUSTEXT")) >= 2 * len(want), "the command texts")
    finally:
        g.close()
    got = [(m.severity, m.text) for m in g.wire.of("STATUSTEXT")]
    for command, severity in want.items():
        name = command.replace("_", " ")
        assert (severity, f"{name[:1].upper()}{name[1:]}: A -> B") in got, (command, got)
        assert (4, f"{command[:1].upper()}{command[1:]} refused in X: not now") in got, (command, got)


def test_system_and_component_ids_are_ours(rig):
    """msg_docs parameters: mavlink.system_id / component_id are the source of every frame, the target we obey
    (MAVLink routing), and SYSID_THISMAV."""
    _, twin, _ = rig
    g = _Gcs(twin, **{"mavlink.system_id": 42, "mavlink.component_id": 7})
    try:
        hb = g.wire.msgs[0]
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (42, 7)
        g.send(_command_long(mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(SYS, COMP)))  # 1/1 is someone else now
        g.send(_command_long(mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(42, 1)))  # our system, another component
        ack = g.ask(_command_long(mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(42, 7)))
        assert ack.result == mav2.MAV_RESULT_ACCEPTED and twin.calls == [("arm", "mavlink")]
        assert diag_values(g.link)["commands_other_target"] == "2"
        pv = g.ask(mav2.MAVLink_param_request_read_message(42, 7, b"SYSID_THISMAV", -1), "PARAM_VALUE")
        assert pv.param_value == 42.0
    finally:
        g.close()


def test_autopilot_version_encodes_the_package_version(rig):
    """msg_docs AUTOPILOT_VERSION: flight_sw_version = major<<24 | minor<<16 | patch<<8 | FIRMWARE_VERSION_TYPE_DEV.

    The version comes from package.xml (what colcon installs), FIRMWARE_VERSION_TYPE_DEV is 0 in common.xml.
    """
    clock, twin, _ = rig
    version = ET.parse(REPO / "package.xml").getroot().findtext("version")  # an XML parser: a malformed manifest fails here too
    major, minor, patch = (int(x) for x in version.split("."))
    wire = Wire()
    try:
        link = make_link(twin, f"udpout:127.0.0.1:{wire.port}")
        wait_wire(link, clock.now, [wire], lambda: wire.senders, "the link's first frame (its address)")
        request = mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_REQUEST_MESSAGE, 0, 148.0, 0, 0, 0, 0, 0, 0)
        wire.send(frame(request), next(iter(wire.senders))[1])
        wait_wire(link, clock.now, [wire], lambda: wire.of("AUTOPILOT_VERSION"), "AUTOPILOT_VERSION")
    finally:
        wire.close()
    av = wire.of("AUTOPILOT_VERSION")[0]
    sw = av.flight_sw_version
    assert (sw >> 24, (sw >> 16) & 0xFF, (sw >> 8) & 0xFF, sw & 0xFF) == (major, minor, patch, 0)
    assert av.capabilities == (mav2.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mav2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT)
    assert (av.middleware_sw_version, av.os_sw_version, av.board_version, av.vendor_id, av.product_id, av.uid) == (0, 0, 0, 0, 0, 0)


@pytest.mark.parametrize("version, parts", [("2.10.3", (2, 10, 3)), ("1.2.3rc1", (1, 2, 3)), ("4", (4, 0, 0)), ("300.1.2", (255, 1, 2))])
def test_flight_sw_version_of_other_versions(version, parts):
    """One byte per part (MAVLink's encoding); a pre-release suffix does not break the AUTOPILOT_VERSION answer."""
    sw = messages.flight_sw_version(version)
    assert sw == parts[0] * 2**24 + parts[1] * 2**16 + parts[2] * 2**8 + 0
