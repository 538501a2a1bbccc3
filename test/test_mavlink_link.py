"""The MAVLink link plug-in: what it sends and what it does with what it receives.

The link is driven directly, as the node drives it (test/mavlink_rig.py: a fake context
whose ``request`` is answered by a small stand-in state machine, and a real
``LaunchStepper`` run producing the samples and the separation, so every value on the
wire is physical). It is heard by the kit's ``GroundStation`` (catapult_twin/client/gcs.py:
pymavlink, receiving on its own thread) or by a raw socket decoded here. Expected values are computed here from
the stepper, the MAVLink spec and msg_docs/mavlink.md, not read back from the link.
Commands: test_mavlink_commands.py; peers, signing, status: test_mavlink_health.py;
transports: test_mavlink_transport.py.
"""

from __future__ import annotations

import dataclasses
import math
import random
import socket
import time
from pathlib import Path

import mavlink_rig
import numpy as np
import pytest
from conftest import free_udp_port
from mavlink_rig import (
    COMP,
    DEADLINE_S,
    SYS,
    FakeClock,
    FakeTwin,
    Wire,
    a_separation,
    acks,
    gcs_and_link,
    make_link,
    pump,
    texts,
    wait_wire,
)
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.client.gcs import GroundStation
from catapult_twin.mavlink import link as mavlink_link
from catapult_twin.model import CatapultParams, LaunchStepper, simulate
from catapult_twin.plugin_api import observers

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "msg_docs" / "mavlink.md"

rig = mavlink_rig.rig  # the fixture: (clock, twin, started ground stations)


# --- plug-in contract -----------------------------------------------------------------------


def test_plugin_is_registered_with_its_parameters():
    """msg_docs "Parameters": the plug-in is loaded by the node, with its documented defaults."""
    assert "catapult_twin.mavlink.link" in observers.PLUGINS
    specs = {s.name: s for s in mavlink_link.PARAMETERS}
    assert specs["mavlink.enabled"].default is True
    assert specs["mavlink.url"].default == "udpout:127.0.0.1:14550"
    assert specs["mavlink.system_id"].default == 1
    assert specs["mavlink.component_id"].default == mav2.MAV_COMP_ID_AUTOPILOT1
    assert specs["mavlink.signing_key_file"].default == ""
    assert isinstance(specs["mavlink.vfr_hud_rate"].default, float) and specs["mavlink.vfr_hud_rate"].lo >= 20.0


@pytest.mark.parametrize(
    "values, fragment",
    [
        ({"mavlink.url": "udpout:127.0.0.1:99999"}, "99999"),
        ({"mavlink.url": "ws://127.0.0.1:1"}, "not supported"),
        ({"mavlink.url": "tcp:127.0.0.1"}, "HOST:PORT"),
        ({"mavlink.system_id": 0}, "mavlink.system_id"),
        ({"mavlink.vfr_hud_rate": 5.0}, "20.0..200.0"),
        ({"mavlink.signing_key_file": "/nonexistent/key"}, "/nonexistent/key"),
    ],
)
def test_bad_parameters_are_named(values, fragment):
    """msg_docs "Parameters": a malformed URL, an id out of range, an unreadable key file stop the start, naming the value."""
    clock = FakeClock()
    twin = FakeTwin(clock)
    with pytest.raises(ValueError, match=None) as err:
        mavlink_link.create({"mavlink.url": f"udpout:127.0.0.1:{free_udp_port()}", **values}, twin.context())
    assert fragment in str(err.value)


def test_disabled_opens_nothing():
    """msg_docs: `mavlink.enabled` off = no socket, a diagnostics entry says "disabled"."""
    twin = FakeTwin(FakeClock())
    link = mavlink_link.create({"mavlink.enabled": False}, twin.context())
    assert not isinstance(link, mavlink_link.MavlinkLink)
    assert "disabled" in link.diagnostics()[0].message


# --- telemetry --------------------------------------------------------------------------------


