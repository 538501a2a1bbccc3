"""The MAVLink link plug-in against a real pymavlink ground station in another process.

The link is driven directly, as the node drives it: a fake context (a clock we can move
ahead, ``request`` answered by a small stand-in state machine that calls the hooks the
way the node does), and a real ``LaunchStepper`` run producing the samples and the
separation, so every value on the wire is physical. The ground station is
``test/mavlink_gcs.py`` (pymavlink ``mavutil``, spawned process) on a free loopback port.
Expected values are computed here from the stepper and the MAVLink spec, not read back
from the link.
"""

from __future__ import annotations

import hashlib
import io
import math
import random
import socket
import time

import numpy as np
import pytest
from conftest import free_tcp_port, free_udp_port
from mavlink_gcs import GCS_COMPONENT, GCS_SYSTEM, Gcs
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.mavlink import link as mavlink_link
from catapult_twin.model import CatapultParams, LaunchStepper, simulate
from catapult_twin.model.constants import GRAVITY
from catapult_twin.plugin_api import observers
from catapult_twin.plugin_api.events import CommandResult
from catapult_twin.plugin_api.observers import ObserverContext

SYS, COMP = 1, 1
DEADLINE_S = 10.0


class FakeClock:
    """Node clock: wall time, plus jumps forward when a launch is simulated faster than real time."""

    def __init__(self):
        self._base = time.time_ns()
        self._start = time.perf_counter_ns()
        self._skip = 0
        self._last = 0

    def now(self) -> int:
        t = self._base + (time.perf_counter_ns() - self._start) + self._skip
        self._last = max(self._last, t)
        return self._last

    def jump_to(self, stamp_ns: int) -> None:
        gap = stamp_ns - self.now()
        if gap > 0:
            self._skip += gap


class Logger:
    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def info(self, text):
        self.lines.append(("info", text))

    def warn(self, text):
        self.lines.append(("warn", text))

    def error(self, text):
        self.lines.append(("error", text))


class FakeTwin:
    """A stand-in for the node's state machine: SAFE -arm-> CHARGING -> ARMED -release-> LAUNCHING ..."""

    def __init__(self, clock: FakeClock, params: CatapultParams | None = None):
        self.clock = clock
        self.params = params or CatapultParams()
        self.state = "SAFE"
        self.link = None
        self.calls: list[tuple[str, str]] = []
        self.busy = False  # refuse arm "for now" (retry_later)
        self.launches = 0
        self.launch_speed: float | None = None
        self.separation_stamp: int | None = None
        self.peak_g: float | None = None

    def context(self, node_name: str = "catapult") -> ObserverContext:
        self.boot_ns = self.clock.now()
        return ObserverContext(node_name, "/", self.boot_ns, self.clock.now, self.request, Logger())

    def _to(self, state: str, reason: str = "") -> None:
        prev, self.state = self.state, state
        self.link.on_state(state, prev, reason, self.clock.now())

    def request(self, command: str, source: str) -> CommandResult:
        self.calls.append((command, source))
        if command == "arm":
            if self.busy:
                result = CommandResult(False, "compressor busy, try again", retry_later=True)
            elif self.state != "SAFE":
                result = CommandResult(False, f"arm refused in {self.state}: arm is accepted only in SAFE")
            else:
                result = CommandResult(True, "charging")
        elif command == "release":
            ok = self.state == "ARMED"
            result = CommandResult(ok, "released" if ok else f"release refused in {self.state}: release is accepted only in ARMED")
        elif command == "abort":
            ok = self.state in ("CHARGING", "ARMED")
            result = CommandResult(ok, "vented" if ok else f"abort refused in {self.state}: abort is accepted only in CHARGING or ARMED")
        else:
            result = CommandResult(False, f"unknown command {command}")
        self.link.on_command(command, source, result, self.clock.now())
        if result.accepted:
            if command == "arm":
                self.launches += 1
                self._to("CHARGING")
                prediction = simulate(self.params, series=False).result
                self.link.on_arm(self.params, prediction, self.launches, self.clock.now())
                self._to("ARMED")
            elif command == "release":
                self._to("LAUNCHING")
                self.link.on_release(self.clock.now())
            elif command == "abort":
                self._to("SAFE", "aborted")
                self.link.on_launch_end("aborted", None, self.clock.now())
        return result

    def fly(self, poll_every_s: float = 0.01) -> list:
        """The launch after release: a real LaunchStepper, hooks as the node calls them; returns the samples."""
        assert self.state == "LAUNCHING"
        stepper = LaunchStepper(self.params)
        release_ns = self.clock.now()
        samples, attached_a = [], []
        next_poll = 0.0
        while not stepper.settled and stepper.t < self.params.solver.t_max:
            sample = stepper.step()
            samples.append(sample)
            stamp = release_ns + round(sample.t * 1e9)
            if sample.attached:
                attached_a.append(sample.d.a)
            self.link.on_sample(sample, stamp)
            if stepper.separation is not None and self.launch_speed is None:
                sep = stepper.separation
                self.launch_speed = sep.v
                self.separation_stamp = release_ns + round(sep.t * 1e9)
                self.peak_g = max(attached_a) / GRAVITY
                self.link.on_separation(sep, self.peak_g, self.separation_stamp)
                self._to_at("BRAKING", stamp)
            if sample.t >= next_poll:
                self.clock.jump_to(stamp)
                self.link.poll(stamp)
                next_poll += poll_every_s
        self.clock.jump_to(release_ns + round(stepper.t * 1e9))
        self.link.on_settled(stepper.result(), self.clock.now())
        self._to("LAUNCHED")
        self.link.on_launch_end("settled", stepper.result(), self.clock.now())
        self.release_ns = release_ns
        return samples

    def _to_at(self, state: str, stamp: int) -> None:
        prev, self.state = self.state, state
        self.link.on_state(state, prev, "", stamp)


