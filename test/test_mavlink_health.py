"""The MAVLink link's peers, signing and status (msg_docs/mavlink.md: "Peers in udpin mode", "Signing", "Link health").

Driven as test_mavlink_link.py drives it (test/mavlink_rig.py), the ground station being the
kit's ``GroundStation`` (catapult_twin/client/gcs.py) or a raw ``Wire``. Where the behaviour is about
wall time (peer silence, the signing-rejection window) the link's clock
is a ``MonoClock`` moved by hand, so nothing depends on how fast the host runs.
"""

from __future__ import annotations

import hashlib
import io
import itertools
import random
import re
import socket
import time
from pathlib import Path

import mavlink_rig
import pytest
from conftest import free_udp_port
from mavlink_rig import (
    COMP,
    SYS,
    FakeClock,
    FakeTwin,
    MonoClock,
    NodeSteps,
    Wire,
    diag_values,
    frame,
    link_with_clock,
    make_link,
    pump,
    wait_wire,
)
from pymavlink.dialects.v10 import common as mav1
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.client.gcs import GCS_COMPONENT, GCS_SYSTEM, GroundStation
from catapult_twin.mavlink import link as mavlink_link
from catapult_twin.mavlink.signing import signing_timestamp_now

DOCS = Path(__file__).resolve().parents[1] / "msg_docs" / "mavlink.md"

rig = mavlink_rig.rig  # the fixture: (clock, twin, started ground stations)


# --- signing -----------------------------------------------------------------------------------
def test_signing_both_ways(rig, tmp_path):
    """msg_docs "Signing": key = SHA-256 of the stripped passphrase; outgoing signed; unsigned and wrongly signed
    input dropped and counted; a forged far-future timestamp does not lock the real ground station out."""
    clock, twin, _started = rig
    keyfile = tmp_path / "mavlink.key"
    keyfile.write_text("catapult twin test passphrase\n")
    key = hashlib.sha256(b"catapult twin test passphrase").digest()  # MAVProxy's passphrase -> key
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}", **{"mavlink.signing_key_file": str(keyfile)})
    # the kit's ground station, keyed: it rejects unsigned input itself; its thread receives, this one polls the link
    with GroundStation(f"udpout:127.0.0.1:{port}", key=key) as gcs:
        pump(link, clock, lambda: len(gcs.heartbeats()) >= 2, "signed heartbeats at the keyed GCS")
        assert all(m.get_signed() for m in gcs.messages())
        diag = link.diagnostics()[0]
        assert diag.values["signing"] == "on"
        assert "passphrase" not in str(diag) and key.hex() not in str(diag)  # the secret never shows

        def arm_disarm(param1: float) -> None:
            gcs.send("command_long", SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, param1, 0, 0, 0, 0, 0, 0)

        def acks() -> list[int]:
            return [m.result for m in gcs.messages("COMMAND_ACK") if m.command == mav2.MAV_CMD_COMPONENT_ARM_DISARM]

        # A good signed command is taken.
        arm_disarm(1.0)
        pump(link, clock, acks, "signed ARM ack")
        assert acks() == [mav2.MAV_RESULT_ACCEPTED] and twin.calls == [("arm", "mavlink")]

        # Unsigned and wrongly signed commands are dropped and counted. The forged one carries a
        # far-future timestamp from the real GCS's ids: it must not lock the real GCS out.
        abort = mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 0, 0, 0, 0, 0, 0)
        wrong = hashlib.sha256(b"not the passphrase").digest()
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            tx.sendto(frame(abort), ("127.0.0.1", port))
            tx.sendto(frame(abort, wrong, timestamp=signing_timestamp_now() + 10**12), ("127.0.0.1", port))
            pump(link, clock, lambda: link.diagnostics()[0].values["signing_rejected_bad_signature"] == "1"
                and link.diagnostics()[0].values["signing_rejected_unsigned"] == "1",
                "rejection counters",
            )
        finally:
            tx.close()
        assert twin.calls == [("arm", "mavlink")] and twin.state == "ARMED"
        assert link.diagnostics()[0].level >= 1
        arm_disarm(0.0)
        pump(link, clock, lambda: len(acks()) == 2, "signed abort ack after the forgery")
        assert acks()[-1] == mav2.MAV_RESULT_ACCEPTED and twin.state == "SAFE"
        assert gcs.signature_rejected == 0, "the link's own frames all carry the right signature"


