"""TCP transports of the link: ``tcp:HOST:PORT`` (client) and ``tcpin:HOST:PORT`` (server).

Implemented here rather than with ``pymavlink.mavutil``: its ``mavtcp`` connects *blocking*
in its constructor (and sleeps between retries), and its ``mavtcpin`` never accepts a
second client after the first one disconnects.
"""

from __future__ import annotations

import errno
import os
import select
import socket

from .endpoint import READ_CHUNK, Endpoint, Transport

#: Cap of the TCP send queue, bytes; frames beyond it are dropped (and counted), never blocked on.
TCP_SEND_QUEUE_MAX = 256 * 1024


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
