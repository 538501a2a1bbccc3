"""Non-blocking byte transports for the MAVLink link, from a pymavlink connection string.

The link (``link.py``) must never block the node's executor, so every transport
here reads without waiting, writes without waiting (dropping and counting what does not
fit) and never raises out of ``read``/``write``/``service``. Opening may fail (port in
use, serial device missing); the caller retries with backoff.

- ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``udp:HOST:PORT`` (= udpin, as in pymavlink)
  and serial devices use ``pymavlink.mavutil``'s own transports (already non-blocking
  for UDP; serial needs pyserial).
- ``tcp:HOST:PORT`` and ``tcpin:HOST:PORT`` are implemented here: mavutil's ``mavtcp``
  connects *blocking* in its constructor (and sleeps between retries), and its
  ``mavtcpin`` never accepts a second client after the first one disconnects.
"""

from __future__ import annotations

import errno
import os
import select
import socket
import time
from dataclasses import dataclass

#: Connection-string kinds this link accepts (pymavlink's spelling).
KINDS = ("udpout", "udpin", "udp", "tcp", "tcpin", "serial")

#: Default serial baud rate when the URL gives none (SiK telemetry radios' default), baud.
DEFAULT_BAUD = 57600

#: Largest single read, bytes (a UDP datagram is at most 65507 bytes).
READ_CHUNK = 65536

#: Cap of the TCP send queue, bytes; frames beyond it are dropped (and counted), never blocked on.
TCP_SEND_QUEUE_MAX = 256 * 1024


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
        try:
            port = int(port_text)
        except ValueError:
            raise ValueError(f"mavlink.url {url!r}: port {port_text!r} is not an integer in 1..65535") from None
        if not 1 <= port <= 65535:
            raise ValueError(f"mavlink.url {url!r}: port {port} is outside 1..65535")
        return Endpoint(head, host, port, "", 0, url)
    if url.startswith("/") or url.upper().startswith("COM"):
        device, _, baud_text = url.partition(",")
        baud = DEFAULT_BAUD
        if baud_text:
            try:
                baud = int(baud_text)
            except ValueError:
                raise ValueError(f"mavlink.url {url!r}: baud {baud_text!r} is not an integer in 50..10000000") from None
            if not 50 <= baud <= 10_000_000:
                raise ValueError(f"mavlink.url {url!r}: baud {baud} is outside 50..10000000")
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

    def close(self) -> None:
        """Release the socket/device."""


class MavutilTransport(Transport):
    """UDP and serial through ``pymavlink.mavutil``'s transports (only their raw byte I/O is used)."""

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
        if self.endpoint.kind in ("udpin", "udp"):
            return bool(getattr(self._conn, "clients", None))  # a GCS has sent us something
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


class _Stream:
    """A connected non-blocking TCP socket with a bounded send queue."""

    def __init__(self, sock: socket.socket):
        self.sock = sock
        self.queue = bytearray()
        self.closed = False
        self.error = ""

    def flush(self) -> None:
        while self.queue and not self.closed:
            try:
                n = self.sock.send(self.queue)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self.fail(str(exc))
                return
            del self.queue[:n]

    def write(self, buf: bytes) -> bool:
        """Queue a whole frame (never a part of one); False when it was dropped."""
        if self.closed or len(self.queue) + len(buf) > TCP_SEND_QUEUE_MAX:
            return False
        self.queue += buf
        self.flush()
        return True

    def read(self) -> bytes | None:
        if self.closed:
            return None
        try:
            data = self.sock.recv(READ_CHUNK)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError as exc:
            self.fail(str(exc))
            return None
        if not data:
            self.fail("connection closed by peer")
            return None
        return data

    def fail(self, why: str) -> None:
        self.error = why
        self.closed = True
        try:
            self.sock.close()
        except OSError:
            pass


def _tcp_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setblocking(False)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # a 20 Hz HUD must not wait for Nagle
    return sock


