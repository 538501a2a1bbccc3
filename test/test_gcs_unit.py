"""The kit's ``GroundStation`` against a hand-driven UDP socket in this process (no twin, no process).

The "twin" here is a plain socket sending frames packed by an encoder of its own; what the ground
station must make of them is written out from the MAVLink 2 rules (STATUSTEXT chunking, signing:
SHA-256 of key + frame without the 6 signature bytes, its first 6 bytes) and msg_docs/mavlink.md.
"""

from __future__ import annotations

import hashlib
import io
import socket
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.client.gcs import GroundStation, MavlinkError, StatusText, command_number

KEY = hashlib.sha256(b"unit passphrase").digest()
DEADLINE_S = 5.0


class FakeTwin:
    """A UDP socket on 127.0.0.1 speaking as system 1/1, answering the ground station's address."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(DEADLINE_S)
        self.port = self.sock.getsockname()[1]
        self.gcs_addr = None
        # signing timestamp: 10 us units since 2015-01-01 (MAVLink 2 signing); a receiver refuses
        # a new stream more than a minute behind its own clock
        self.timestamp = int((time.time() - 1420070400) * 100_000)

    def receive(self) -> bytes:
        """One datagram from the ground station (its heartbeat first), bounded."""
        data, self.gcs_addr = self.sock.recvfrom(65536)
        return data

    def frame(self, msg, key: bytes | None = None) -> bytes:
        m = mav2.MAVLink(io.BytesIO(), srcSystem=1, srcComponent=1)
        if key is not None:
            self.timestamp += 1
            m.signing.secret_key, m.signing.sign_outgoing, m.signing.timestamp = key, True, self.timestamp
        return bytes(msg.pack(m))

    def send(self, msg, key: bytes | None = None) -> None:
        self.sock.sendto(self.frame(msg, key), self.gcs_addr)

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def link():
    twin = FakeTwin()
    gcs = GroundStation(f"udpout:127.0.0.1:{twin.port}")
    twin.receive()  # its first heartbeat: now we know where it is
    yield twin, gcs
    gcs.close()
    twin.close()


def until(what: str, predicate, timeout: float = DEADLINE_S):
    end = time.monotonic() + timeout
    while not (value := predicate()):
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.01)
    return value


def heartbeat(custom_mode: int):
    return mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_GENERIC, 1, custom_mode, 3, 3)


def text(severity: int, chunk: str, text_id: int = 0, seq: int = 0):
    return mav2.MAVLink_statustext_message(severity, chunk.encode(), text_id, seq)


def speed(value: float):
    return mav2.MAVLink_named_value_float_message(1234, b"LAUNCH_SPD", value)


def test_statustext_chunks_are_joined(link):
    twin, gcs = link
    long_text = "x" * 50 + "y" * 20  # 70 characters: chunks of 50 and 20
    exact = "a" * 50 + "b" * 50  # fills its second chunk: an empty third one ends it
    twin.send(text(4, long_text[:50], 7, 0))
    twin.send(text(4, long_text[50:], 7, 1))
    twin.send(text(6, "short"))
    for i, part in enumerate((exact[:50], exact[50:], "")):
        twin.send(text(5, part, 8, i))
    expected = [StatusText(4, long_text), StatusText(6, "short"), StatusText(5, exact)]
    until("three texts", lambda: len(gcs.statustexts()) == 3)
    assert gcs.statustexts() == expected
    assert gcs.wait_for_statustext("xy", timeout=1.0) == StatusText(4, long_text)  # across the chunk border
    assert len(gcs.messages("STATUSTEXT")) == 6


def test_wait_for_keeps_a_place_per_type_and_times_out_naming_it(link):
    twin, gcs = link
    twin.send(speed(1.0))
    twin.send(text(6, "between"))
    twin.send(speed(2.0))
    assert gcs.wait_for("NAMED_VALUE_FLOAT", timeout=DEADLINE_S).value == 1.0
    assert gcs.wait_for("STATUSTEXT", timeout=DEADLINE_S).text == "between"  # not lost by the wait above
    assert gcs.wait_for("NAMED_VALUE_FLOAT", timeout=DEADLINE_S).value == 2.0
    start = time.monotonic()
    with pytest.raises(MavlinkError, match=r"no NAMED_VALUE_FLOAT on udpout:127\.0\.0\.1:\d+ within 0\.3 s") as err:
        gcs.wait_for("NAMED_VALUE_FLOAT", timeout=0.3)
    assert time.monotonic() - start >= 0.3
    assert "STATUSTEXT" in str(err.value), "it says what did come"
    assert gcs.wait_for("NAMED_VALUE_FLOAT", lambda m: m.value > 1.5, timeout=1.0, since=0).value == 2.0
    stamped = gcs.arrivals("NAMED_VALUE_FLOAT")
    assert [a.message.value for a in stamped] == [1.0, 2.0]
    assert all(a.kernel_ns is not None and 0 <= a.wall_ns - a.kernel_ns < 5e9 for a in stamped), stamped


def test_launch_speed_is_the_current_launchs(link):
    twin, gcs = link
    twin.send(heartbeat(0))  # SAFE
    twin.send(speed(17.0))  # an earlier launch's, heard before any arm: the last one
    assert gcs.launch_speed(timeout=DEADLINE_S) == 17.0
    twin.send(heartbeat(2))  # ARMED (custom_mode 2): a new launch, armed by whoever
    until("the ARMED heartbeat", lambda: gcs.twin_state == "ARMED")
    with pytest.raises(MavlinkError, match="LAUNCH_SPD of the current launch"):
        gcs.launch_speed(timeout=0.3)
    twin.send(heartbeat(3))  # LAUNCHING
    twin.send(speed(18.3))
    assert gcs.launch_speed(timeout=DEADLINE_S) == float(np.float32(18.3))


def test_commands_by_name_get_their_ack(link):
    twin, gcs = link
    twin.send(heartbeat(0))
    assert gcs.wait_for_twin(timeout=DEADLINE_S) == (1, 1)
    assert command_number("MAV_CMD_NAV_TAKEOFF") == 22 and command_number("COMPONENT_ARM_DISARM") == 400
    with pytest.raises(ValueError, match="unknown MAVLink command 'LAUNCH_NOW'"):
        command_number("LAUNCH_NOW")
    parser = mav2.MAVLink(None)
    parser.robust_parsing = True

    def answer() -> None:  # read until the COMMAND_LONG, answer it DENIED (2)
        end = time.monotonic() + DEADLINE_S
        while time.monotonic() < end:
            for m in parser.parse_buffer(twin.receive()) or []:
                if m.get_type() == "COMMAND_LONG":
                    assert (m.command, m.target_system, m.target_component) == (22, 1, 1)
                    twin.send(mav2.MAVLink_command_ack_message(m.command, 2, 0, 0, 255, 190))
                    return

    responder = threading.Thread(target=answer)
    responder.start()
    assert gcs.command("MAV_CMD_NAV_TAKEOFF", timeout=DEADLINE_S) == 2
    responder.join(DEADLINE_S)


def test_signing_both_ways():
    twin = FakeTwin()
    with GroundStation(f"udpout:127.0.0.1:{twin.port}", key=KEY) as gcs:
        first = twin.receive()  # the ground station's heartbeat: signed with KEY
        assert first[0] == 0xFD and first[2] & 0x01, "MAVLink 2 with the signed flag"
        assert hashlib.sha256(KEY + first[:-6]).digest()[:6] == first[-6:], "signature = SHA-256(key + frame)[:6]"
        twin.send(heartbeat(0), key=hashlib.sha256(b"wrong").digest())
        twin.send(heartbeat(1))  # unsigned
        twin.send(heartbeat(2), key=KEY)
        beat = gcs.wait_for("HEARTBEAT", lambda m: m.type != mav2.MAV_TYPE_GCS, timeout=DEADLINE_S)
        assert beat.custom_mode == 2 and beat.get_signed()
        until("two rejects", lambda: gcs.signature_rejected == 2)
        assert [m.custom_mode for m in gcs.heartbeats()] == [2]
    twin.close()
    with pytest.raises(ValueError, match="32 bytes, got 5"):
        GroundStation("udpout:127.0.0.1:9", key=b"short")
