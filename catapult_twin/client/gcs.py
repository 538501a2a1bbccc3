"""A minimal MAVLink 2 ground station for scenario ``mavlink`` steps: send a command, await its ack.

Plain sockets and an explicit ``pymavlink.dialects.v20.common.MAVLink`` encoder/parser (no
``mavutil`` globals: the wire version does not depend on ``MAVLINK20``). URLs are the ground
station's side of the twin's ``mavlink.url``: ``udpin:HOST:PORT`` (listen; the twin runs
``udpout`` to it; replies go to the last sender), ``udpout:HOST:PORT`` (the twin runs ``udpin``),
``tcp:HOST:PORT`` (the twin runs ``tcpin``). System 255 / component 190, a usual GCS's ids.
"""

from __future__ import annotations

import select
import socket
import time

GCS_SYSTEM = 255
GCS_COMPONENT = 190  # MAV_COMP_ID_MISSIONPLANNER


class MavlinkError(RuntimeError):
    """No twin heard, or no answer in time."""


def gcs_url_for(twin_url: str) -> str:
    """The ground station's URL for a twin with ``mavlink.url = twin_url`` (udpout <-> udpin, tcpin -> tcp)."""
    kind, _, rest = twin_url.partition(":")
    other = {"udpout": "udpin", "udpin": "udpout", "udp": "udpout", "tcpin": "tcp"}.get(kind)
    if other is None:
        raise ValueError(f"no ground-station side for mavlink.url {twin_url!r} (udpout:, udpin: or tcpin:)")
    return f"{other}:{rest}"


class GroundStation:
    """One MAVLink connection as a ground station. ``close()`` when done."""

    def __init__(self, url: str):
        from pymavlink.dialects.v20 import common

        kind, _, rest = url.partition(":")
        host, _, port = rest.rpartition(":")
        if kind not in ("udpin", "udpout", "tcp") or not host or not port.isdigit():
            raise ValueError(f"MAVLink URL {url!r}: udpin:HOST:PORT, udpout:HOST:PORT or tcp:HOST:PORT")
        self.url, self.kind = url, kind
        self._peer: tuple[str, int] | None = None
        if kind == "tcp":
            self.sock = socket.create_connection((host, int(port)), timeout=5.0)
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            if kind == "udpin":
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.sock.bind((host, int(port)))
            else:
                self._peer = (host, int(port))
        self.sock.setblocking(False)
        self.mav = common.MAVLink(self, srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
        self.mav.robust_parsing = True
        self._common = common
        self.target: tuple[int, int] | None = None

    # pymavlink writes encoded frames to its "file"
    def write(self, data: bytes) -> None:
        if self.kind == "tcp":
            self.sock.sendall(data)
        elif self._peer is not None:
            self.sock.sendto(data, self._peer)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> GroundStation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _receive(self, timeout: float) -> list:
        ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        if not ready:
            return []
        if self.kind == "tcp":
            data = self.sock.recv(65536)
        else:
            data, sender = self.sock.recvfrom(65536)
            if self.kind == "udpin":
                self._peer = sender
        return self.mav.parse_buffer(data) or []

    def _heartbeat(self) -> None:
        c = self._common
        self.mav.heartbeat_send(c.MAV_TYPE_GCS, c.MAV_AUTOPILOT_INVALID, 0, 0, c.MAV_STATE_ACTIVE)

    def wait_for_twin(self, timeout: float = 5.0) -> tuple[int, int]:
        """(system, component) of the first vehicle heartbeat heard; MavlinkError after ``timeout`` s."""
        end = time.monotonic() + timeout
        next_beat = 0.0
        while time.monotonic() < end:
            if time.monotonic() >= next_beat:  # a udpin/tcpin twin learns our address from it
                self._heartbeat()
                next_beat = time.monotonic() + 0.5
            for msg in self._receive(min(0.1, end - time.monotonic())):
                if msg.get_type() == "HEARTBEAT" and msg.type != self._common.MAV_TYPE_GCS:
                    self.target = (msg.get_srcSystem(), msg.get_srcComponent())
                    return self.target
        raise MavlinkError(f"no vehicle HEARTBEAT on {self.url} within {timeout:g} s")

    def command(self, command: int, params: list[float], timeout: float) -> int:
        """Send COMMAND_LONG to the twin; the ``result`` of its COMMAND_ACK (MAV_RESULT)."""
        if self.target is None:
            self.wait_for_twin(timeout)
        system, component = self.target
        self.mav.command_long_send(system, component, command, 0, *params)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for msg in self._receive(min(0.1, end - time.monotonic())):
                if msg.get_type() == "COMMAND_ACK" and msg.command == command and msg.get_srcSystem() == system:
                    return int(msg.result)
        raise MavlinkError(f"no COMMAND_ACK for command {command} from system {system} within {timeout:g} s")


def result_name(result: int) -> str:
    """MAV_RESULT name of a number."""
    from pymavlink.dialects.v20 import common

    entry = common.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)