def test_replayed_signed_frame_is_rejected(rig, tmp_path):
    """msg_docs "Signing": a replayed (not newer) timestamp for its stream is rejected."""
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
        pump(link, clock, lambda: twin.calls, "first (genuine) frame")
        tx.sendto(signed, ("127.0.0.1", port))
        pump(link, clock, lambda: link.diagnostics()[0].values["signing_rejected_bad_signature"] == "1", "replay rejected")
    finally:
        tx.close()
    assert twin.calls == [("arm", "mavlink")]


# --- in udpin mode only a sender of a valid frame is a peer (msg_docs/mavlink.md "Peers in udpin mode") --------------------------
#: msg_docs/mavlink.md "Peers in udpin mode": silence after which a peer is dropped, s, and the cap.
DOC_PEER_TIMEOUT_S = 10.0
DOC_PEER_MAX = 8


def _gcs_heartbeat(key: bytes | None = None, timestamp: int | None = None, src=(GCS_SYSTEM, GCS_COMPONENT)) -> bytes:
    return frame(mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3), key, timestamp, src)


def _udpin(twin, mono: MonoClock, key_file: str = ""):
    port = free_udp_port()
    return link_with_clock(twin, f"udpin:127.0.0.1:{port}", mono, key_file), port


def test_udpin_junk_or_a_corrupted_frame_makes_no_peer(rig):
    """Junk satisfied the "a GCS has sent to us" health check and received all telemetry (a regression test: it once did)."""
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
        wait_wire(link, steps, [junk], lambda: int(diag_values(link)["bad_data"]) >= 3, "the junk read and counted")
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
    """The rejected unsigned ground station received the ACKs meant for the signed one (a regression test: it once did)."""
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
        wait_wire(link, steps, wires, lambda: diag_values(link)["signing_rejected_unsigned"] == "2", "the unsigned frames rejected")
        wait_wire(link, steps, wires, lambda: diag_values(link)["signing_rejected_bad_signature"] == "2", "the forged frames rejected")
        assert diag_values(link)["peers"] == "0" and diag_values(link)["link_up"] == "false"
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
    assert diag_values(link)["peers"] == "1"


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
        assert diag_values(link)["peers"] == "1" and diag_values(link)["peers_timed_out"] == "1"
        quiet.send(_gcs_heartbeat(), port)
        wait_wire(link, steps, [quiet], lambda: quiet.of("HEARTBEAT"), "the peer back with its next frame")
        assert diag_values(link)["peers"] == "2"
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
            wait_wire(link, steps, [], lambda i=i: int(diag_values(link)["received"]) == i + 1, f"the frame of sender {i}")
        assert diag_values(link)["peers"] == str(DOC_PEER_MAX) and diag_values(link)["peers_evicted"] == "1"
        for w in wires:
            w.drain()
            w.msgs.clear()
        wait_wire(link, steps, wires, lambda: all(len(w.of("HEARTBEAT")) >= 2 for w in wires[1:]), "heartbeats at the 8 newest")
        wires[0].drain()
        assert wires[0].msgs == [], "the longest silent sender was kept beyond the cap"
    finally:
        for w in wires:
            w.close()