def make_link(twin: FakeTwin, url: str, **values):
    vals = {"mavlink.url": url, **values}
    link = mavlink_link.create(vals, twin.context())
    twin.link = link
    return link


def pump(link, clock: FakeClock, gcs: Gcs | None, until, what: str, timeout: float = DEADLINE_S) -> None:
    """Poll the link (~200 Hz) and drain the GCS until ``until()`` holds, or fail naming ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        link.poll(clock.now())
        if gcs is not None:
            gcs.drain()
        if until():
            return
        if time.monotonic() > deadline:
            diag = link.diagnostics()[0]
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; link: {diag.message} {diag.values}")
        time.sleep(0.005)


def acks(gcs: Gcs, command: int) -> list[int]:
    return [r["result"] for r in gcs.of("COMMAND_ACK") if r["command"] == command]


def texts(gcs: Gcs) -> list[tuple[int, str]]:
    return [(r["severity"], r["text"]) for r in gcs.of("STATUSTEXT")]


@pytest.fixture
def rig():
    """(clock, twin, started GCS processes list) with cleanup."""
    clock = FakeClock()
    twin = FakeTwin(clock)
    started: list[Gcs] = []
    yield clock, twin, started
    if twin.link is not None:
        twin.link.close()
    for g in started:
        g.stop()


def start_gcs(started: list, url: str, **kw) -> Gcs:
    g = Gcs(url, **kw)
    started.append(g)
    return g


# --- plug-in contract -----------------------------------------------------------------------
def test_plugin_is_registered_with_its_parameters():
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
    clock = FakeClock()
    twin = FakeTwin(clock)
    with pytest.raises(ValueError, match=None) as err:
        mavlink_link.create({"mavlink.url": f"udpout:127.0.0.1:{free_udp_port()}", **values}, twin.context())
    assert fragment in str(err.value)


def test_disabled_opens_nothing():
    twin = FakeTwin(FakeClock())
    link = mavlink_link.create({"mavlink.enabled": False}, twin.context())
    assert not isinstance(link, mavlink_link.MavlinkLink)
    assert "disabled" in link.diagnostics()[0].message


# --- telemetry --------------------------------------------------------------------------------
def test_heartbeat_rate_and_content(rig):
    clock, twin, started = rig
    port = free_udp_port()
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    gcs.wait_ready()
    link = make_link(twin, f"udpout:127.0.0.1:{port}")
    pump(link, clock, gcs, lambda: len(gcs.of("HEARTBEAT")) >= 4, "4 heartbeats")
    hb = gcs.of("HEARTBEAT")
    intervals = np.diff([r["_t_ns"] for r in hb]) * 1e-9
    assert np.all(np.abs(intervals - 1.0) < 0.15), f"heartbeat intervals {intervals} s, want 1 s"
    h = hb[-1]
    assert h["_src"] == (SYS, COMP)
    assert h["type"] == "HEARTBEAT" and h["autopilot"] == mav2.MAV_AUTOPILOT_GENERIC
    assert h["mavlink_version"] == 3
    assert h["base_mode"] & mav2.MAV_MODE_FLAG_SAFETY_ARMED == 0
    assert h["system_status"] == mav2.MAV_STATE_STANDBY
    # The MAV_TYPE field is shadowed by the record's "type" key in to_dict(): check it through the dialect.
    ess = gcs.of("EXTENDED_SYS_STATE")
    assert len(ess) >= 3 and all(r["landed_state"] == mav2.MAV_LANDED_STATE_ON_GROUND for r in ess)
    diag = link.diagnostics()[0]
    assert diag.values["signing"] == "off" and int(diag.values["sent"]) >= 8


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
    port = free_udp_port()
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    gcs.wait_ready()
    link = make_link(twin, f"udpout:127.0.0.1:{port}")
    pump(link, clock, gcs, lambda: gcs.of("HEARTBEAT"), "first heartbeat")

    gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    pump(link, clock, gcs, lambda: acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM), "ARM ack")
    assert acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM) == [mav2.MAV_RESULT_ACCEPTED]
    assert twin.calls == [("arm", "mavlink")] and twin.state == "ARMED"
    pump(link, clock, gcs, lambda: any(r["base_mode"] & mav2.MAV_MODE_FLAG_SAFETY_ARMED for r in gcs.of("HEARTBEAT")), "armed heartbeat")

    gcs.command_long(SYS, COMP, mav2.MAV_CMD_NAV_TAKEOFF)
    pump(link, clock, gcs, lambda: acks(gcs, mav2.MAV_CMD_NAV_TAKEOFF), "TAKEOFF ack")
    assert acks(gcs, mav2.MAV_CMD_NAV_TAKEOFF) == [mav2.MAV_RESULT_ACCEPTED]
    samples = twin.fly()
    pump(link, clock, gcs, lambda: gcs.of("NAMED_VALUE_FLOAT") and len(gcs.of("HEARTBEAT")) >= 3, "LAUNCH_SPD")

    # The takeoff-speed event: once, float32 of the launch speed, stamped at separation.
    nvf = gcs.of("NAMED_VALUE_FLOAT")
    assert len(nvf) == 1 and nvf[0]["name"] == "LAUNCH_SPD"
    assert np.float32(nvf[0]["value"]) == np.float32(twin.launch_speed)
    assert nvf[0]["time_boot_ms"] == (twin.separation_stamp - twin.boot_ns) // 1_000_000
    assert 10.0 < twin.launch_speed < 30.0  # a physical launch: the values on the wire come from the model
    want = f"Launch: takeoff at {twin.launch_speed:.2f} m/s, peak {twin.peak_g:.1f} g"
    assert (mav2.MAV_SEVERITY_NOTICE, want) in texts(gcs) and len(want) <= 50

    # Landed state: ON_GROUND, then TAKEOFF, then IN_AIR, in that order and never back.
    seq = [r["landed_state"] for r in gcs.of("EXTENDED_SYS_STATE")]
    changes = [s for i, s in enumerate(seq) if i == 0 or s != seq[i - 1]]
    assert changes == [mav2.MAV_LANDED_STATE_ON_GROUND, mav2.MAV_LANDED_STATE_TAKEOFF, mav2.MAV_LANDED_STATE_IN_AIR]

    # System status: STANDBY before release, ACTIVE after; armed flag from ARMED on.
    statuses = [r["system_status"] for r in gcs.of("HEARTBEAT")]
    assert statuses[0] == mav2.MAV_STATE_STANDBY and statuses[-1] == mav2.MAV_STATE_ACTIVE
    assert gcs.of("HEARTBEAT")[-1]["base_mode"] & mav2.MAV_MODE_FLAG_SAFETY_ARMED

    # VFR_HUD from release to settling at >= 20 Hz of the node clock, speeds = the trolley's while attached.
    settle_ns = twin.release_ns + round(samples[-1].t * 1e9)
    huds = [r for r in gcs.of("VFR_HUD") if r["groundspeed"] > 0.0 or r["throttle"] > 0]
    assert len(huds) >= 20.0 * (settle_ns - twin.release_ns) * 1e-9 - 1
    speeds = {round(float(np.float32(s.d.v)), 4) for s in samples if s.attached}
    attached = [r for r in huds if r["groundspeed"] < twin.launch_speed - 1e-3]
    assert attached and all(round(r["groundspeed"], 4) in speeds and r["airspeed"] == r["groundspeed"] for r in attached)
    # Throttle = 100 T(v) / T0 with spec §6's propeller: T(v) = T0 max(0, 1 - v / (J0 f D)).
    p = twin.params
    for r in attached:
        want_thr = 100.0 * max(0.0, 1.0 - r["groundspeed"] / p.zero_thrust_speed)
        assert abs(r["throttle"] - want_thr) <= 0.51 + 1e-3
    assert attached[0]["throttle"] >= 90  # full static thrust at release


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


def test_fault_and_long_reason_statustext(rig):
    clock, twin, started = rig
    port = free_udp_port()
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    gcs.wait_ready()
    link = make_link(twin, f"udpout:127.0.0.1:{port}")
    reason = "receiver overpressure: 3.21 MPa gauge above the rated 3.00 MPa; vented to SAFE, check the regulator"
    link.on_fault("overpressure", reason, clock.now())
    want = f"Fault overpressure: {reason}"
    n_chunks = math.ceil(len(want) / 50)
    pump(link, clock, gcs, lambda: len(gcs.of("STATUSTEXT")) >= n_chunks, "fault STATUSTEXT chunks")
    chunks = gcs.of("STATUSTEXT")
    assert all(c["severity"] <= mav2.MAV_SEVERITY_WARNING for c in chunks)
    assert len({c["id"] for c in chunks}) == 1 and chunks[0]["id"] != 0
    assert [c["chunk_seq"] for c in chunks] == list(range(n_chunks))
    assert "".join(c["text"] for c in chunks) == want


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
        _frame(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0))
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


# --- signing -----------------------------------------------------------------------------------
def _frame(msg, key: bytes | None = None, timestamp: int | None = None, src=(GCS_SYSTEM, GCS_COMPONENT)) -> bytes:
    """Pack a message here (not through the link) as a GCS would, signed with ``key`` if given."""
    m = mav2.MAVLink(io.BytesIO(), srcSystem=src[0], srcComponent=src[1])
    if key is not None:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.timestamp = timestamp if timestamp is not None else mavlink_link.signing_timestamp_now()
    return bytes(msg.pack(m))


def test_signing_both_ways(rig, tmp_path):
    clock, twin, started = rig
    keyfile = tmp_path / "mavlink.key"
    keyfile.write_text("catapult twin test passphrase\n")
    key = hashlib.sha256(b"catapult twin test passphrase").digest()  # MAVProxy's passphrase -> key
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}", **{"mavlink.signing_key_file": str(keyfile)})
    gcs = start_gcs(started, f"udpout:127.0.0.1:{port}", key=key)  # rejects unsigned input itself
    gcs.wait_ready()
    pump(link, clock, gcs, lambda: len(gcs.of("HEARTBEAT")) >= 2, "signed heartbeats at the keyed GCS")
    assert all(r["_signed"] for r in gcs.records)
    diag = link.diagnostics()[0]
    assert diag.values["signing"] == "on"
    assert "passphrase" not in str(diag) and key.hex() not in str(diag)  # the secret never shows

    # A good signed command is taken.
    gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    pump(link, clock, gcs, lambda: acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM), "signed ARM ack")
    assert acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM) == [mav2.MAV_RESULT_ACCEPTED] and twin.calls == [("arm", "mavlink")]

    # Unsigned and wrongly signed commands are dropped and counted. The forged one carries a
    # far-future timestamp from the real GCS's ids: it must not lock the real GCS out.
    abort = mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 0, 0, 0, 0, 0, 0)
    wrong = hashlib.sha256(b"not the passphrase").digest()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.sendto(_frame(abort), ("127.0.0.1", port))
        tx.sendto(_frame(abort, wrong, timestamp=mavlink_link.signing_timestamp_now() + 10**12), ("127.0.0.1", port))
        pump(
            link,
            clock,
            gcs,
            lambda: link.diagnostics()[0].values["signing_rejected_bad_signature"] == "1"
            and link.diagnostics()[0].values["signing_rejected_unsigned"] == "1",
            "rejection counters",
        )
    finally:
        tx.close()
    assert twin.calls == [("arm", "mavlink")] and twin.state == "ARMED"
    assert link.diagnostics()[0].level >= 1
    gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
    pump(link, clock, gcs, lambda: len(acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM)) == 2, "signed abort ack after the forgery")
    assert acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM)[-1] == mav2.MAV_RESULT_ACCEPTED and twin.state == "SAFE"


def test_replayed_signed_frame_is_rejected(rig, tmp_path):
    clock, twin, _ = rig
    keyfile = tmp_path / "k"
    keyfile.write_text("replay")
    key = hashlib.sha256(b"replay").digest()
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}", **{"mavlink.signing_key_file": str(keyfile)})
    frame = _frame(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0), key)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.sendto(frame, ("127.0.0.1", port))
        pump(link, clock, None, lambda: twin.calls, "first (genuine) frame")
        tx.sendto(frame, ("127.0.0.1", port))
        pump(link, clock, None, lambda: link.diagnostics()[0].values["signing_rejected_bad_signature"] == "1", "replay rejected")
    finally:
        tx.close()
    assert twin.calls == [("arm", "mavlink")]


# --- robustness ------------------------------------------------------------------------------
def _fuzz_datagrams(seed: int, n: int) -> list[bytes]:
    """Random bytes, truncated and bit-flipped real frames, MAVLink 1 frames, bogus lengths."""
    rng = random.Random(seed)
    m = mav2.MAVLink(io.BytesIO(), srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
    templates = [
        bytes(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0).pack(m)),
        bytes(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0).pack(m)),
        bytes(mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_GCS, 8, 0, 0, 0, 3).pack(m)),
        bytes(mav2.MAVLink_statustext_message(6, b"x" * 50, 0, 0).pack(m)),
    ]
    out = []
    for _ in range(n):
        kind = rng.randrange(6)
        if kind == 0:
            out.append(rng.randbytes(rng.randrange(1, 300)))
        elif kind == 1:  # truncated real frame
            f = rng.choice(templates)
            out.append(f[: rng.randrange(1, len(f))])
        elif kind == 2:  # one byte flipped (CRC must catch it)
            f = bytearray(rng.choice(templates))
            i = rng.randrange(len(f))
            f[i] ^= 1 << rng.randrange(8)
            out.append(bytes(f))
        elif kind == 3:  # a start marker with a bogus length, then junk
            out.append(bytes([0xFD, rng.randrange(256), rng.randrange(256)]) + rng.randbytes(rng.randrange(0, 40)))
        elif kind == 4:  # MAVLink 1 marker and junk
            out.append(bytes([0xFE]) + rng.randbytes(rng.randrange(0, 300)))
        else:  # garbage glued in front of a truncated frame
            f = rng.choice(templates)
            out.append(rng.randbytes(rng.randrange(1, 20)) + f[: rng.randrange(1, len(f))])
    return out


def test_fuzz_and_flood_then_link_still_works(rig):
    clock, twin, started = rig
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    worst = 0.0
    try:
        for batch in range(20):
            for d in _fuzz_datagrams(seed=batch, n=100):
                tx.sendto(d, ("127.0.0.1", port))
            t0 = time.perf_counter()
            link.poll(clock.now())
            worst = max(worst, time.perf_counter() - t0)
        # A flood: far more datagrams than one poll may read.
        junk = random.Random(99).randbytes(200)
        for _ in range(20000):
            try:
                tx.sendto(junk, ("127.0.0.1", port))
            except BlockingIOError:
                break
        for _ in range(5):
            t0 = time.perf_counter()
            link.poll(clock.now())
            worst = max(worst, time.perf_counter() - t0)
    finally:
        tx.close()
    diag = link.diagnostics()[0].values
    assert int(diag["bad_data"]) > 100 and int(diag["read_budget_exhausted"]) >= 1
    assert diag["hook_errors"] == "0"
    assert worst < 0.5, f"a poll() under a flood took {worst * 1e3:.0f} ms"  # budget 2 ms; generous for a loaded 2-core box
    assert all(call[1] == "mavlink" for call in twin.calls)
    twin.calls.clear()
    twin.state = "SAFE"
    # Drain what is left of the flood, then a real GCS launches as if nothing happened.
    pump(link, clock, None, lambda: link._transport.read() is None, "flood drained")
    gcs = start_gcs(started, f"udpout:127.0.0.1:{port}")
    gcs.wait_ready()
    pump(link, clock, gcs, lambda: gcs.of("HEARTBEAT"), "heartbeat after the fuzz")
    gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    pump(link, clock, gcs, lambda: acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM), "ARM ack after the fuzz")
    gcs.command_long(SYS, COMP, mav2.MAV_CMD_NAV_TAKEOFF)
    pump(link, clock, gcs, lambda: acks(gcs, mav2.MAV_CMD_NAV_TAKEOFF), "TAKEOFF ack after the fuzz")
    twin.fly()
    pump(link, clock, gcs, lambda: gcs.of("NAMED_VALUE_FLOAT"), "LAUNCH_SPD after the fuzz")
    assert np.float32(gcs.of("NAMED_VALUE_FLOAT")[0]["value"]) == np.float32(twin.launch_speed)


def test_udpout_to_nobody_then_gcs_appears(rig):
    clock, twin, started = rig
    port = free_udp_port()
    link = make_link(twin, f"udpout:127.0.0.1:{port}")
    deadline = time.monotonic() + 0.3
    while time.monotonic() < deadline:  # sending into a closed port: ICMP unreachable, nothing breaks
        link.poll(clock.now())
        link.on_fault("test", "nobody listens", clock.now())
        time.sleep(0.01)
    assert link.diagnostics()[0].values["hook_errors"] == "0"
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    gcs.wait_ready()
    pump(link, clock, gcs, lambda: gcs.of("HEARTBEAT"), "heartbeat once the GCS listens")


def test_tcp_refused_then_listener_appears_and_goes_away(rig):
    clock, twin, started = rig
    port = free_tcp_port()
    link = make_link(twin, f"tcp:127.0.0.1:{port}")
    pump(link, clock, None, lambda: int(link.diagnostics()[0].values["open_failures"]) >= 3, "three refused connects")
    diag = link.diagnostics()[0]
    assert diag.level == 2 and "refused" in diag.message.lower() and diag.values["link_up"] == "false"
    link.on_separation(LaunchStepper(twin.params).separation or _sep(), 5.0, clock.now())  # sending while down: dropped, no error
    assert int(link.diagnostics()[0].values["dropped_link_down"]) >= 1

    gcs = start_gcs(started, f"tcpin:127.0.0.1:{port}")
    gcs.wait_ready()
    pump(link, clock, gcs, lambda: gcs.of("HEARTBEAT"), "heartbeat over TCP once the listener is up", timeout=15.0)
    assert link.diagnostics()[0].level == 0 and link.diagnostics()[0].values["link_up"] == "true"
    gcs.command_long(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    pump(link, clock, gcs, lambda: acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM), "ARM ack over TCP")

    gcs.stop()
    pump(link, clock, None, lambda: link.diagnostics()[0].values["link_up"] == "false", "link down after the GCS left")
    gcs2 = start_gcs(started, f"tcpin:127.0.0.1:{port}")
    gcs2.wait_ready()
    pump(link, clock, gcs2, lambda: gcs2.of("HEARTBEAT"), "heartbeat after reconnect", timeout=15.0)
    assert int(link.diagnostics()[0].values["opens"]) >= 2


def test_tcpin_serves_a_gcs_and_a_second_one_after_it(rig):
    clock, twin, started = rig
    port = free_tcp_port()
    link = make_link(twin, f"tcpin:127.0.0.1:{port}")
    for i in range(2):
        gcs = start_gcs(started, f"tcp:127.0.0.1:{port}")
        gcs.wait_ready()
        pump(link, clock, gcs, lambda g=gcs: g.of("HEARTBEAT"), f"heartbeat to TCP client {i}")
        gcs.command_long(SYS, COMP, mav2.MAV_CMD_NAV_TAKEOFF)
        pump(link, clock, gcs, lambda g=gcs: acks(g, mav2.MAV_CMD_NAV_TAKEOFF), f"ack to TCP client {i}")
        gcs.stop()


def _sep():
    from catapult_twin.model import Separation

    return Separation(t=0.4, s=3.0, v=17.5, p=5e5)


def test_missing_serial_device_is_retried_not_fatal(rig):
    clock, twin, _ = rig
    link = make_link(twin, "/dev/catapult_twin_no_such_tty,57600")
    pump(link, clock, None, lambda: int(link.diagnostics()[0].values["open_failures"]) >= 2, "two failed opens")
    diag = link.diagnostics()[0]
    assert diag.level == 2 and diag.values["link_up"] == "false" and diag.values["hook_errors"] == "0"
    link.on_fault("test", "while the radio is missing", clock.now())  # sending while down: dropped, counted
    assert int(link.diagnostics()[0].values["dropped_link_down"]) >= 1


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
