"""The MAVLink link's peers, signing, health and robustness (msg_docs/mavlink.md: "Signing", "Link health").

Driven as test_mavlink_link.py drives it (test/mavlink_rig.py). Where the behaviour is about
wall time (reconnect backoff, peer silence, the signing-rejection window) the link's clock
is a ``MonoClock`` moved by hand, so nothing depends on how fast the host runs.
"""

from __future__ import annotations

import hashlib
import random
import socket
import threading
import time

import mavlink_rig
import numpy as np
from conftest import free_tcp_port, free_udp_port
from mavlink_gcs import GCS_COMPONENT, GCS_SYSTEM
from mavlink_rig import (
    COMP,
    DEADLINE_S,
    SYS,
    MonoClock,
    NodeSteps,
    Wire,
    a_separation,
    acks,
    frame,
    fuzz_datagrams,
    link_with_clock,
    make_link,
    pump,
    start_gcs,
    wait_wire,
)
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.mavlink.signing import signing_timestamp_now
from catapult_twin.model import LaunchStepper

rig = mavlink_rig.rig  # the fixture: (clock, twin, started ground stations)


# --- signing -----------------------------------------------------------------------------------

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
        tx.sendto(frame(abort), ("127.0.0.1", port))
        tx.sendto(frame(abort, wrong, timestamp=signing_timestamp_now() + 10**12), ("127.0.0.1", port))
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
    signed = frame(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0), key)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.sendto(signed, ("127.0.0.1", port))
        pump(link, clock, None, lambda: twin.calls, "first (genuine) frame")
        tx.sendto(signed, ("127.0.0.1", port))
        pump(link, clock, None, lambda: link.diagnostics()[0].values["signing_rejected_bad_signature"] == "1", "replay rejected")
    finally:
        tx.close()
    assert twin.calls == [("arm", "mavlink")]


# --- robustness ------------------------------------------------------------------------------
class StallProbe:
    """The host's own longest stall while it runs (s): a thread sleeping 1 ms, its largest overshoot.

    A freeze of the VM (up to 150 ms here, both vCPUs) delays this thread as much as the link.
    """

    def __init__(self):
        self.worst = 0.0
        self._running = True
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while self._running:
            t = time.perf_counter()
            time.sleep(0.001)
            self.worst = max(self.worst, time.perf_counter() - t - 0.001)

    def stop(self) -> float:
        self._running = False
        self._thread.join(timeout=2.0)
        return self.worst


def test_fuzz_and_flood_then_link_still_works(rig):
    """msg_docs "Link health": bad input never takes the node down; a poll() reads at most 256 chunks
    or 2 ms; every datagram is parsed on its own; then a real ground station launches as if nothing happened."""
    clock, twin, started = rig
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}")
    transport, reads = link._transport, [0]
    real_read = transport.read

    def counted_read():  # the chunks each poll() takes from the socket
        reads[0] += 1
        return real_read()

    transport.read = counted_read
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    worst, per_poll = 0.0, []
    probe = StallProbe()

    def timed_poll():
        nonlocal worst
        reads[0] = 0
        t0 = time.perf_counter()
        link.poll(clock.now())
        worst = max(worst, time.perf_counter() - t0)
        per_poll.append(reads[0])

    try:
        for batch in range(20):
            for d in fuzz_datagrams(seed=batch, n=100):
                tx.sendto(d, ("127.0.0.1", port))
            timed_poll()
        # A flood: far more datagrams than one poll may read.
        junk = random.Random(99).randbytes(200)
        for _ in range(20000):
            try:
                tx.sendto(junk, ("127.0.0.1", port))
            except BlockingIOError:
                break
        for _ in range(5):
            timed_poll()
    finally:
        tx.close()
        host_stall = probe.stop()
    diag = link.diagnostics()[0].values
    assert int(diag["bad_data"]) > 100 and int(diag["read_budget_exhausted"]) >= 1
    assert diag["hook_errors"] == "0"
    assert max(per_poll) <= 256, per_poll  # READ_MAX_CHUNKS, msg_docs: "at most 256 chunks"
    # The 2 ms budget on wall time, with room for a loaded 2-core box, beyond the host's own stall
    # measured meanwhile (a VM freeze stops the link and the probe alike).
    assert worst - host_stall < 0.5, f"a poll() under a flood took {worst * 1e3:.0f} ms (host stall {host_stall * 1e3:.0f} ms)"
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
    link.on_separation(LaunchStepper(twin.params).separation or a_separation(), 5.0, clock.now())  # sending while down: dropped, no error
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