# --- signing rejections judged over a recent window, not since start (msg_docs/mavlink.md) ----------------------------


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
        n = int(diag_values(link)["received"])
        wait_wire(link, steps, [gcs], lambda: int(diag_values(link)["received"]) > n, "the signed heartbeat")

    try:
        signed_heartbeat()
        assert link.diagnostics()[0].level == 0
        stranger.send(_gcs_heartbeat(), port)  # unsigned: rejected
        wait_wire(link, steps, [], lambda: diag_values(link)["signing_rejected_unsigned"] == "1", "the rejection")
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


# --- msg_docs "Signing" and "Link health", row by row -------------------------------------------
def _keyed_udpin(twin, tmp_path, passphrase: str = "rows", mono: MonoClock | None = None):
    keyfile = tmp_path / "key"
    keyfile.write_text(passphrase + "\n")
    link, port = _udpin(twin, mono or MonoClock(), str(keyfile))
    return link, port, hashlib.sha256(passphrase.encode()).digest()


def test_outgoing_frames_signed_on_link_0_with_wall_clock_timestamps(rig, tmp_path):
    """msg_docs "Signing": every outgoing frame signed (link id 0), timestamps following the wall clock
    (10 us since 2015-01-01), never going backwards. The signature is checked here with the key."""
    _, twin, _ = rig
    link, port, key = _keyed_udpin(twin, tmp_path)
    steps = NodeSteps(twin.boot_ns, 1.0)
    gcs = Wire()
    try:
        gcs.send(_gcs_heartbeat(key, signing_timestamp_now()), port)
        wall_before = (time.time() - 1420070400) * 1e5
        wait_wire(link, steps, [gcs], lambda: len(gcs.msgs) >= 6, "six frames")
        wall_after = (time.time() - 1420070400) * 1e5
    finally:
        gcs.close()
    stamps = []
    for m in gcs.msgs:
        buf = bytes(m.get_msgbuf())
        assert buf[0] == 0xFD and buf[2] & 0x01, m  # MAVLink 2, incompat flag MAVLINK_IFLAG_SIGNED
        link_id, ts, sig = buf[-13], int.from_bytes(buf[-12:-6], "little"), buf[-6:]
        assert link_id == 0 and hashlib.sha256(key + buf[:-6]).digest()[:6] == sig  # MAVLink 2 signature: sha256(key + frame)[:6]
        stamps.append(ts)
    assert all(b > a for a, b in itertools.pairwise(stamps)), stamps  # strictly increasing per stream
    assert wall_before - 60e5 <= stamps[0] and stamps[-1] <= wall_after + 60e5  # the wall clock (a new stream may lag a minute)


def test_a_new_signed_stream_more_than_a_minute_old_is_rejected(rig, tmp_path):
    """msg_docs "Signing": badly signed includes "a new stream more than a minute old"; 30 s old is accepted."""
    _, twin, _ = rig
    link, port, key = _keyed_udpin(twin, tmp_path)
    steps = NodeSteps(twin.boot_ns, 1.0)
    old, recent = Wire(), Wire()
    try:
        now = signing_timestamp_now()
        old.send(_gcs_heartbeat(key, now - 120 * 100_000, src=(201, 190)), port)
        wait_wire(link, steps, [old], lambda: diag_values(link)["signing_rejected_bad_signature"] == "1", "the old stream rejected")
        recent.send(_gcs_heartbeat(key, now - 30 * 100_000, src=(202, 190)), port)
        wait_wire(link, steps, [recent], lambda: recent.of("HEARTBEAT"), "the 30 s old stream accepted (a peer)")
        assert diag_values(link)["received"] == "1" and diag_values(link)["gcs"] == "202/190"
    finally:
        old.close()
        recent.close()


