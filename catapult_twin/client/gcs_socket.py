"""The ground station's socket: UDP in/out with kernel arrival stamps, TCP client and server.

``GcsSocket`` is what ``gcs.GroundStation``'s receiver thread reads and pymavlink writes to.
UDP datagrams carry the kernel's receive time (``SO_TIMESTAMPNS``); a ``udpin`` socket answers
the last sender; ``tcpin`` keeps one connection, a newer one replacing the older.
"""

from __future__ import annotations

import select
import socket
import struct
import time

#: Linux SO_TIMESTAMPNS (= SCM_TIMESTAMPNS; asm-generic/socket.h), missing from Python 3.11's socket module.
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
#: URL kinds a ground station can be.
KINDS = ("udpin", "udpout", "tcp", "tcpin")


class GcsSocket:
    """One socket of kind ``kind`` on ``host``:``port`` (``connect_timeout`` s: how long ``tcp`` retries)."""

    def __init__(self, kind: str, host: str, port: int, connect_timeout: float, on_error):
        self.kind = kind
        self.on_error = on_error  #: called with a sentence for what went wrong (a send refused, TCP closed)
        self._peer: tuple[str, int] | None = (host, port) if kind == "udpout" else None
        self._conn: socket.socket | None = None  # tcpin: the accepted connection; tcp: the socket itself
        self.sock = self._open(kind, host, port, connect_timeout)
        if kind == "tcp":
            self._conn = self.sock

    @staticmethod
    def _open(kind: str, host: str, port: int, connect_timeout: float) -> socket.socket:
        if kind == "tcp":
            end = time.monotonic() + connect_timeout
            while True:  # the twin's tcpin may not be listening yet
                try:
                    sock = socket.create_connection((host, port), timeout=max(0.1, end - time.monotonic()))
                    break
                except OSError as exc:
                    if time.monotonic() >= end:
                        raise ConnectionError(f"no TCP connection to {host}:{port} within {connect_timeout:g} s: {exc}") from None
                    time.sleep(0.05)
        elif kind == "tcpin":
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((host, port))
            sock.listen(4)
        else:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
            if kind == "udpin":
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                sock.bind((host, port))
        sock.setblocking(False)
        return sock

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) of this socket."""
        return self.sock.getsockname()[:2]

    def write(self, data: bytes) -> None:
        """Send ``data`` to the twin (nowhere yet for a udpin or tcpin socket nobody has reached)."""
        try:
            if self.kind in ("tcp", "tcpin"):
                if self._conn is not None:  # tcpin before the twin connected: nowhere yet
                    self._conn.sendall(data)
            elif self._peer is not None:
                self.sock.sendto(data, self._peer)
        except OSError as exc:  # the twin not there (ICMP refused) is not the caller's error
            self.on_error(f"send: {exc}")

    def read(self, wait: float) -> list[tuple[bytes, int | None]]:
        """What arrived within ``wait`` s: (bytes, kernel receive time ns or None on TCP) per datagram
        or TCP read; a tcpin connection accepted here. OSError when the socket is closed."""
        if self.kind == "tcpin":
            watched = [self.sock] + ([self._conn] if self._conn is not None else [])
        elif self.kind == "tcp":
            if self._conn is None:  # the twin closed it: nothing more to read
                time.sleep(wait)
                return []
            watched = [self._conn]
        else:
            watched = [self.sock]
        ready, _, _ = select.select(watched, [], [], wait)
        if not ready:
            return []
        if self.kind == "tcpin" and self.sock in ready:
            conn, _ = self.sock.accept()
            conn.setblocking(False)
            old, self._conn = self._conn, conn  # a newer connection replaces the older
            if old is not None:
                old.close()
            return []
        if self.kind in ("tcp", "tcpin"):
            data = self._conn.recv(65536)
            if not data:
                if self.kind == "tcpin":
                    self._conn.close()  # tcp: the socket itself, closed by close()
                self._conn = None
                self.on_error("the twin closed the TCP connection")
                return []
            return [(data, None)]
        out = []
        while True:
            try:
                data, ancdata, _, sender = self.sock.recvmsg(65536, 256)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:  # ICMP for an earlier datagram: the twin's port not open yet
                continue
            stamp = None
            for level, kind, payload in ancdata:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                    sec, nsec = struct.unpack("qq", payload[:16])
                    stamp = sec * 1_000_000_000 + nsec
            if self.kind == "udpin":
                self._peer = sender
            out.append((data, stamp))

    def close(self) -> None:
        """Close the connection and the socket."""
        if self._conn is not None and self._conn is not self.sock:
            self._conn.close()
        self.sock.close()
