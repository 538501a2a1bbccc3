"""Where the link talks: a parsed pymavlink connection string and the non-blocking transport contract.

Every transport (``transport.py``: UDP out and serial through pymavlink; ``peers.py``: UDP in;
``tcp.py``: TCP either side) reads without waiting, writes without waiting (dropping and
counting what does not fit) and never raises out of ``read``/``write``/``service``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

#: Connection-string kinds this link accepts (pymavlink's spelling).
KINDS = ("udpout", "udpin", "udp", "tcp", "tcpin", "serial")

#: Default serial baud rate when the URL gives none (SiK telemetry radios' default), baud.
DEFAULT_BAUD = 57600

#: Largest single read, bytes (a UDP datagram is at most 65507 bytes).
READ_CHUNK = 65536

@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string."""

    kind: str  #: one of KINDS
    host: str  #: host for network kinds, "" for serial
    port: int  #: port for network kinds, 0 for serial
    device: str  #: serial device path, "" for network kinds
    baud: int  #: serial baud rate, 0 for network kinds
    url: str  #: the string as given

    @property
    def datagram(self) -> bool:
        """True when every read is one whole datagram (UDP): frames never span reads."""
        return self.kind in ("udpout", "udpin", "udp")


def _integer_in(url: str, what: str, text: str, lo: int, hi: int) -> int:
    """``text`` as an integer in lo..hi; ValueError naming the url, ``what`` and the range."""
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"mavlink.url {url!r}: {what} {text!r} is not an integer in {lo}..{hi}") from None
    if not lo <= value <= hi:
        raise ValueError(f"mavlink.url {url!r}: {what} {value} is outside {lo}..{hi}")
    return value


def parse_url(url: str) -> Endpoint:
    """Parse a pymavlink connection string; ValueError names the bad value and the allowed forms."""
    allowed = "udpout:HOST:PORT, udpin:HOST:PORT, udp:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial device /dev/NAME[,BAUD]"
    if not isinstance(url, str) or not url.strip():
        raise ValueError(f"mavlink.url {url!r} is empty; allowed: {allowed}")
    url = url.strip()
    head, sep, rest = url.partition(":")
    if sep and head in ("udpout", "udpin", "udp", "tcp", "tcpin"):
        host, sep2, port_text = rest.rpartition(":")
        if not sep2 or not host:
            raise ValueError(f"mavlink.url {url!r}: expected {head}:HOST:PORT")
        return Endpoint(head, host, _integer_in(url, "port", port_text, 1, 65535), "", 0, url)
    if url.startswith("/") or url.upper().startswith("COM"):
        device, _, baud_text = url.partition(",")
        baud = DEFAULT_BAUD
        if baud_text:
            baud = _integer_in(url, "baud", baud_text, 50, 10_000_000)
        return Endpoint("serial", "", 0, device, baud, url)
    raise ValueError(f"mavlink.url {url!r} is not supported; allowed: {allowed}")


class Transport:
    """Base: a non-blocking byte pipe. Subclasses override the I/O methods."""

    def __init__(self, endpoint: Endpoint):
        self.endpoint = endpoint
        self.last_error = ""  #: text of the last I/O error, for diagnostics
        self.send_drops = 0  #: frames dropped because they could not be sent now

    @property
    def connected(self) -> bool:
        """True when writes can reach a peer (for UDP out: the socket is open)."""
        return True

    @property
    def failed(self) -> bool:
        """True when the transport is dead and must be reopened (after backoff)."""
        return False

    def service(self) -> None:
        """Progress connects/accepts and flush queues; never blocks, never raises."""

    def read(self) -> bytes | None:
        """One chunk of received bytes (one datagram for UDP), or None when nothing is waiting."""
        return None

    def write(self, buf: bytes) -> None:
        """Send one frame or drop it (counted); never blocks, never raises."""

    def admit_sender(self) -> None:
        """The chunk last read held a valid frame: its sender may receive from us (UDP in only)."""

    @property
    def peer_count(self) -> int | None:
        """Addresses we send to (UDP in), None where the transport has one fixed peer."""
        return None

    #: Peers dropped for silence / replaced while the table was full (UDP in; 0 elsewhere).
    peers_timed_out = 0
    peers_evicted = 0

    def close(self) -> None:
        """Release the socket/device."""


def monotonic() -> float:
    """Wall-clock monotonic seconds (reconnect backoff is about the network, not the node clock)."""
    return time.monotonic()