@pytest.mark.parametrize("signing", [False, True])
def test_mavlink1_frames_accepted_only_without_signing(rig, tmp_path, signing):
    """msg_docs: MAVLink 1 frames are accepted on input, not when signing is on (they cannot be signed)."""
    _, twin, _ = rig
    if signing:
        link, port, _ = _keyed_udpin(twin, tmp_path)
    else:
        link, port = _udpin(twin, MonoClock())
    steps = NodeSteps(twin.boot_ns, 1.0)
    v1 = mav1.MAVLink(io.BytesIO(), srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
    arm = bytes(mav1.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0).pack(v1))
    assert arm[0] == 0xFE  # a MAVLink 1 frame
    tx = Wire()
    try:
        tx.send(arm, port)
        wait_wire(link, steps, [tx], lambda: twin.calls or diag_values(link)["signing_rejected_unsigned"] == "1", "the v1 frame handled")
    finally:
        tx.close()
    assert twin.calls == ([] if signing else [("arm", "mavlink")])
    assert diag_values(link)["signing_rejected_unsigned"] == ("1" if signing else "0")


def test_gcs_presence_in_diagnostics(rig):
    """msg_docs "Messages accepted": HEARTBEAT with type MAV_TYPE_GCS is the ground station's presence
    (diagnostics gcs = sysid/compid, gcs_heartbeat_age_s on the wall clock); other heartbeats are not."""
    _, twin, _ = rig
    mono = MonoClock(1000.0)
    link, port = _udpin(twin, mono)
    steps = NodeSteps(twin.boot_ns, 1.0)
    tx = Wire()
    try:
        assert (diag_values(link)["gcs"], diag_values(link)["gcs_heartbeat_age_s"]) == ("", "")
        tx.send(_gcs_heartbeat(src=(250, 191)), port)
        wait_wire(link, steps, [], lambda: diag_values(link)["gcs"] == "250/191", "the GCS heard")
        mono.t = 1003.25
        uav = mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3)
        tx.send(frame(uav, src=(9, 1)), port)  # another vehicle: not a ground station
        wait_wire(link, steps, [], lambda: diag_values(link)["received"] == "2", "the other heartbeat read")
        assert (diag_values(link)["gcs"], diag_values(link)["gcs_heartbeat_age_s"]) == ("250/191", "3.2")
    finally:
        tx.close()


def _documented_values() -> set[str]:
    text = DOCS.read_text()
    section = text[text.index("## Link health") :]
    paragraph = section[section.index("Values:") : section.index("\n\n", section.index("Values:"))]
    return set(re.findall(r"`([a-z_]+)`", paragraph))


@pytest.mark.parametrize("url", ["udpin", "udpout", "tcp", "serial"])
def test_diagnostics_values_are_the_documented_ones(rig, url):
    """msg_docs "Link health" lists the status's values: exactly those, for every form of endpoint."""
    _, twin, _ = rig
    urls = {
        "udpin": f"udpin:127.0.0.1:{free_udp_port()}",
        "udpout": f"udpout:127.0.0.1:{free_udp_port()}",
        "tcp": f"tcp:127.0.0.1:{free_udp_port()}",
        "serial": "/dev/catapult_twin_no_such_tty",
    }
    link = link_with_clock(twin, urls[url], MonoClock())
    values = link.diagnostics()[0].values
    assert set(values) == _documented_values(), set(values) ^ _documented_values()
    assert values["peers"] == ("0" if url == "udpin" else "")


@pytest.mark.parametrize("namespace, want", [("/", "/catapult: mavlink"), ("/pad2", "/pad2/catapult: mavlink"), ("/a/b/", "/a/b/catapult: mavlink")])
def test_diagnostics_named_with_the_full_node_name(namespace, want):
    """Named as the core's "/catapult: state" (rclpy's fully qualified name), enabled or not."""
    twin = FakeTwin(FakeClock())
    ctx = twin.context("catapult", namespace)
    off = mavlink_link.create({"mavlink.enabled": False}, ctx)
    on = mavlink_link.create({"mavlink.url": f"udpout:127.0.0.1:{free_udp_port()}"}, ctx)
    try:
        assert off.diagnostics()[0].name == want and on.diagnostics()[0].name == want
    finally:
        on.close()
