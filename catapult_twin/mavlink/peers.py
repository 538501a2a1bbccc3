"""UDP in (``udpin:HOST:PORT``, ``udp:HOST:PORT``): listen, and send only to the ground stations that spoke.

A sender becomes a peer (a destination of everything we send) only by a *valid* frame: one
that parsed with a good CRC and, with signing on, passed the signature check. Junk, an
unsigned frame or a wrongly signed one makes no peer (pymavlink's ``mavudp`` adds every
sender, for good, without limit). A peer silent for ``PEER_TIMEOUT_S`` is dropped; at most
``PEER_MAX`` peers, a new one replacing the longest silent. Documented in msg_docs/mavlink.md.
"""

from __future__ import annotations

import errno
import socket
from collections.abc import Callable

from .endpoint import READ_CHUNK, Endpoint, Transport

#: A peer without a valid frame for this long is dropped, s (ground stations send HEARTBEAT at 1 Hz).
PEER_TIMEOUT_S = 10.0
#: Most peers at a time (a ground station, MAVProxy, a few scripts); a new one replaces the longest silent.
PEER_MAX = 8

Address = tuple[str, int]


class PeerTable:
    """Addresses heard from recently, in order of the last valid frame (oldest first)."""

    def __init__(self, clock: Callable[[], float], timeout_s: float = PEER_TIMEOUT_S, max_peers: int = PEER_MAX):
        self._clock = clock  #: monotonic s
        self._timeout_s = timeout_s
        self._max = max_peers
        self._last: dict[Address, float] = {}  # insertion order = order of the last valid frame
        self.timed_out = 0  #: peers dropped for silence
        self.evicted = 0  #: peers replaced by a new one while the table was full

    def heard(self, addr: Address) -> None:
        """A valid frame from ``addr``: it is (or stays) a peer."""
        self.expire()
        if self._last.pop(addr, None) is None and len(self._last) >= self._max:
            del self._last[next(iter(self._last))]  # the longest silent
            self.evicted += 1
        self._last[addr] = self._clock()

    def expire(self) -> None:
        """Drop the peers silent for longer than the timeout."""
        limit = self._clock() - self._timeout_s
        while self._last:
            addr, at = next(iter(self._last.items()))
            if at >= limit:
                break
            del self._last[addr]
            self.timed_out += 1

    def addresses(self) -> list[Address]:
        """The current peers (after expiry)."""
        self.expire()
        return list(self._last)


class UdpServer(Transport):
    """A non-blocking UDP socket bound to HOST:PORT; sends each frame to every current peer."""

    def __init__(self, endpoint: Endpoint, clock: Callable[[], float]):
        super().__init__(endpoint)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as pymavlink's udpin
        try:
            sock.bind((endpoint.host, endpoint.port))
        except OSError:
            sock.close()
            raise
        sock.setblocking(False)
        self._sock = sock
        self.peers = PeerTable(clock)
        self._last_sender: Address | None = None

    @property
    def connected(self) -> bool:
        return bool(self.peers.addresses())  # a ground station has sent a valid frame lately

    @property
    def peer_count(self) -> int:
        return len(self.peers.addresses())

    @property
    def peers_timed_out(self) -> int:
        return self.peers.timed_out

    @property
    def peers_evicted(self) -> int:
        return self.peers.evicted

    def service(self) -> None:
        self.peers.expire()

    def read(self) -> bytes | None:
        try:
            data, addr = self._sock.recvfrom(READ_CHUNK)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError as exc:
            if exc.errno != errno.ECONNREFUSED:  # an ICMP unreachable from an earlier send: not ours to report
                self.last_error = str(exc)
            return None
        self._last_sender = addr
        return data

    def admit_sender(self) -> None:
        if self._last_sender is not None:
            self.peers.heard(self._last_sender)

    def write(self, buf: bytes) -> None:
        for addr in self.peers.addresses():
            try:
                self._sock.sendto(buf, addr)
            except OSError as exc:  # a full socket buffer (EAGAIN) or an unreachable peer: drop, count
                if not isinstance(exc, BlockingIOError):
                    self.last_error = str(exc)
                self.send_drops += 1

    def close(self) -> None:
        try:
            self._sock.close()
        except OSError:
            pass
