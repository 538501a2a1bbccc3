"""A pymavlink ground station in a separate process, for the MAVLink tests and benchmark.

The child process (multiprocessing "spawn", so it imports pymavlink fresh with
MAVLINK20=1) opens a ``mavutil`` connection, stamps every received message with
``time.time_ns()`` on arrival and passes it to the parent as a plain dict; the parent
tells it to send commands or raw bytes. Only 127.0.0.1 URLs are used by the tests.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import time
from typing import Any

#: Our ground station's ids (MAVLink: 255 is the usual GCS system id, 190 = MAV_COMP_ID_MISSIONPLANNER).
GCS_SYSTEM = 255
GCS_COMPONENT = 190
#: Linux SO_TIMESTAMPNS (= SCM_TIMESTAMPNS; asm-generic/socket.h), missing from Python 3.11's socket module.
SO_TIMESTAMPNS = getattr(__import__("socket"), "SO_TIMESTAMPNS", 35)


def _child(url: str, key: bytes | None, heartbeat: bool, out_q, cmd_q) -> None:  # runs in the child
    import os

    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    conn = None
    while conn is None:  # a tcp: GCS waits for the twin's tcpin to exist
        try:
            conn = mavutil.mavlink_connection(url, source_system=GCS_SYSTEM, source_component=GCS_COMPONENT, retries=0)
        except OSError:
            time.sleep(0.05)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    kernel_stamps = url.startswith("udpin:")
    if kernel_stamps:
        import socket

        conn.port.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        conn.port.setblocking(False)
    out_q.put({"type": "_READY"})
    next_hb = 0.0
    while True:
        try:
            while True:
                cmd = cmd_q.get_nowait()
                kind = cmd[0]
                if kind == "stop":
                    conn.close()
                    out_q.put({"type": "_STOPPED"})
                    return
                if kind == "raw":
                    conn.write(cmd[1])
                elif kind == "command_long":
                    conn.mav.command_long_send(*cmd[1])
                elif kind == "send":  # any message: ("send", "param_request_list", args)
                    getattr(conn.mav, cmd[1] + "_send")(*cmd[2])
                elif kind == "heartbeat":
                    heartbeat = bool(cmd[1])
        except queue.Empty:
            pass
        now = time.monotonic()
        if heartbeat and now >= next_hb:
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            next_hb = now + 1.0
        if kernel_stamps:
            for msg, t_ns, t_kernel in _recv_udp_stamped(conn):
                _put(out_q, msg, t_ns, t_kernel)
            continue
        try:
            msg = conn.recv_msg()
        except Exception as exc:  # a tcp peer going away
            out_q.put({"type": "_ERROR", "error": repr(exc)})
            msg = None
            time.sleep(0.01)
        if msg is None:
            conn.select(0.001)
            continue
        _put(out_q, msg, time.time_ns(), None)


def _put(out_q, msg, t_ns: int, t_kernel: int | None) -> None:
    if msg.get_type() == "BAD_DATA":
        return
    rec = msg.to_dict()
    rec["type"] = msg.get_type()
    rec["_t_ns"] = t_ns  #: wall clock when this process had parsed it
    rec["_t_kernel_ns"] = t_kernel  #: kernel receive time of the datagram (SO_TIMESTAMPNS), UDP in only
    rec["_signed"] = bool(msg.get_signed())
    rec["_src"] = (msg.get_srcSystem(), msg.get_srcComponent())
    out_q.put(rec)


def _recv_udp_stamped(conn):
    """Datagrams of a mavutil ``udpin`` connection with their kernel arrival stamps, parsed by pymavlink."""
    import select
    import socket
    import struct

    sock = conn.port
    ready, _, _ = select.select([sock], [], [], 0.001)
    if not ready:
        return []
    try:
        data, ancdata, _, addr = sock.recvmsg(65536, 256)
    except BlockingIOError:
        return []
    t_ns = time.time_ns()
    t_kernel = None
    for level, kind, payload in ancdata:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
            sec, nsec = struct.unpack("qq", payload[:16])
            t_kernel = sec * 1_000_000_000 + nsec
    conn.clients.add(addr)  # what mavudp.recv() does, so replies go back to the sender
    conn.clients_last_alive[addr] = time.time()
    return [(m, t_ns, t_kernel) for m in conn.mav.parse_buffer(data) or []]


class Gcs:
    """Parent-side handle of the ground-station process."""

    def __init__(self, url: str, key: bytes | None = None, heartbeat: bool = True):
        ctx = mp.get_context("spawn")
        self._out = ctx.Queue()
        self._cmd = ctx.Queue()
        self.records: list[dict[str, Any]] = []
        self.errors: list[str] = []
        self._proc = ctx.Process(target=_child, args=(url, key, heartbeat, self._out, self._cmd), daemon=True)
        self._proc.start()
        self._ready = False

    def wait_ready(self, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not self._ready:
            self.drain(wait=0.05)
            if time.monotonic() > deadline:
                raise AssertionError(f"ground-station process not ready after {timeout} s")

    def drain(self, wait: float = 0.0) -> list[dict[str, Any]]:
        """Move received messages into ``records``; returns the new ones."""
        new = []
        try:
            rec = self._out.get(timeout=wait) if wait > 0 else self._out.get_nowait()
            while True:
                t = rec["type"]
                if t == "_READY":
                    self._ready = True
                elif t == "_ERROR":
                    self.errors.append(rec["error"])
                elif not t.startswith("_"):
                    new.append(rec)
                rec = self._out.get_nowait()
        except queue.Empty:
            pass
        self.records.extend(new)
        return new

    def of(self, mtype: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r["type"] == mtype]

    def command_long(self, target_system: int, target_component: int, command: int, param1: float = 0.0, confirmation: int = 0) -> None:
        self._cmd.put(("command_long", (target_system, target_component, command, confirmation, param1, 0, 0, 0, 0, 0, 0)))

    def send(self, name: str, *args) -> None:
        """Send any message by its pymavlink name, e.g. ``send("param_request_list", 1, 1)``."""
        self._cmd.put(("send", name, args))

    def raw(self, data: bytes) -> None:
        self._cmd.put(("raw", bytes(data)))

    def stop(self, timeout: float = 5.0) -> None:
        if self._proc.is_alive():
            self._cmd.put(("stop",))
            self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout)