def test_missing_serial_device_is_retried_not_fatal(rig):
    clock, twin, _ = rig
    link = make_link(twin, "/dev/catapult_twin_no_such_tty,57600")
    pump(link, clock, None, lambda: int(link.diagnostics()[0].values["open_failures"]) >= 2, "two failed opens")
    diag = link.diagnostics()[0]
    assert diag.level == 2 and diag.values["link_up"] == "false" and diag.values["hook_errors"] == "0"
    link.on_fault("test", "while the radio is missing", clock.now())  # sending while down: dropped, counted
    assert int(link.diagnostics()[0].values["dropped_link_down"]) >= 1




# --- issue 14 #9: in udpin mode only a sender of a valid frame is a peer --------------------------
#: msg_docs/mavlink.md "Peers in udpin mode": silence after which a peer is dropped, s, and the cap.
DOC_PEER_TIMEOUT_S = 10.0
DOC_PEER_MAX = 8


def _gcs_heartbeat(key: bytes | None = None, timestamp: int | None = None, src=(GCS_SYSTEM, GCS_COMPONENT)) -> bytes:
    return frame(mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3), key, timestamp, src)


def _udpin(twin, mono: MonoClock, key_file: str = ""):
    port = free_udp_port()
    return link_with_clock(twin, f"udpin:127.0.0.1:{port}", mono, key_file), port


def _values(link) -> dict[str, str]:
    return link.diagnostics()[0].values


def test_udpin_junk_or_a_corrupted_frame_makes_no_peer(rig):
    """Junk satisfied the "a GCS has sent to us" health check and received all telemetry (issue 14 #9)."""
    _, twin, _ = rig
    mono = MonoClock()
    link, port = _udpin(twin, mono)
    steps = NodeSteps(twin.boot_ns, 1.0)  # a heartbeat at every poll
    junk, good = Wire(), Wire()
    try:
        hb = _gcs_heartbeat()
        corrupted = bytearray(hb)
        corrupted[12] ^= 0x01  # a payload bit: the CRC catches it
        for data in (random.Random(3).randbytes(120), hb[:-4], bytes(corrupted)):
            junk.send(data, port)
        wait_wire(link, steps, [junk], lambda: int(_values(link)["bad_data"]) >= 3, "the junk read and counted")
        diag = link.diagnostics()[0]
        assert diag.level == 1 and "waiting for a ground station" in diag.message, diag.message
        assert diag.values["link_up"] == "false" and diag.values["peers"] == "0"
        good.send(hb, port)
        wait_wire(link, steps, [junk, good], lambda: len(good.of("HEARTBEAT")) >= 3, "heartbeats at the sender of a valid frame")
        junk.drain()
        assert junk.msgs == [], f"the junk sender received {[m.get_type() for m in junk.msgs]}"
        diag = link.diagnostics()[0]
        assert diag.level == 0 and diag.values["link_up"] == "true" and diag.values["peers"] == "1"
    finally:
        junk.close()
        good.close()


def test_udpin_with_signing_only_the_correctly_signed_sender_is_a_peer(rig, tmp_path):
    """The rejected unsigned ground station received the ACKs meant for the signed one (issue 14 #9)."""
    _, twin, _ = rig
    keyfile = tmp_path / "key"
    keyfile.write_text("peers\n")
    key, wrong = hashlib.sha256(b"peers").digest(), hashlib.sha256(b"not it").digest()
    mono = MonoClock()
    link, port = _udpin(twin, mono, str(keyfile))
    steps = NodeSteps(twin.boot_ns, 1.0)
    arm = mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0)
    unsigned, forger, signed = Wire(), Wire(), Wire()
    wires = [unsigned, forger, signed]
    try:
        ts = signing_timestamp_now()
        unsigned.send(_gcs_heartbeat(src=(250, 190)), port)
        unsigned.send(frame(arm, src=(250, 190)), port)
        forger.send(_gcs_heartbeat(wrong, ts, src=(251, 190)), port)
        forger.send(frame(arm, wrong, ts + 1, src=(251, 190)), port)
        wait_wire(link, steps, wires, lambda: _values(link)["signing_rejected_unsigned"] == "2", "the unsigned frames rejected")
        wait_wire(link, steps, wires, lambda: _values(link)["signing_rejected_bad_signature"] == "2", "the forged frames rejected")
        assert _values(link)["peers"] == "0" and _values(link)["link_up"] == "false"
        signed.send(_gcs_heartbeat(key, ts), port)
        signed.send(frame(arm, key, ts + 1), port)
        wait_wire(link, steps, wires, lambda: signed.of("COMMAND_ACK") and len(signed.of("HEARTBEAT")) >= 2, "the ACK at the signed GCS")
        for w in wires:
            w.drain()
    finally:
        for w in wires:
            w.close()
    assert [a.result for a in signed.of("COMMAND_ACK")] == [mav2.MAV_RESULT_ACCEPTED] and twin.calls == [("arm", "mavlink")]
    assert unsigned.msgs == [] and forger.msgs == [], (unsigned.msgs, forger.msgs)
    assert _values(link)["peers"] == "1"