def test_heartbeat_rate_and_content(rig):
    """msg_docs "Messages sent": HEARTBEAT and EXTENDED_SYS_STATE 1 Hz on the node clock, the idle VFR_HUD with them.

    Judged by counts on node-clock stamps chosen here (polls 1-30 ms apart, at random), not by
    arrival times, so a host freeze cannot break it: one message each at the first poll, then one
    at the first poll of each further second of the node clock. A marker sent last tells when
    everything before it has arrived (one socket to one socket on loopback keeps the order).
    """
    _, twin, started = rig
    gcs, link = gcs_and_link(started, twin)
    rng = random.Random(5)
    stamps = [twin.boot_ns]
    while stamps[-1] < twin.boot_ns + 20_500_000_000:  # 21 heartbeats: a period 5 % off gives 20 or 22
        stamps.append(stamps[-1] + rng.randint(1, 30) * 1_000_000)
    for stamp in stamps:
        link.poll(stamp)
    link.statustext(mav2.MAV_SEVERITY_INFO, "marker")
    drain_until(gcs, lambda: any(r.text == "marker" for r in gcs.messages("STATUSTEXT")), "the marker after the heartbeats")
    want = (stamps[-1] - stamps[0]) // 1_000_000_000 + 1  # at 0, 1, 2, ... 20 s
    hb = gcs.messages("HEARTBEAT")
    assert len(hb) == want, f"{len(hb)} heartbeats over {(stamps[-1] - stamps[0]) * 1e-9:.3f} s of node clock, want {want}"
    assert len(gcs.messages("EXTENDED_SYS_STATE")) == want and len(gcs.messages("VFR_HUD")) == want
    h = hb[-1]
    assert (h.get_srcSystem(), h.get_srcComponent()) == (SYS, COMP)
    assert h.get_type() == "HEARTBEAT" and h.autopilot == mav2.MAV_AUTOPILOT_GENERIC
    assert h.mavlink_version == 3
    assert h.base_mode == mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # SAFE: custom mode, not armed
    assert h.custom_mode == 0 and h.system_status == mav2.MAV_STATE_STANDBY
    assert h.type == mav2.MAV_TYPE_FIXED_WING  # msg_docs: the UAV, a fixed wing (1)
    assert all(r.landed_state == mav2.MAV_LANDED_STATE_ON_GROUND and r.vtol_state == 0 for r in gcs.messages("EXTENDED_SYS_STATE"))
    # msg_docs: VFR_HUD "1 Hz otherwise"; 0 before release, heading 0.
    assert all(r.throttle == 0 and r.groundspeed == 0.0 and r.heading == 0 for r in gcs.messages("VFR_HUD"))
    diag = link.diagnostics()[0]
    assert diag.values["signing"] == "off" and int(diag.values["sent"]) == 3 * want + 1


def drain_until(gcs: GroundStation, until, what: str, timeout: float = DEADLINE_S) -> None:
    """Wait (the link is not polled; the ground station receives on its thread) until ``until()``, or fail naming ``what``."""
    deadline = time.monotonic() + timeout
    while not until():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


def test_heartbeat_type_is_fixed_wing(rig):
    """Decode one HEARTBEAT here from the raw bytes (to_dict() hides the 'type' field)."""
    clock, twin, _ = rig
    port = free_udp_port()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", port))
    rx.settimeout(DEADLINE_S)
    try:
        link = make_link(twin, f"udpout:127.0.0.1:{port}")
        link.poll(clock.now())
        parser = mav2.MAVLink(None)
        msg = None
        while msg is None or msg.get_type() != "HEARTBEAT":
            msg = parser.parse_char(rx.recv(65536))
        assert msg.type == mav2.MAV_TYPE_FIXED_WING
    finally:
        rx.close()