class _StreamTransport(Transport):
    """TCP, either side: one ``_Stream`` to the peer once connected or accepted."""

    _stream: _Stream | None = None

    @property
    def connected(self) -> bool:
        return self._stream is not None and not self._stream.closed

    def write(self, buf: bytes) -> None:
        if not self.connected or not self._stream.write(buf):
            self.send_drops += 1


class TcpClient(_StreamTransport):
    """``tcp:HOST:PORT``: connect without blocking; ``failed`` once refused or dropped."""

    def __init__(self, endpoint: Endpoint):
        super().__init__(endpoint)
        self._sock = _tcp_socket()
        self._stream: _Stream | None = None
        self._failed = False
        try:
            addr = socket.getaddrinfo(endpoint.host, endpoint.port, socket.AF_INET, socket.SOCK_STREAM)[0][4]
        except OSError as exc:
            self._sock.close()
            raise OSError(f"cannot resolve {endpoint.host}: {exc}") from exc
        code = self._sock.connect_ex(addr)
        if code not in (0, errno.EINPROGRESS, errno.EALREADY, errno.EWOULDBLOCK):
            self._sock.close()
            raise ConnectionRefusedError(code, os.strerror(code))

    @property
    def failed(self) -> bool:
        return self._failed or (self._stream is not None and self._stream.closed)

    def service(self) -> None:
        if self._failed:
            return
        if self._stream is None:
            try:
                _, writable, _ = select.select([], [self._sock], [], 0.0)
            except (OSError, ValueError) as exc:
                self._fail(str(exc))
                return
            if not writable:
                return
            code = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
            if code != 0:
                self._fail(os.strerror(code))
                return
            self._stream = _Stream(self._sock)
        self._stream.flush()
        if self._stream.closed:
            self.last_error = self._stream.error

    def _fail(self, why: str) -> None:
        self.last_error = why
        self._failed = True
        try:
            self._sock.close()
        except OSError:
            pass

    def read(self) -> bytes | None:
        if not self.connected:
            return None
        data = self._stream.read()
        if self._stream.closed:
            self.last_error = self._stream.error
        return data

    def close(self) -> None:
        if self._stream is not None:
            self._stream.fail("closed")
        else:
            self._fail("closed")


class TcpServer(_StreamTransport):
    """``tcpin:HOST:PORT``: listen; one ground station at a time, a newer connection replaces the older."""

    def __init__(self, endpoint: Endpoint):
        super().__init__(endpoint)
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((endpoint.host, endpoint.port))
            sock.listen(4)
        except OSError:
            sock.close()
            raise
        sock.setblocking(False)
        self._listen = sock
        self._stream: _Stream | None = None
        self.accepts = 0  #: ground-station connections accepted

    def service(self) -> None:
        while True:
            try:
                sock, _ = self._listen.accept()
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                self.last_error = str(exc)
                break
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            if self._stream is not None:
                self._stream.fail("replaced by a newer connection")
            self._stream = _Stream(sock)
            self.accepts += 1
        if self._stream is not None:
            self._stream.flush()
            if self._stream.closed and self._stream.error:
                self.last_error = self._stream.error

    def read(self) -> bytes | None:
        if not self.connected:
            return None
        return self._stream.read()

    def close(self) -> None:
        if self._stream is not None:
            self._stream.fail("closed")
        try:
            self._listen.close()
        except OSError:
            pass


def open_transport(endpoint: Endpoint, source_system: int, source_component: int) -> Transport:
    """Open the transport of ``endpoint``; raises OSError/ImportError when it cannot be opened now."""
    if endpoint.kind == "tcp":
        return TcpClient(endpoint)
    if endpoint.kind == "tcpin":
        return TcpServer(endpoint)
    return MavutilTransport(endpoint, source_system, source_component)


def monotonic() -> float:
    """Wall-clock monotonic seconds (reconnect backoff is about the network, not the node clock)."""
    return time.monotonic()