def test_udpin_peer_silent_for_10_s_is_dropped(rig):
    """msg_docs: a peer without a valid frame for 10 s is dropped (counted), and comes back with its next frame."""
    _, twin, _ = rig
    mono = MonoClock(1000.0)
    link, port = _udpin(twin, mono)
    steps = NodeSteps(twin.boot_ns, 1.0)
    quiet, witness = Wire(), Wire()  # the witness keeps sending, so "nothing for quiet" is observable
    try:
        quiet.send(_gcs_heartbeat(), port)
        witness.send(_gcs_heartbeat(src=(254, 190)), port)
        wait_wire(link, steps, [quiet, witness], lambda: quiet.of("HEARTBEAT") and witness.of("HEARTBEAT"), "both peers served")
        mono.t = 1000.0 + DOC_PEER_TIMEOUT_S - 0.1
        witness.send(_gcs_heartbeat(src=(254, 190)), port)
        n_quiet = len(quiet.of("HEARTBEAT"))
        wait_wire(link, steps, [quiet], lambda: len(quiet.of("HEARTBEAT")) > n_quiet, "a heartbeat 9.9 s after the peer's frame")
        mono.t = 1000.0 + DOC_PEER_TIMEOUT_S + 0.1
        for w in (quiet, witness):
            w.drain()
            w.msgs.clear()
        wait_wire(link, steps, [quiet, witness], lambda: len(witness.of("HEARTBEAT")) >= 2, "heartbeats at the witness")
        quiet.drain()
        assert quiet.msgs == [], "a peer silent for over 10 s still receives"
        assert _values(link)["peers"] == "1" and _values(link)["peers_timed_out"] == "1"
        quiet.send(_gcs_heartbeat(), port)
        wait_wire(link, steps, [quiet], lambda: quiet.of("HEARTBEAT"), "the peer back with its next frame")
        assert _values(link)["peers"] == "2"
    finally:
        quiet.close()
        witness.close()


def test_udpin_peers_capped_the_longest_silent_replaced(rig):
    """msg_docs: at most 8 peers; a new one replaces the one silent longest (counted peers_evicted)."""
    _, twin, _ = rig
    mono = MonoClock(1000.0)
    link, port = _udpin(twin, mono)
    steps = NodeSteps(twin.boot_ns, 1.0)
    wires = [Wire() for _ in range(DOC_PEER_MAX + 1)]
    try:
        for i, w in enumerate(wires):  # each heard 0.1 s after the one before
            mono.t = 1000.0 + 0.1 * i
            w.send(_gcs_heartbeat(src=(200 + i, 190)), port)
            wait_wire(link, steps, [], lambda i=i: int(_values(link)["received"]) == i + 1, f"the frame of sender {i}")
        assert _values(link)["peers"] == str(DOC_PEER_MAX) and _values(link)["peers_evicted"] == "1"
        for w in wires:
            w.drain()
            w.msgs.clear()
        wait_wire(link, steps, wires, lambda: all(len(w.of("HEARTBEAT")) >= 2 for w in wires[1:]), "heartbeats at the 8 newest")
        wires[0].drain()
        assert wires[0].msgs == [], "the longest silent sender was kept beyond the cap"
    finally:
        for w in wires:
            w.close()