def test_full_launch_over_mavlink(rig):
    """Arm and release by COMMAND_LONG; landed states in order; HUD; LAUNCH_SPD and its STATUSTEXT."""
    clock, twin, started = rig
    gcs, link = gcs_and_link(started, twin)
    pump(link, clock, lambda: gcs.messages("HEARTBEAT"), "first heartbeat")

    gcs.send_command(mav2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], target=(SYS, COMP))
    pump(link, clock, lambda: acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM), "ARM ack")
    assert acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM) == [mav2.MAV_RESULT_ACCEPTED]
    assert twin.calls == [("arm", "mavlink")] and twin.state == "ARMED"
    pump(link, clock, lambda: any(r.base_mode & mav2.MAV_MODE_FLAG_SAFETY_ARMED for r in gcs.messages("HEARTBEAT")), "armed heartbeat")

    gcs.send_command(mav2.MAV_CMD_NAV_TAKEOFF, target=(SYS, COMP))
    pump(link, clock, lambda: acks(gcs, mav2.MAV_CMD_NAV_TAKEOFF), "TAKEOFF ack")
    assert acks(gcs, mav2.MAV_CMD_NAV_TAKEOFF) == [mav2.MAV_RESULT_ACCEPTED]
    samples = twin.fly()
    # fly() sends a whole launch's telemetry faster than real time; the ground station parses it on
    # its own thread, so wait (bounded) until the HUDs it asserts below have arrived, not just LAUNCH_SPD.
    settle_ns = twin.release_ns + round(samples[-1].t * 1e9)
    hud_floor = 20.0 * (settle_ns - twin.release_ns) * 1e-9 - 1

    def hud_count() -> int:
        return sum(r.groundspeed > 0.0 or r.throttle > 0 for r in gcs.messages("VFR_HUD"))

    pump(link, clock, lambda: gcs.messages("NAMED_VALUE_FLOAT") and len(gcs.messages("HEARTBEAT")) >= 3, "LAUNCH_SPD")
    pump(link, clock, lambda: hud_count() >= hud_floor, f">= {hud_floor:.0f} VFR_HUDs from release to settling")

    # The takeoff-speed event: once, float32 of the launch speed, stamped at separation.
    nvf = gcs.messages("NAMED_VALUE_FLOAT")
    assert len(nvf) == 1 and nvf[0].name == "LAUNCH_SPD"
    assert np.float32(nvf[0].value) == np.float32(twin.launch_speed)
    assert nvf[0].time_boot_ms == (twin.separation_stamp - twin.boot_ns) // 1_000_000
    assert 10.0 < twin.launch_speed < 30.0  # a physical launch: the values on the wire come from the model
    # with the speed margin: launch speed / lift-off speed sqrt(2 M g cos(phi) / (rho S Cy)) of
    # docs/model.md §10, from the default UAV's numbers (50 kg, 3.8 m^2, Cy 0.865, 1.225 kg/m^3, phi 0)
    lift_off = math.sqrt(2.0 * 50.0 * 9.80665 * math.cos(0.0) / (1.225 * 3.8 * 0.865))
    margin = twin.launch_speed / lift_off
    assert 1.2 < margin < 1.3  # CatapultParams(): 19.9 m/s at its 0.9 MPa default
    want = f"Launch: takeoff {twin.launch_speed:.2f} m/s, peak {twin.peak_g:.1f} g, margin {margin:.2f}"
    assert (mav2.MAV_SEVERITY_NOTICE, want) in texts(gcs), texts(gcs)
    assert len(want) == 50, "one STATUSTEXT, no chunks, at this launch"
    assert sum(r.text == want for r in gcs.messages("STATUSTEXT")) == 1, "sent whole in one STATUSTEXT"
    # msg_docs STATUSTEXT "arm accepted (the prediction)": INFO, from an offline run of its own here.
    predicted = simulate(twin.params, series=False).result
    want = f"Launch 1: predicted {predicted.launch_speed:.2f} m/s, {predicted.peak_launch_accel_g:.1f} g"
    assert (mav2.MAV_SEVERITY_INFO, want) in texts(gcs), texts(gcs)

    # Landed state: ON_GROUND, then TAKEOFF, then IN_AIR, in that order and never back.
    seq = [r.landed_state for r in gcs.messages("EXTENDED_SYS_STATE")]
    changes = [s for i, s in enumerate(seq) if i == 0 or s != seq[i - 1]]
    assert changes == [mav2.MAV_LANDED_STATE_ON_GROUND, mav2.MAV_LANDED_STATE_TAKEOFF, mav2.MAV_LANDED_STATE_IN_AIR]

    # System status: STANDBY before release, ACTIVE after; armed flag from ARMED on.
    statuses = [r.system_status for r in gcs.messages("HEARTBEAT")]
    assert statuses[0] == mav2.MAV_STATE_STANDBY and statuses[-1] == mav2.MAV_STATE_ACTIVE
    assert gcs.messages("HEARTBEAT")[-1].base_mode & mav2.MAV_MODE_FLAG_SAFETY_ARMED

    # VFR_HUD from release to settling at >= 20 Hz of the node clock, speeds = the trolley's while attached.
    huds = [r for r in gcs.messages("VFR_HUD") if r.groundspeed > 0.0 or r.throttle > 0]
    assert len(huds) >= 20.0 * (settle_ns - twin.release_ns) * 1e-9 - 1
    # The first, sent at release with the LAUNCHING heartbeat: at rest, T(0) = T0 (docs/model.md eq. 6.4).
    assert (huds[0].groundspeed, huds[0].airspeed, huds[0].throttle, huds[0].alt) == (0.0, 0.0, 100, 0.0)
    speeds = {0.0} | {round(float(np.float32(s.d.v)), 4) for s in samples if s.attached}
    attached = [r for r in huds if r.groundspeed < twin.launch_speed - 1e-3]
    assert attached and all(round(r.groundspeed, 4) in speeds and r.airspeed == r.groundspeed for r in attached)
    # Throttle = 100 T(v) / T0 with docs/model.md eq. 6.4's propeller: T(v) = T0 max(0, 1 - v / (J0 f D)).
    p = twin.params
    for r in attached:
        want_thr = 100.0 * max(0.0, 1.0 - r.groundspeed / p.zero_thrust_speed)
        assert abs(r.throttle - want_thr) <= 0.51 + 1e-3
    assert all(r.heading == 0 for r in huds)  # the twin has no geography
    assert attached[0].throttle >= 90  # full static thrust at release


