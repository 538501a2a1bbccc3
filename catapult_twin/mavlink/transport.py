"""Non-blocking byte transports for the MAVLink link, from a pymavlink connection string.

The link (``link.py``) must never block the node's executor, so every transport reads
without waiting, writes without waiting (dropping and counting what does not fit) and
never raises out of ``read``/``write``/``service`` (the contract: ``endpoint.Transport``).
Opening may fail (port in use, serial device missing); the caller retries with backoff.

- ``udpout:HOST:PORT`` and serial devices use ``pymavlink.mavutil``'s own transports
  (already non-blocking for UDP; serial needs pyserial);
- ``udpin:HOST:PORT`` and ``udp:HOST:PORT`` (= udpin, as in pymavlink): ``peers.UdpServer``,
  which sends only to senders of valid frames;
- ``tcp:HOST:PORT`` and ``tcpin:HOST:PORT``: ``tcp.py``.
"""

from __future__ import annotations

import errno
from collections.abc import Callable

from .endpoint import READ_CHUNK, Endpoint, Transport, monotonic, parse_url
from .peers import UdpServer
from .tcp import TcpClient, TcpServer

__all__ = ["Endpoint", "MavutilTransport", "Transport", "monotonic", "open_transport", "parse_url"]


class MavutilTransport(Transport):
    """UDP out and serial through ``pymavlink.mavutil``'s transports (only their raw byte I/O is used)."""

    def __init__(self, endpoint: Endpoint, source_system: int, source_component: int):
        super().__init__(endpoint)
        from pymavlink import mavutil

        if endpoint.kind == "serial":
            self._conn = mavutil.mavlink_connection(
                endpoint.device, baud=endpoint.baud, source_system=source_system, source_component=source_component
            )
        else:
            self._conn = mavutil.mavlink_connection(
                endpoint.url, source_system=source_system, source_component=source_component
            )
        self._failed = False

    @property
    def failed(self) -> bool:
        return self._failed

    @property
    def connected(self) -> bool:
        return not self._failed

    def read(self) -> bytes | None:
        try:
            data = self._conn.recv(READ_CHUNK)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED, errno.EINTR):
                return None
            self.last_error = str(exc)
            if self.endpoint.kind == "serial":
                self._failed = True
            return None
        except Exception as exc:  # pyserial raises SerialException on an unplugged device
            self.last_error = str(exc)
            self._failed = True
            return None
        if not data:
            return None
        return bytes(data) if not isinstance(data, bytes) else data

    def write(self, buf: bytes) -> None:
        try:
            result = self._conn.write(buf)  # mavudp swallows socket errors itself
        except Exception as exc:
            self.last_error = str(exc)
            self.send_drops += 1
            return
        if self.endpoint.kind == "serial" and result == -1:
            self.send_drops += 1
            self._failed = True
            self.last_error = f"serial device {self.endpoint.device} is dead"

    def close(self) -> None:
        try:
            self._conn.close()
        except Exception:
            pass


def open_transport(
    endpoint: Endpoint, source_system: int, source_component: int, clock: Callable[[], float] = monotonic
) -> Transport:
    """Open the transport of ``endpoint``; raises OSError/ImportError when it cannot be opened now.

    ``clock`` (monotonic s) times the UDP-in peers' silence.
    """
    if endpoint.kind == "tcp":
        return TcpClient(endpoint)
    if endpoint.kind == "tcpin":
        return TcpServer(endpoint)
    if endpoint.kind in ("udpin", "udp"):
        return UdpServer(endpoint, clock)
    return MavutilTransport(endpoint, source_system, source_component)
