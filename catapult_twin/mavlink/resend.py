"""Recorded MAVLink frames sent again to a ground station: decoded, packed afresh, written to a link.

``Resender.send_frame(frame)`` decodes one whole recorded frame with pymavlink and packs it
again from one sender: new sequence numbers (0, 1, 2, ...), the recorded system/component
ids, and a new signature when a key is given (unsigned otherwise), so a ground station that
checks sequence gaps or signing timestamps accepts the stream as live. ``open_link`` opens
the transport (any of the link's connection strings) and, where the ground station must come
first, waits for it. ``catapult-twin replay FILE --mavlink URL`` (``cli/replay.py``) feeds it
from a launch log's MAVLink record on the log replay's timeline (``log/replay.py``).
"""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mav2

from .endpoint import parse_url
from .signing import enable_signing, follow_wall_clock
from .transport import open_transport

#: Connection kinds where the replay can send only after the ground station showed up.
WAIT_KINDS = ("udpin", "udp", "tcpin", "tcp")
#: Poll period of the wait for a ground station, s.
WAIT_POLL = 0.01


class Resender:
    """Decodes recorded frames and packs them afresh (new sequence numbers and signatures) onto a transport."""

    def __init__(self, transport, key: bytes | None):
        self.transport = transport
        self._decoder = mav2.MAVLink(None)
        self._decoder.robust_parsing = True
        # Recorded frames may carry the twin's signature: accept them unchecked (the key is not in the log).
        self._decoder.signing.allow_unsigned_callback = lambda _mav, _msg_id: True
        self._mav = mav2.MAVLink(self, srcSystem=1, srcComponent=1)
        self._key = key
        if key is not None:
            enable_signing(self._mav, key)
        self.sent = 0  #: frames sent so far
        self.undecodable = 0  #: recorded frames pymavlink could not decode (skipped)

    def write(self, buf: bytes) -> None:  # the encoder's file
        self.transport.write(bytes(buf))

    def send_frame(self, frame: bytes) -> None:
        """One recorded frame, re-packed and sent (undecodable ones are counted and skipped)."""
        self._decoder.buf, self._decoder.buf_index = bytearray(), 0  # every record is one whole frame
        for msg in self._decoder.parse_buffer(frame) or []:
            if msg.get_type() == "BAD_DATA":
                self.undecodable += 1
                continue
            self._mav.srcSystem, self._mav.srcComponent = msg.get_srcSystem(), msg.get_srcComponent()
            if self._key is not None:
                follow_wall_clock(self._mav)
            self._mav.send(msg)
            self.sent += 1
        self.transport.service()

    def close(self) -> None:
        """Close the transport."""
        self.transport.close()


def open_link(url: str, wait_s: float, key: bytes | None) -> Resender:
    """A Resender on the transport to ``url``, after waiting up to ``wait_s`` s for the ground
    station on the kinds where it comes first (``WAIT_KINDS``; TimeoutError if it does not)."""
    endpoint = parse_url(url)
    transport = open_transport(endpoint, 1, 1)
    if endpoint.kind in WAIT_KINDS:
        deadline = time.monotonic() + wait_s
        while True:
            transport.service()
            transport.read()  # udpin learns the ground station's address from what it sends
            if transport.connected:
                break
            if time.monotonic() >= deadline:
                transport.close()
                raise TimeoutError(f"no ground station on {url} within {wait_s:g} s (--wait-for-gcs)")
            time.sleep(WAIT_POLL)
    return Resender(transport, key)


__all__ = ["WAIT_KINDS", "Resender", "open_link"]