def test_hud_never_shows_the_trolley_alone_as_the_uav(rig):
    """The step holding the separation reaches on_sample before on_separation: that sample is the
    trolley alone (phase free); the HUD must wait for the launch speed rather than show it."""
    clock, twin, _ = rig
    port = free_udp_port()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", port))
    rx.settimeout(0.2)
    try:
        link = make_link(twin, f"udpout:127.0.0.1:{port}")
        stepper = LaunchStepper(twin.params)
        release = clock.now()
        link.on_arm(twin.params, simulate(twin.params, series=False).result, 1, release)
        link.on_release(release)
        while stepper.separation is None:
            sample = stepper.step()
        assert not sample.attached and sample.d.v < stepper.separation.v
        link.on_sample(sample, release + 10**9)  # long past due: a HUD would go out now
        link.on_separation(stepper.separation, 5.0, release + round(stepper.separation.t * 1e9))
        link.on_sample(stepper.step(), release + 10**9 + 10**6)
        parser, huds = mav2.MAVLink(None), []
        while True:
            try:
                data = rx.recv(65536)
            except TimeoutError:
                break
            huds += [m for m in parser.parse_buffer(data) or [] if m.get_type() == "VFR_HUD"]
    finally:
        rx.close()
    speeds = [h.groundspeed for h in huds]
    assert np.float32(sample.d.v) not in speeds
    assert speeds[-1] == np.float32(stepper.separation.v)  # the UAV's speed once it is known


