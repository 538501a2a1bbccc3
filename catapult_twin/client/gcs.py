"""A MAVLink 2 ground station for tests: signing, every message received and kept, bounded waits.

Plain sockets and an explicit ``pymavlink.dialects.v20.common.MAVLink`` encoder/parser (no
``mavutil`` globals: the wire version does not depend on ``MAVLINK20``). URLs are the ground
station's side of the twin's ``mavlink.url``: ``udpin:HOST:PORT`` (listen; the twin runs
``udpout`` to it; replies go to the last sender), ``udpout:HOST:PORT`` (the twin runs ``udpin``),
``tcp:HOST:PORT`` (the twin runs ``tcpin``), ``tcpin:HOST:PORT`` (listen; the twin runs ``tcp``;
a newer connection replaces the older). System 255 / component 190, a usual GCS's ids.

A receiver thread reads the socket all the time, so nothing is lost while the test does
something else, and stamps each message on arrival (``Arrival``): the wall clock when it was
parsed and, for UDP, the kernel's receive time of its datagram (``SO_TIMESTAMPNS``), which a
busy test process cannot delay. The same thread sends the ground station's 1 Hz HEARTBEAT.
Documented in docs/testing.md ("GroundStation").
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from .gcs_socket import KINDS, GcsSocket

GCS_SYSTEM = 255
GCS_COMPONENT = 190  # MAV_COMP_ID_MISSIONPLANNER
#: The ground station's HEARTBEAT period, s (MAVLink heartbeat protocol: 1 Hz).
HEARTBEAT_PERIOD_S = 1.0
#: Longest receiver-thread wait, s: close() and the heartbeat are noticed within this.
POLL_S = 0.02
#: Messages kept; beyond it the oldest half is dropped (a VFR_HUD stream is 25 Hz).
KEEP = 200_000
#: Errors kept in ``GroundStation.errors`` (the latest).
ERRORS_KEPT = 100
#: pymavlink's BAD_DATA reason for a frame dropped by signing.
SIGNATURE_REASON = "Invalid signature"
#: STATUSTEXT text field, characters (a shorter chunk ends a chunked text).
STATUSTEXT_LEN = 50
#: NAMED_VALUE_FLOAT name of the launch speed (msg_docs/mavlink.md, "Messages sent").
LAUNCH_SPEED_NAME = "LAUNCH_SPD"
#: HEARTBEAT custom_mode of the states that begin a launch (msg_docs/mavlink.md: CHARGING 1, ARMED 2).
LAUNCH_START_MODES = (1, 2)


class MavlinkError(RuntimeError):
    """No twin heard, or no answer in time: the message names what was awaited and for how long."""


class StatusText(NamedTuple):
    """One STATUSTEXT, its MAVLink 2 chunks joined."""

    severity: int  #: MAV_SEVERITY (0 EMERGENCY ... 7 DEBUG)
    text: str


@dataclass(frozen=True)
class Arrival:
    """A received message and when it came."""

    message: Any  #: the pymavlink message
    wall_ns: int  #: time.time_ns() when the receiver thread had parsed it
    kernel_ns: int | None  #: the kernel's receive time of its datagram (UDP only; None on TCP)
    index: int  #: its position among everything received (``GroundStation.mark()``)

    @property
    def type(self) -> str:
        return self.message.get_type()


def gcs_url_for(twin_url: str) -> str:
    """The ground station's URL for a twin with ``mavlink.url = twin_url`` (udpout <-> udpin, tcpin <-> tcp)."""
    kind, _, rest = twin_url.partition(":")
    other = {"udpout": "udpin", "udpin": "udpout", "udp": "udpout", "tcpin": "tcp", "tcp": "tcpin"}.get(kind)
    if other is None:
        raise ValueError(f"no ground-station side for mavlink.url {twin_url!r} (udpout:, udpin:, tcpin: or tcp:)")
    return f"{other}:{rest}"