# --- issue 14 #10: signing rejections judged over a recent window ----------------------------
def test_signing_rejection_warns_for_10_s_then_clears(rig, tmp_path):
    """msg_docs "Signing": WARN while a frame was rejected in the last 10 s, then OK with a healthy signed GCS."""
    _, twin, _ = rig
    keyfile = tmp_path / "key"
    keyfile.write_text("window")
    key = hashlib.sha256(b"window").digest()
    mono = MonoClock(1000.0)
    link, port = _udpin(twin, mono, str(keyfile))
    steps = NodeSteps(twin.boot_ns, 0.01)
    gcs, stranger = Wire(), Wire()
    ts = [signing_timestamp_now()]

    def signed_heartbeat():  # the healthy GCS, 1 Hz as ground stations do (here: when the test moves the clock)
        ts[0] += 1
        gcs.send(_gcs_heartbeat(key, ts[0]), port)
        n = int(_values(link)["received"])
        wait_wire(link, steps, [gcs], lambda: int(_values(link)["received"]) > n, "the signed heartbeat")

    try:
        signed_heartbeat()
        assert link.diagnostics()[0].level == 0
        stranger.send(_gcs_heartbeat(), port)  # unsigned: rejected
        wait_wire(link, steps, [], lambda: _values(link)["signing_rejected_unsigned"] == "1", "the rejection")
        levels = {}
        for t in (0.0, 5.0, 9.0, 11.5, 30.0):
            mono.t = 1000.0 + t
            signed_heartbeat()
            diag = link.diagnostics()[0]
            levels[t] = (diag.level, diag.values["signing_rejected_recent"], diag.values["signing_rejected_unsigned"])
            if t < 10.0:
                assert "rejected by signing" in diag.message, diag.message
    finally:
        gcs.close()
        stranger.close()
    assert levels == {0.0: (1, "1", "1"), 5.0: (1, "1", "1"), 9.0: (1, "1", "1"), 11.5: (0, "0", "1"), 30.0: (0, "0", "1")}, levels


# --- issue 15: the reconnect backoff ------------------------------------------------------------
def test_reconnect_backoff_doubles_from_a_quarter_second_to_4_s(rig):
    """msg_docs "Link health": retried after 0.25 s, doubling with each failure up to 4 s (a missing serial device)."""
    _, twin, _ = rig
    mono = MonoClock(1000.0)
    link = link_with_clock(twin, "/dev/catapult_twin_no_such_tty,57600", mono)
    steps = NodeSteps(twin.boot_ns, 0.01)

    def failures() -> int:
        return int(_values(link)["open_failures"])

    assert failures() == 1  # the attempt at start
    for k in range(8):
        delay = min(0.25 * 2**k, 4.0)  # 0.25, 0.5, 1, 2, 4, 4, 4, 4
        failed_at = mono.t
        assert f"retry in {delay:.1f} s" in link.diagnostics()[0].message
        mono.t = failed_at + delay - 0.001
        link.poll(steps())
        assert failures() == k + 1, f"attempt {k + 2} came before {delay} s"
        mono.t = failed_at + delay
        link.poll(steps())
        assert failures() == k + 2, f"attempt {k + 2} not made {delay} s after failure {k + 1}"
    assert link.diagnostics()[0].level == 2 and _values(link)["hook_errors"] == "0"


def test_reconnect_backoff_starts_over_after_a_good_connection(rig):
    """msg_docs "Link health": a connection that comes up resets the delay to 0.25 s."""
    _, twin, _ = rig
    port = free_tcp_port()
    mono = MonoClock(1000.0)
    link = link_with_clock(twin, f"tcp:127.0.0.1:{port}", mono)
    steps = NodeSteps(twin.boot_ns, 0.01)

    def advance_until(cond, what):  # every attempt due at once: the refusals themselves take real time
        def step():
            mono.t += 10.0
            return steps()

        wait_wire(link, step, [], cond, what)

    advance_until(lambda: int(_values(link)["open_failures"]) >= 4, "four refused connects")  # delay now 4 s
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind(("127.0.0.1", port))
    listener.listen(1)
    listener.settimeout(DEADLINE_S)
    try:
        advance_until(lambda: _values(link)["link_up"] == "true", "the link up once the listener is there")
        conn, _ = listener.accept()
        conn.close()  # the ground station goes away: the link fails and retries
        failures = int(_values(link)["open_failures"])
        wait_wire(link, steps, [], lambda: int(_values(link)["open_failures"]) > failures, "the link failure seen")
        failed_at, opens = mono.t, int(_values(link)["opens"])
        mono.t = failed_at + 0.249
        link.poll(steps())
        assert int(_values(link)["opens"]) == opens, "retried before 0.25 s"
        mono.t = failed_at + 0.25
        link.poll(steps())
        assert int(_values(link)["opens"]) == opens + 1, "not retried 0.25 s after a failure that followed a good connection"
    finally:
        listener.close()