def _udpout_to(wire: Wire, twin: FakeTwin, **values):
    return make_link(twin, f"udpout:127.0.0.1:{wire.port}", **values)


@pytest.mark.parametrize("thrust_ratio, want_throttle", [(0.2, 100), (0.0, 0)])
def test_release_hud_has_full_throttle_with_the_launching_heartbeat(rig, thrust_ratio, want_throttle):
    """msg_docs VFR_HUD: throttle = 100 T(v)/T0, "100 at release"; 0 "with thrust off".

    docs/model.md eq. 6.4: T(v) = T0 max(0, 1 - v/(J0 f D)), so at release (v = 0) T = T0 whenever T0 > 0.
    """
    clock, twin, _ = rig
    base = CatapultParams()
    twin.params = dataclasses.replace(base, uav=dataclasses.replace(base.uav, static_thrust_ratio=thrust_ratio))
    assert (twin.params.static_thrust > 0) == (want_throttle == 100)
    wire = Wire()
    try:
        link = _udpout_to(wire, twin)
        link.poll(clock.now())  # one HUD on the ground first
        assert twin.request("arm", "mavlink").accepted and twin.request("release", "mavlink").accepted
        wait_wire(link, clock.now, [wire], lambda: _after_launching(wire.msgs, "VFR_HUD"), "the VFR_HUD after the LAUNCHING heartbeat")
    finally:
        wire.close()
    hud = _after_launching(wire.msgs, "VFR_HUD")[0]
    assert hud.throttle == want_throttle and hud.airspeed == 0.0 and hud.groundspeed == 0.0 and hud.alt == 0.0 and hud.climb == 0.0
    # Before release (the 1 Hz HUD on the ground): throttle 0 (msg_docs: "0 before release").
    before = wire.msgs[: wire.msgs.index(_after_launching(wire.msgs, "HEARTBEAT")[0])]
    assert [m.throttle for m in before if m.get_type() == "VFR_HUD"] and all(m.throttle == 0 for m in before if m.get_type() == "VFR_HUD")


def _after_launching(msgs: list, mtype: str) -> list:
    """The ``mtype`` messages from the first HEARTBEAT with custom_mode LAUNCHING (3, msg_docs) on."""
    start = next((i for i, m in enumerate(msgs) if m.get_type() == "HEARTBEAT" and m.custom_mode == 3), None)
    return [] if start is None else [m for m in msgs[start:] if m.get_type() == mtype]


def test_time_boot_ms_wraps_at_2_pow_32(rig):
    """msg_docs "Messages sent": time_boot_ms = ms of the node clock since start, wrapping at 2^32."""
    clock, twin, _ = rig
    wire = Wire()
    try:
        boot = 1_000_000_000_000  # any start; the separation comes ~49.7 days after it
        link = twin.link = mavlink_link.create({"mavlink.url": f"udpout:127.0.0.1:{wire.port}"}, twin.context(boot_ns=boot))
        elapsed_ms = 2**32 + 1234
        stamp = boot + elapsed_ms * 1_000_000 + 999_999  # the fraction of a ms is cut, not rounded
        link.on_separation(a_separation(), 5.0, stamp)
        wait_wire(link, clock.now, [wire], lambda: wire.of("NAMED_VALUE_FLOAT"), "LAUNCH_SPD")
    finally:
        wire.close()
    assert wire.of("NAMED_VALUE_FLOAT")[0].time_boot_ms == elapsed_ms % 2**32 == 1234