def signing_key(key: bytes | str | os.PathLike) -> bytes:
    """The 32-byte signing key: ``key`` itself (bytes), or SHA-256 of the passphrase in the file
    ``key`` names, as the twin's ``mavlink.signing_key_file`` and MAVProxy's ``signing key``."""
    if isinstance(key, (bytes, bytearray)):
        if len(key) != 32:
            raise ValueError(f"a MAVLink 2 signing key is 32 bytes, got {len(key)} (or give the passphrase file's path)")
        return bytes(key)
    from ..mavlink.signing import signing_key_from_file

    return signing_key_from_file(os.fspath(key))


class GroundStation:
    """One MAVLink connection as a ground station. ``close()`` when done (or use ``with``).

    ``key``: sign every frame sent and accept only correctly signed ones (bytes: the 32-byte
    key; a path: the passphrase file, as ``mavlink.signing_key_file``); pymavlink's own signing.
    ``heartbeat``: send HEARTBEAT (MAV_TYPE_GCS) at 1 Hz (the attribute may be switched at any
    time: a ground station going silent). ``connect_timeout`` s: how long a
    ``tcp:`` ground station retries until the twin's ``tcpin`` accepts (the kernel completes the
    connection once the twin listens).
    """

    def __init__(
        self,
        url: str,
        *,
        key: bytes | str | os.PathLike | None = None,
        heartbeat: bool = True,
        system: int = GCS_SYSTEM,
        component: int = GCS_COMPONENT,
        connect_timeout: float = 5.0,
    ):
        from pymavlink.dialects.v20 import common

        kind, _, rest = url.partition(":")
        host, _, port = rest.rpartition(":")
        if kind not in KINDS or not host or not port.isdigit():
            raise ValueError(f"MAVLink URL {url!r}: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or tcpin:HOST:PORT")
        self.url, self.kind = url, kind
        secret = signing_key(key) if key is not None else None  # before the socket: a bad key leaks nothing
        self._common = common
        self.errors: list[str] = []  #: what the receiver thread met (a send refused, a TCP peer gone, ...)
        try:
            self.wire = GcsSocket(kind, host, int(port), connect_timeout, self._note)
        except ConnectionError as exc:
            raise MavlinkError(str(exc)) from None
        self.mav = common.MAVLink(self, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True
        self.signed = secret is not None
        if secret is not None:
            self.mav.signing.secret_key = secret
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            from ..mavlink.signing import signing_timestamp_now

            self.mav.signing.timestamp = signing_timestamp_now()
        self.target: tuple[int, int] | None = None
        self.heartbeat = heartbeat
        self.bad_data = 0  #: frames that failed to parse (CRC, length, junk), signature rejects included
        self.signature_rejected = 0  #: frames dropped by signing (unsigned or wrongly signed)
        self._arrivals: list[Arrival] = []
        self._count = 0
        self._cursors: dict[str, int] = {}
        self._chunks: dict[tuple[int, int, int], dict[int, tuple[int, str]]] = {}
        self._texts: list[tuple[int, StatusText]] = []
        self._cond = threading.Condition()
        self._mav_lock = threading.Lock()  # the encoder's sequence and signing timestamp, the parser
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"GroundStation {url}", daemon=True)
        self._thread.start()

    def _note(self, error: str) -> None:
        """Keep what went wrong (the latest ERRORS_KEPT: a twin that is gone must not fill memory)."""
        self.errors.append(error)
        del self.errors[:-ERRORS_KEPT]

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) of this ground station's socket (``udpin:127.0.0.1:0`` binds a free port)."""
        return self.wire.address

    # --- the wire ----------------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        """pymavlink writes encoded frames to its "file": to the twin (nowhere yet for a udpin or
        tcpin ground station nobody has reached)."""
        self.wire.write(data)

    def _send(self, fn: Callable[[], Any]) -> None:
        with self._mav_lock:
            fn()

    def send(self, name: str, *args: Any) -> None:
        """Send any message by its pymavlink name: ``send("param_request_list", 1, 1)``."""
        self._send(lambda: getattr(self.mav, f"{name}_send")(*args))

    def raw(self, data: bytes) -> None:
        """Send bytes as they are (hand-packed or broken frames)."""
        self.write(bytes(data))

    def _run(self) -> None:
        next_beat = 0.0
        while not self._closed:
            if self.heartbeat and time.monotonic() >= next_beat:  # a udpin/tcpin twin learns our address from it
                self._beat()
                next_beat = time.monotonic() + HEARTBEAT_PERIOD_S
            try:
                chunks = self.wire.read(POLL_S)
            except (OSError, ValueError) as exc:  # a closed socket, a TCP peer gone
                if not self._closed:
                    self._note(f"receive: {exc!r}")
                    time.sleep(POLL_S)
                continue
            for data, stamp in chunks:
                with self._mav_lock:
                    msgs = self.mav.parse_buffer(data) or []
                self._keep(msgs, time.time_ns(), stamp)

    def _keep(self, msgs: list, wall_ns: int, kernel_ns: int | None) -> None:
        with self._cond:
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    self.bad_data += 1
                    if SIGNATURE_REASON in str(getattr(msg, "reason", "")):
                        self.signature_rejected += 1
                    continue
                msg._timestamp = wall_ns / 1e9  # as mavutil stamps what it receives, s
                self._arrivals.append(Arrival(msg, wall_ns, kernel_ns, self._count))
                if msg.get_type() == "STATUSTEXT":
                    self._join_text(msg)  # a joined text's index is its last chunk's
                self._count += 1
            if len(self._arrivals) > KEEP:
                del self._arrivals[: KEEP // 2]
            self._cond.notify_all()

    def _join_text(self, msg) -> None:
        """MAVLink 2 STATUSTEXT chunking: ``id`` 0 is a whole text; else chunks ``chunk_seq`` 0, 1, ...
        of one ``id``, the last one shorter than 50 characters (a text filling its last chunk is
        followed by an empty one); a text whose end was lost is closed by the source's next one."""
        text_id = getattr(msg, "id", 0)
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        for stale in [k for k in self._chunks if k[:2] == source and k[2] != text_id]:
            self._flush_text(stale)  # a new text from that source: the old one lost its terminator
        if not text_id:
            self._texts.append((self._count, StatusText(msg.severity, msg.text)))
            return
        parts = self._chunks.setdefault((*source, text_id), {})
        parts[msg.chunk_seq] = (msg.severity, msg.text)
        if len(msg.text) < STATUSTEXT_LEN:
            self._flush_text((*source, text_id))

    def _flush_text(self, key: tuple[int, int, int]) -> None:
        parts = self._chunks.pop(key)
        text = "".join(parts[i][1] for i in sorted(parts))
        self._texts.append((self._count, StatusText(parts[min(parts)][0], text)))
        if len(self._texts) > KEEP:
            del self._texts[: KEEP // 2]

    def _beat(self) -> None:
        c = self._common
        self._send(lambda: self.mav.heartbeat_send(c.MAV_TYPE_GCS, c.MAV_AUTOPILOT_INVALID, 0, 0, c.MAV_STATE_ACTIVE))

    def close(self) -> None:
        """Stop the receiver thread and close the socket (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self.wire.close()

    def __enter__(self) -> GroundStation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- what was received -------------------------------------------------------------------
    def mark(self) -> int:
        """The index the next message will get: ``wait_for(..., since=gcs.mark())`` takes only later ones."""
        with self._cond:
            return self._count

    def _from(self, since: int) -> list[Arrival]:
        """The kept arrivals with index >= ``since`` (indices are consecutive: a slice, no scan)."""
        first = self._arrivals[0].index if self._arrivals else self._count
        return self._arrivals[max(0, since - first) :]

    def arrivals(self, msg_type: str | None = None, since: int = 0) -> list[Arrival]:
        """Every message kept (of ``msg_type``) with its arrival stamps, oldest first."""
        with self._cond:
            return [a for a in self._from(since) if msg_type is None or a.type == msg_type]

    def messages(self, msg_type: str | None = None, since: int = 0) -> list:
        """Every message received (of ``msg_type``, e.g. ``"VFR_HUD"``), oldest first."""
        return [a.message for a in self.arrivals(msg_type, since)]

    def heartbeats(self, since: int = 0) -> list:
        """The vehicles' HEARTBEATs (ground stations' left out), oldest first."""
        return [m for m in self.messages("HEARTBEAT", since) if m.type != self._common.MAV_TYPE_GCS]

    def statustexts(self, since: int = 0) -> list[StatusText]:
        """Every STATUSTEXT as (severity, text), MAVLink 2 chunks joined into one text."""
        with self._cond:
            return [t for i, t in self._texts if i >= since]

    def _await(self, find: Callable[[], Any], timeout: float, what: str) -> Any:
        end = time.monotonic() + timeout
        with self._cond:
            while True:
                found = find()
                if found is not None:
                    return found
                left = end - time.monotonic()
                if left <= 0 or self._closed:
                    heard = sorted({a.type for a in self._arrivals[-200:]})
                    closed = " (the ground station is closed)" if self._closed else ""
                    raise MavlinkError(
                        f"no {what} on {self.url} within {timeout:g} s{closed} "
                        f"(received lately: {', '.join(heard) or 'nothing'}; signature rejects: {self.signature_rejected})"
                    )
                self._cond.wait(min(left, POLL_S * 5))

    def wait_for(
        self, msg_type: str, predicate: Callable[[Any], bool] | None = None, timeout: float = 5.0, since: int | None = None
    ) -> Any:
        """The next ``msg_type`` message (with ``predicate(msg)`` true) not yet returned by a
        ``wait_for`` of that type, waited for up to ``timeout`` s; MavlinkError naming it otherwise.

        Like pymavlink's ``recv_match``, but each type has its own place, so waiting for one
        type never loses another, and nothing received meanwhile is lost. ``since``: search
        from that ``mark()`` instead.
        """
        start = self._cursors.get(msg_type, 0) if since is None else since

        def find():
            for a in self._from(start):
                if a.type == msg_type and (predicate is None or predicate(a.message)):
                    self._cursors[msg_type] = a.index + 1
                    return a.message
            return None

        return self._await(find, timeout, f"{msg_type}{' matching the predicate' if predicate else ''}")

    def wait_for_statustext(self, contains: str, timeout: float = 5.0, since: int = 0) -> StatusText:
        """The first STATUSTEXT (chunks joined) containing ``contains``; MavlinkError after ``timeout`` s."""

        def find():
            return next((t for i, t in self._texts if i >= since and contains in t.text), None)

        return self._await(find, timeout, f"STATUSTEXT containing {contains!r}")

    def _launch_start(self) -> int:
        """Index of the latest vehicle HEARTBEAT in CHARGING or ARMED: where the current launch began."""
        for a in reversed(self._arrivals):
            m = a.message
            if a.type == "HEARTBEAT" and m.type != self._common.MAV_TYPE_GCS and m.custom_mode in LAUNCH_START_MODES:
                return a.index
        return 0

    def launch_speed(self, timeout: float = 10.0) -> float:
        """The launch speed of the current launch, m/s: the ``LAUNCH_SPD`` NAMED_VALUE_FLOAT sent at
        separation (float32 of ``~/launch_speed``).

        The current launch began at the latest HEARTBEAT in CHARGING or ARMED (custom_mode 1, 2),
        whoever armed it (this ground station, another, a ROS client); before any, the last one
        heard. Waits up to ``timeout`` s; MavlinkError otherwise.
        """

        def find():
            start = self._launch_start()
            for a in reversed(self._arrivals):
                if a.index < start:
                    return None
                if a.type == "NAMED_VALUE_FLOAT" and a.message.name == LAUNCH_SPEED_NAME:
                    return float(a.message.value)
            return None

        return self._await(find, timeout, f"NAMED_VALUE_FLOAT {LAUNCH_SPEED_NAME} of the current launch")

    @property
    def twin_state(self) -> str | None:
        """The twin's state from its latest HEARTBEAT's custom_mode (msg_docs/mavlink.md), None before one."""
        from ..mavlink.messages import CUSTOM_MODES

        beats = self.heartbeats(max(0, self.mark() - 500))
        if not beats:
            return None
        names = {mode: state for state, mode in CUSTOM_MODES.items()}
        return names.get(beats[-1].custom_mode, f"custom_mode {beats[-1].custom_mode}")

    # --- commands ----------------------------------------------------------------------------
    def wait_for_twin(self, timeout: float = 5.0) -> tuple[int, int]:
        """(system, component) of the first vehicle HEARTBEAT heard (also the commands' target);
        MavlinkError after ``timeout`` s."""
        if self.target is None:
            if not self.heartbeat:  # a udpin/tcpin twin learns our address only from a frame of ours
                self._beat()

            def find():
                beat = next((a.message for a in self._arrivals if a.type == "HEARTBEAT" and a.message.type != self._common.MAV_TYPE_GCS), None)
                return None if beat is None else (beat.get_srcSystem(), beat.get_srcComponent())

            self.target = self._await(find, timeout, "vehicle HEARTBEAT")
        return self.target

    def send_command(
        self, command: int | str, params: Sequence[float] = (), *, target: tuple[int, int] | None = None, confirmation: int = 0
    ) -> int:
        """Send COMMAND_LONG without waiting (``target``: (system, component), default the twin's from
        ``wait_for_twin``); the ``mark()`` before it: ``wait_for("COMMAND_ACK", since=...)`` finds its answer."""
        number = command_number(command)
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG has 7 params, got {len(params)}")
        system, component = target if target is not None else self.target or self.wait_for_twin()
        since = self.mark()
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        self._send(lambda: self.mav.command_long_send(system, component, number, confirmation, *values))
        return since

    def command(self, command: int | str, params: Sequence[float] = (), timeout: float = 5.0, confirmation: int = 0) -> int:
        """Send COMMAND_LONG (a number or a name such as ``"MAV_CMD_NAV_TAKEOFF"``, ``params``: up to
        7) to the twin; the ``result`` (MAV_RESULT) of its COMMAND_ACK, waited for ``timeout`` s."""
        number = command_number(command)
        system, _component = self.wait_for_twin(timeout)
        since = self.send_command(number, params, confirmation=confirmation)

        def find():
            for a in self._from(since):
                m = a.message
                if a.type == "COMMAND_ACK" and m.command == number and m.get_srcSystem() == system:
                    return int(m.result)
            return None

        return self._await(find, timeout, f"COMMAND_ACK for command {number} from system {system}")

    def arm(self, timeout: float = 5.0) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM param1 = 1 (the twin's arm); the MAV_RESULT."""
        return self.command(self._common.MAV_CMD_COMPONENT_ARM_DISARM, [1], timeout)

    def disarm(self, timeout: float = 5.0) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM param1 = 0 (the twin's abort); the MAV_RESULT."""
        return self.command(self._common.MAV_CMD_COMPONENT_ARM_DISARM, [0], timeout)

    def takeoff(self, timeout: float = 5.0) -> int:
        """MAV_CMD_NAV_TAKEOFF (the twin's release); the MAV_RESULT."""
        return self.command(self._common.MAV_CMD_NAV_TAKEOFF, [], timeout)


def command_number(command: int | str) -> int:
    """MAV_CMD number of a number or a name (``"MAV_CMD_NAV_TAKEOFF"``, ``"NAV_TAKEOFF"``)."""
    if isinstance(command, int):
        return command
    from pymavlink.dialects.v20 import common

    name = command if command.startswith("MAV_CMD_") else f"MAV_CMD_{command}"
    number = getattr(common, name, None)
    if not isinstance(number, int):
        raise ValueError(f"unknown MAVLink command {command!r} (a MAV_CMD_* name of the common dialect or a number)")
    return number


def result_name(result: int) -> str:
    """MAV_RESULT name of a number."""
    from pymavlink.dialects.v20 import common

    entry = common.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)