def test_heartbeat_poweroff_at_shutdown(rig):
    """msg_docs HEARTBEAT: "one with system_status = MAV_STATE_POWEROFF at shutdown", the last frame sent."""
    clock, twin, _ = rig
    wire = Wire()
    try:
        link = _udpout_to(wire, twin)
        assert twin.request("arm", "mavlink").accepted  # ARMED: mode and armed flag stay as they are
        link.poll(clock.now())
        link.close()
        twin.link = None
        deadline = time.monotonic() + DEADLINE_S
        while not any(m.get_type() == "HEARTBEAT" and m.system_status == 7 for m in wire.msgs) and time.monotonic() < deadline:
            wire.drain()
            time.sleep(0.005)
    finally:
        wire.close()
    last = wire.msgs[-1]
    assert last.get_type() == "HEARTBEAT" and last.system_status == 7, wire.msgs[-3:]  # MAV_STATE_POWEROFF = 7 (common.xml)
    assert last.custom_mode == 2 and last.base_mode & 128  # ARMED (msg_docs custom_mode table), MAV_MODE_FLAG_SAFETY_ARMED
    assert [m.system_status for m in wire.of("HEARTBEAT")].count(7) == 1


def _doc_mode_table() -> dict[str, tuple[int, str, str]]:
    """msg_docs/mavlink.md's mode table: state -> (custom_mode, MAVProxy's name, QGroundControl's name)."""
    text = DOCS.read_text()
    section = text[text.index("### Mode names in ground stations") :]
    rows = {}
    for line in section.splitlines()[1:]:
        if line.startswith("#"):
            break
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[1].isdigit():
            rows[cells[0]] = (int(cells[1]), cells[2], cells[3])
    return rows


def test_mode_names_in_mavproxy_and_qgroundcontrol_as_documented(rig):
    """msg_docs "Mode names in ground stations": what each twin state shows as, computed the ground stations' way.

    MAVProxy names modes with pymavlink's ``mode_string_v10`` (a fixed-wing custom_mode is read as
    an ArduPlane mode); QGroundControl's generic firmware plug-in (``FirmwarePlugin::flightMode``)
    shows a custom mode as ``Custom:0x<hex>``. Each HEARTBEAT is the link's own, off the wire.
    """
    clock, twin, _ = rig
    table = _doc_mode_table()
    states = ["SAFE", "CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "FAULT"]
    assert set(table) == {*states, "any other"}, table
    wire = Wire()
    try:
        link = _udpout_to(wire, twin)
        for state in [*states, "NO_SUCH_STATE"]:
            link.on_state(state, "SAFE", "", clock.now())
        wait_wire(link, clock.now, [wire], lambda: len(wire.of("HEARTBEAT")) >= len(states) + 1, "a heartbeat per state")
    finally:
        wire.close()
    by_state = dict(zip([*states, "any other"], wire.of("HEARTBEAT")[: len(states) + 1], strict=True))
    for state, hb in by_state.items():
        custom_mode, mavproxy, qgc = table[state]
        assert hb.custom_mode == custom_mode, state
        assert mavutil.mode_string_v10(hb) == mavproxy, (state, mavutil.mode_string_v10(hb))
        assert hb.base_mode & mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and f"Custom:0x{hb.custom_mode:x}" == qgc, state


def test_fault_and_long_reason_statustext(rig):
    clock, twin, started = rig
    gcs, link = gcs_and_link(started, twin)
    reason = "receiver overpressure: 3.21 MPa gauge above the rated 3.00 MPa; vented to SAFE, check the regulator"
    link.on_fault("overpressure", reason, clock.now())
    want = f"Fault overpressure: {reason}"
    n_chunks = math.ceil(len(want) / 50)
    pump(link, clock, lambda: len(gcs.messages("STATUSTEXT")) >= n_chunks, "fault STATUSTEXT chunks")
    chunks = gcs.messages("STATUSTEXT")
    assert all(c.severity == mav2.MAV_SEVERITY_CRITICAL for c in chunks)  # msg_docs: a fault is CRITICAL (2)
    assert len({c.id for c in chunks}) == 1 and chunks[0].id != 0
    assert [c.chunk_seq for c in chunks] == list(range(n_chunks))
    assert "".join(c.text for c in chunks) == want
    assert gcs.statustexts() == [(mav2.MAV_SEVERITY_CRITICAL, want)]  # the kit joins them


def drain_wire(wire: Wire, until, what: str, timeout: float = DEADLINE_S) -> None:
    """Drain ``wire`` (the link is not polled: what arrives was sent at once) until ``until()``."""
    deadline = time.monotonic() + timeout
    while not until():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; got {[m.get_type() for m in wire.msgs]}")
        wire.drain()
        time.sleep(0.002)


def test_heartbeat_and_landed_state_at_once_on_every_state_change(rig):
    """msg_docs HEARTBEAT "plus one at once on every state change", its armed flag and system_status per state;
    EXTENDED_SYS_STATE "at once on every change": TAKEOFF from release, IN_AIR from separation, ON_GROUND again
    from SAFE/CHARGING/ARMED. No poll runs: all of it must go out from the hook itself."""
    _, twin, _ = rig
    armed = {"ARMED", "LAUNCHING", "BRAKING", "LAUNCHED"}
    status = {"SAFE": 3, "CHARGING": 3, "ARMED": 3, "LAUNCHING": 4, "BRAKING": 4, "LAUNCHED": 4, "FAULT": 5}  # STANDBY, ACTIVE, CRITICAL
    custom = {"SAFE": 0, "CHARGING": 1, "ARMED": 2, "LAUNCHING": 3, "BRAKING": 4, "LAUNCHED": 5, "FAULT": 6}
    sequence = ["CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "SAFE", "FAULT"]
    want = []
    landed = 1  # ON_GROUND at start
    for state in sequence:
        new = {"LAUNCHING": 3, "BRAKING": 2, "LAUNCHED": 2, "SAFE": 1, "CHARGING": 1, "ARMED": 1}.get(state, landed)
        if new != landed:
            want.append(("EXTENDED_SYS_STATE", new))
            landed = new
        want.append(("HEARTBEAT", custom[state], 128 if state in armed else 0, status[state]))
    wire = Wire()
    try:
        link = _udpout_to(wire, twin)
        for previous, state in zip(["SAFE", *sequence], sequence, strict=False):
            link.on_state(state, previous, "", twin.clock.now())
        drain_wire(wire, lambda: len(wire.msgs) >= len(want), f"{len(want)} messages")
    finally:
        wire.close()
    got = [
        ("EXTENDED_SYS_STATE", m.landed_state) if m.get_type() == "EXTENDED_SYS_STATE" else ("HEARTBEAT", m.custom_mode, m.base_mode & 128, m.system_status)
        for m in wire.msgs
    ]
    assert got == want


@pytest.mark.parametrize("rate", [20.0, 100.0])
def test_vfr_hud_rate_follows_the_parameter(rig, rate):
    """msg_docs VFR_HUD: one at release, then ``mavlink.vfr_hud_rate`` on the node clock until settled (one more there)."""
    _, twin, _ = rig
    wire = Wire()
    try:
        link = _udpout_to(wire, twin, **{"mavlink.vfr_hud_rate": rate})
        poll = link.poll
        link.poll = lambda stamp: (poll(stamp), wire.drain())  # the flight runs faster than real time: read as it goes
        assert twin.request("arm", "mavlink").accepted and twin.request("release", "mavlink").accepted
        samples = twin.fly()
        drain_wire(wire, lambda: any(m.get_type() == "HEARTBEAT" and m.custom_mode == 5 for m in wire.msgs), "the LAUNCHED heartbeat")
    finally:
        wire.close()
    msgs = wire.msgs
    start = next(i for i, m in enumerate(msgs) if m.get_type() == "HEARTBEAT" and m.custom_mode == 3)
    end = next(i for i, m in enumerate(msgs) if m.get_type() == "HEARTBEAT" and m.custom_mode == 5)
    n = sum(m.get_type() == "VFR_HUD" for m in msgs[start:end])
    duration = samples[-1].t  # node-clock seconds from release to settling
    assert abs(n - (duration * rate + 2)) <= 1.5, f"{n} VFR_HUD over {duration:.3f} s at {rate} Hz"


def test_statustext_chunks_up_to_200_chars_and_terminates_a_full_last_chunk(rig):
    """msg_docs STATUSTEXT: <= 50 chars in one, else chunked (id != 0, chunk_seq 0, 1, ...) up to 200 chars.

    MAVLink's chunking: a text ending exactly at a chunk's end is followed by an empty chunk
    (the receiver's terminator), unless it already fills all chunks.
    """
    _, twin, _ = rig
    wire = Wire()
    cases = {"a" * 50: [50], "b" * 100: [50, 50, 0], "c" * 120: [50, 50, 20], "d" * 300: [50, 50, 50, 50]}
    try:
        link = _udpout_to(wire, twin)
        for text in cases:
            link.statustext(mav2.MAV_SEVERITY_INFO, text)
        drain_wire(wire, lambda: len(wire.of("STATUSTEXT")) >= sum(len(v) for v in cases.values()), "every chunk")
    finally:
        wire.close()
    got = wire.of("STATUSTEXT")
    for text, lengths in cases.items():
        mine, got = got[: len(lengths)], got[len(lengths) :]
        assert [len(m.text) for m in mine] == lengths, text[:1]
        assert "".join(m.text for m in mine) == text[:200]
        if len(lengths) == 1:
            assert mine[0].id == 0 and mine[0].chunk_seq == 0
        else:
            assert len({m.id for m in mine}) == 1 and mine[0].id != 0 and [m.chunk_seq for m in mine] == list(range(len(lengths)))


def test_vfr_hud_alt_and_climb_on_inclined_guides(rig):
    """msg_docs VFR_HUD: alt = s sin(elevation) (after separation extrapolated at the launch speed along
    the guides), climb = speed sin(elevation). Guides at 15 deg, so neither is 0."""
    _, twin, _ = rig
    base = CatapultParams()
    twin.params = dataclasses.replace(base, launcher=dataclasses.replace(base.launcher, elevation_deg=15.0))
    sin_phi = math.sin(math.radians(15.0))
    wire = Wire()
    try:
        link = _udpout_to(wire, twin)
        poll = link.poll
        link.poll = lambda stamp: (poll(stamp), wire.drain())
        assert twin.request("arm", "mavlink").accepted and twin.request("release", "mavlink").accepted
        samples = twin.fly()
        drain_wire(wire, lambda: any(m.get_type() == "HEARTBEAT" and m.custom_mode == 5 for m in wire.msgs), "the LAUNCHED heartbeat")
    finally:
        wire.close()
    huds = _after_launching(wire.msgs, "VFR_HUD")
    by_speed = {float(np.float32(s.d.v)): s for s in samples if s.attached}
    attached = [h for h in huds[1:] if h.groundspeed != np.float32(twin.launch_speed)]
    assert len(attached) > 5
    for h in attached:
        s = by_speed[h.groundspeed]
        assert h.alt == pytest.approx(s.d.s * sin_phi, rel=1e-6) and h.climb == pytest.approx(s.d.v * sin_phi, rel=1e-6)
    stepper = LaunchStepper(twin.params)
    while stepper.separation is None:
        stepper.step()
    sep = stepper.separation
    flown = [h for h in huds if h.groundspeed == np.float32(sep.v)]
    top = (sep.s + sep.v * (samples[-1].t - sep.t)) * sin_phi  # at settling, the last HUD of the launch
    assert flown and all(h.climb == pytest.approx(sep.v * sin_phi, rel=1e-6) for h in flown)
    alts = [h.alt for h in flown]
    # alt is the height above the site from the aircraft's WGS-84 altitude (twin/site.py): over the
    # ~110 m downrange flown here the Earth's curvature drops the local plane by d^2 / 2R, ~1e-3 m
    assert alts == sorted(alts) and alts[0] >= np.float32(sep.s * sin_phi) * (1 - 1e-6) and alts[-1] == pytest.approx(top, abs=2e-3)
