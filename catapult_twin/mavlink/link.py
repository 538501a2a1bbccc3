"""MAVLink 2 link: the twin plays the UAV's autopilot for a ground station (issue 4).

A node plug-in (``observers.py``): ``PARAMETERS`` and ``create(values, context)``. The
``MavlinkLink`` observer speaks like a fixed-wing autopilot sitting on a catapult:
HEARTBEAT and EXTENDED_SYS_STATE at 1 Hz, VFR_HUD at ``mavlink.vfr_hud_rate`` from
release until settled, the takeoff-speed event (NAMED_VALUE_FLOAT ``LAUNCH_SPD`` +
STATUSTEXT) once at separation, STATUSTEXT for commands and faults, and it takes
COMMAND_LONG ARM_DISARM / NAV_TAKEOFF into the node's state machine. Every message is
listed in ``msg_docs/mavlink.md``.

Never blocks the node: reads are non-blocking and bounded per ``poll()`` (a flood at the
port costs at most ``READ_BUDGET_S`` per call), sends never raise out of a hook, and an
endpoint that is not there is retried with exponential backoff while the twin simulates on.

The codec is pymavlink's MAVLink 2 ``common`` dialect module used directly (the
wire version is then 2.0 whatever ``MAVLINK20`` says); transports are in
``mavlink_transport.py``.
"""

from __future__ import annotations

import hashlib
import math
import os
import struct
import time
import types
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mav2

from .. import __version__
from ..model import CatapultParams, LaunchResult, Sample, Separation
from ..plugin_api.events import CommandResult, DiagnosticEntry, TwinObserver
from ..plugin_api.observers import ObserverContext, ParamSpec
from .transport import Endpoint, Transport, monotonic, open_transport, parse_url

# --- parameters --------------------------------------------------------------------------
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("mavlink.enabled", True, "MAVLink link on/off (read at start)"),
    ParamSpec(
        "mavlink.url",
        "udpout:127.0.0.1:14550",
        "pymavlink connection string: udpout:HOST:PORT (default: where QGroundControl and MAVProxy listen), "
        "udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial device /dev/NAME[,BAUD]",
    ),
    ParamSpec("mavlink.system_id", 1, "MAVLink system id of the twin (the UAV), -", 1, 255),
    ParamSpec(
        "mavlink.component_id",
        1,
        "MAVLink component id, - (1 = MAV_COMP_ID_AUTOPILOT1: QGroundControl creates vehicles only from it)",
        1,
        255,
    ),
    ParamSpec(
        "mavlink.signing_key_file",
        "",
        "file holding the MAVLink 2 signing passphrase (key = SHA-256 of it, as MAVProxy's 'signing setup'); "
        "empty = no signing. The secret itself is never a parameter nor logged",
    ),
    ParamSpec("mavlink.vfr_hud_rate", 25.0, "VFR_HUD rate from release until settled, Hz", 20.0, 200.0),
)

# --- MAVLink constants (common.xml, via the dialect module) -------------------------------
MAV_TYPE = mav2.MAV_TYPE_FIXED_WING
MAV_AUTOPILOT = mav2.MAV_AUTOPILOT_GENERIC

#: Twin states -> HEARTBEAT custom_mode (with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED); 255 = unknown state.
CUSTOM_MODES = {"SAFE": 0, "CHARGING": 1, "ARMED": 2, "LAUNCHING": 3, "BRAKING": 4, "LAUNCHED": 5, "FAULT": 6}
UNKNOWN_CUSTOM_MODE = 255
#: States in which the UAV counts as armed (MAV_MODE_FLAG_SAFETY_ARMED): ARMED or later.
ARMED_STATES = frozenset({"ARMED", "LAUNCHING", "BRAKING", "LAUNCHED"})
#: States from release on (MAV_STATE_ACTIVE); on the ground it is MAV_STATE_STANDBY.
ACTIVE_STATES = frozenset({"LAUNCHING", "BRAKING", "LAUNCHED"})
#: States that put the UAV back on the ground (a new UAV on the trolley).
GROUND_STATES = frozenset({"SAFE", "CHARGING", "ARMED"})

#: Periodic messages (HEARTBEAT, EXTENDED_SYS_STATE, idle VFR_HUD), s. MAVLink's heartbeat rate is 1 Hz.
HEARTBEAT_PERIOD_S = 1.0
HEARTBEAT_PERIOD_NS = int(HEARTBEAT_PERIOD_S * 1e9)
#: Longest a poll() spends reading the port, s: a flood cannot stall the node's executor.
READ_BUDGET_S = 0.002
#: Most chunks (datagrams) read per poll().
READ_MAX_CHUNKS = 256
#: Reconnect backoff: first delay, cap, s.
RECONNECT_MIN_S = 0.25
RECONNECT_MAX_S = 4.0
#: A retransmitted COMMAND_LONG (confirmation > 0) within this window is answered from the cache, s.
COMMAND_CACHE_S = 3.0
#: Entries of that cache before old ones are pruned.
ACK_CACHE_MAX = 256
#: Most state-machine commands (ARM_DISARM, NAV_TAKEOFF) run per poll(); more are TEMPORARILY_REJECTED.
COMMANDS_PER_POLL = 4
#: STATUSTEXT text field, bytes (MAVLink 2 chunks longer texts with id/chunk_seq).
STATUSTEXT_LEN = 50
#: Longest text sent, in chunks (longer reasons are cut).
STATUSTEXT_MAX_CHUNKS = 4
#: A ground station counts as present while its HEARTBEAT is younger than this, s (QGC/MAVProxy send 1 Hz).
GCS_TIMEOUT_S = 5.0
#: MAVLink signing timestamps count 10 us units from 2015-01-01 00:00:00 UTC (MAVLink 2 signing spec).
SIGNING_EPOCH_S = 1420070400
SIGNING_TICKS_PER_S = 100_000
#: pymavlink's reason text for a message dropped by signing.
_SIGNATURE_REASON = "Invalid signature"

#: AUTOPILOT_VERSION.capabilities: MAVLink 2, COMMAND_INT, parameters as floats.
CAPABILITIES = (
    mav2.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mav2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)
#: flight_sw_version's release type byte (FIRMWARE_VERSION_TYPE_DEV: a twin, not flight software).
FIRMWARE_VERSION_TYPE_DEV = mav2.FIRMWARE_VERSION_TYPE_DEV
#: The one (read-only) parameter offered to ground stations: our system id.
PARAM_SYSID = "SYSID_THISMAV"

#: Commands from COMMAND_LONG/COMMAND_INT this link maps onto the state machine.
CMD_ARM_DISARM = mav2.MAV_CMD_COMPONENT_ARM_DISARM
CMD_TAKEOFF = mav2.MAV_CMD_NAV_TAKEOFF

_SEVERITY_NAMES = {
    mav2.MAV_SEVERITY_EMERGENCY: "EMERGENCY",
    mav2.MAV_SEVERITY_ALERT: "ALERT",
    mav2.MAV_SEVERITY_CRITICAL: "CRITICAL",
    mav2.MAV_SEVERITY_ERROR: "ERROR",
    mav2.MAV_SEVERITY_WARNING: "WARNING",
    mav2.MAV_SEVERITY_NOTICE: "NOTICE",
    mav2.MAV_SEVERITY_INFO: "INFO",
    mav2.MAV_SEVERITY_DEBUG: "DEBUG",
}

#: Severity of the STATUSTEXT of an accepted command (refusals are WARNING).
COMMAND_SEVERITY = {
    "arm": mav2.MAV_SEVERITY_NOTICE,
    "release": mav2.MAV_SEVERITY_NOTICE,
    "abort": mav2.MAV_SEVERITY_WARNING,
    "reset": mav2.MAV_SEVERITY_INFO,
    "clear_fault": mav2.MAV_SEVERITY_INFO,
}


@dataclass(frozen=True)
class MavlinkSettings:
    """The link's parameters (see ``PARAMETERS``)."""

    enabled: bool = True
    url: str = "udpout:127.0.0.1:14550"
    system_id: int = 1
    component_id: int = 1
    signing_key_file: str = ""
    vfr_hud_rate: float = 25.0  #: Hz

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> MavlinkSettings:
        """From the node's parameter values (dotted names); missing ones take the defaults. Validated."""
        get = {spec.name: values.get(spec.name, spec.default) for spec in PARAMETERS}
        for spec in PARAMETERS:
            v = get[spec.name]
            if spec.lo is not None and not (isinstance(v, int | float) and spec.lo <= v <= spec.hi):
                raise ValueError(f"{spec.name} = {v!r} is outside {spec.lo}..{spec.hi}")
        return cls(
            enabled=bool(get["mavlink.enabled"]),
            url=str(get["mavlink.url"]),
            system_id=int(get["mavlink.system_id"]),
            component_id=int(get["mavlink.component_id"]),
            signing_key_file=str(get["mavlink.signing_key_file"]),
            vfr_hud_rate=float(get["mavlink.vfr_hud_rate"]),
        )


def signing_key_from_file(path: str) -> bytes:
    """The 32-byte signing key: SHA-256 of the file's passphrase (UTF-8, surrounding whitespace stripped).

    The same key MAVProxy derives from ``signing setup PASSPHRASE`` / ``signing key PASSPHRASE``.
    Errors name the file, never its content.
    """
    full = os.path.expanduser(path)
    try:
        with open(full, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise ValueError(f"mavlink.signing_key_file {path!r} cannot be read: {exc.strerror}") from None
    passphrase = raw.strip()
    if not passphrase:
        raise ValueError(f"mavlink.signing_key_file {path!r} holds no passphrase (empty file)")
    return hashlib.sha256(passphrase).digest()


def signing_timestamp_now() -> int:
    """MAVLink 2 signing timestamp of the wall clock now (10 us since 2015-01-01)."""
    return int((time.time() - SIGNING_EPOCH_S) * SIGNING_TICKS_PER_S)


def check_signature(mav: mav2.MAVLink, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """MAVLink 2 signature check: the signature first, then the stream's timestamp.

    Replaces pymavlink 2.4.50's ``MAVLink.check_signature``, which stores a stream's new
    timestamp *before* comparing the signature: one forged packet with a far-future
    timestamp would then lock the real ground station out (its packets look replayed).
    Here only a correctly signed packet advances the stream. Timestamp rules as the spec:
    per (link id, system, component) strictly increasing; a new stream at most one
    minute behind our own timestamp.
    """
    sig = mav.signing
    h = hashlib.sha256()
    h.update(sig.secret_key)
    h.update(msgbuf[:-6])
    if h.digest()[:6] != bytes(msgbuf[-6:]):
        return False
    tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
    timestamp = tlow + (thigh << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = sig.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False  # replayed or reordered
    if last is None and timestamp + 60 * SIGNING_TICKS_PER_S < sig.timestamp:
        return False  # a new stream more than a minute old
    sig.stream_timestamps[stream] = timestamp
    sig.timestamp = max(sig.timestamp, timestamp)
    return True


def launch_text(speed: float, peak_g: float) -> str:
    """The takeoff STATUSTEXT, e.g. ``Launch: takeoff at 17.52 m/s, peak 5.4 g``."""
    return f"Launch: takeoff at {speed:.2f} m/s, peak {peak_g:.1f} g"


def statustext_chunks(text: str) -> list[bytes]:
    """Text as STATUSTEXT chunks of <= 50 bytes (ASCII; longer than 4 chunks is cut).

    A text that fills its last chunk exactly is followed by an empty chunk, so the
    receiver sees the terminator (MAVLink STATUSTEXT chunking).
    """
    data = text.encode("ascii", "replace")[: STATUSTEXT_LEN * STATUSTEXT_MAX_CHUNKS]
    if len(data) <= STATUSTEXT_LEN:
        return [data]
    chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN and len(chunks) < STATUSTEXT_MAX_CHUNKS:
        chunks.append(b"")
    return chunks


def _schedule(next_ns: int | None, stamp_ns: int, period_ns: int) -> tuple[bool, int | None]:
    """Fixed-rate schedule on the node clock: (send now?, next due stamp).

    Keeps its phase while on time (no drift), re-anchors after a stall longer than a
    period (no burst of catch-up messages) and when the clock goes back (sim time reset).
    """
    if next_ns is None or stamp_ns < next_ns - period_ns:
        return True, stamp_ns + period_ns
    if stamp_ns < next_ns:
        return False, next_ns
    nxt = next_ns + period_ns
    return True, nxt if nxt > stamp_ns else stamp_ns + period_ns


class _Sink:
    """The codec's ``file``: hands each packed frame to the current transport."""

    def __init__(self, link: MavlinkLink):
        self._link = link

    def write(self, buf: bytes) -> None:
        self._link._write_frame(buf)


class MavlinkLink(TwinObserver):
    """The twin's MAVLink 2 autopilot link (see module docstring and msg_docs/mavlink.md)."""

    def __init__(self, settings: MavlinkSettings, context: ObserverContext, key: bytes | None = None):
        self.settings = settings
        self.context = context
        self.endpoint: Endpoint = parse_url(settings.url)
        self._key = key
        mav = mav2.MAVLink(_Sink(self), srcSystem=settings.system_id, srcComponent=settings.component_id)
        mav.robust_parsing = True  # bad bytes become BAD_DATA messages, never exceptions
        if key is not None:
            mav.signing.secret_key = key
            mav.signing.sign_outgoing = True
            mav.signing.timestamp = signing_timestamp_now()
            # Called for every unsigned or badly signed message: drop them all (counted below).
            mav.signing.allow_unsigned_callback = lambda _mav, _msg_id: False
            mav.check_signature = types.MethodType(check_signature, mav)
        self._mav = mav
        # transport and reconnect
        self._transport: Transport | None = None
        self._next_open = 0.0  # monotonic s
        self._backoff = RECONNECT_MIN_S
        self._open_failures = 0
        self._opens = 0
        self._link_error = ""
        # twin state as the ground station sees it
        self._state = "SAFE"
        self._landed = mav2.MAV_LANDED_STATE_ON_GROUND
        self._params: CatapultParams | None = None
        self._hud_active = False
        self._hud_period_ns = round(1e9 / settings.vfr_hud_rate)
        self._next_hud_ns: int | None = None
        self._next_periodic_ns: int | None = None
        self._separation: Separation | None = None
        self._separation_ns = 0
        self._takeoff_sent = False
        self._last_sample: Sample | None = None
        # command handling
        self._own_command: str | None = None  # set while our own request() runs
        self._own_reported = False
        self._ack_cache: dict[tuple[int, int, int], tuple[float, int]] = {}
        self._statustext_id = 0
        # counters for diagnostics
        self.counts: dict[str, int] = {
            k: 0
            for k in (
                "sent",
                "send_errors",
                "dropped_link_down",
                "received",
                "bad_data",
                "signing_rejected_unsigned",
                "signing_rejected_bad_signature",
                "commands_accepted",
                "commands_refused",
                "commands_unsupported",
                "commands_other_target",
                "read_budget_exhausted",
                "commands_rate_limited",
                "param_set_refused",
                "hook_errors",
            )
        }
        self._errors_logged: set[str] = set()
        self._commands_this_poll = 0
        self._gcs_heartbeat_at: float | None = None  # monotonic s
        self._gcs_id: tuple[int, int] | None = None
        self._try_open()

    # --- transport ------------------------------------------------------------------------
    def _try_open(self) -> None:
        now = monotonic()
        if now < self._next_open:
            return
        try:
            self._transport = open_transport(self.endpoint, self.settings.system_id, self.settings.component_id)
        except Exception as exc:  # OSError (refused, in use), ImportError (no pyserial), SerialException
            self._transport = None
            self._schedule_retry(now, f"{type(exc).__name__}: {exc}")
            return
        self._opens += 1

    def _schedule_retry(self, now: float, why: str) -> None:
        self._open_failures += 1
        if why != self._link_error:
            self._log("warn", f"MAVLink {self.endpoint.url}: {why}; retrying with backoff")
        self._link_error = why
        self._next_open = now + self._backoff
        self._backoff = min(self._backoff * 2.0, RECONNECT_MAX_S)

    def _service_transport(self) -> None:
        t = self._transport
        if t is None:
            self._try_open()
            return
        t.service()
        if t.failed:
            why = t.last_error or "link failed"
            t.close()
            self._transport = None
            self._schedule_retry(monotonic(), why)
        elif t.connected and self._backoff != RECONNECT_MIN_S:
            self._backoff = RECONNECT_MIN_S  # a good connection resets the backoff
            if self._link_error:
                self._log("info", f"MAVLink {self.endpoint.url}: connected")
            self._link_error = ""

    def _write_frame(self, buf: bytes) -> None:
        t = self._transport
        if t is None:
            self.counts["dropped_link_down"] += 1
            return
        t.write(bytes(buf))

    # --- sending ---------------------------------------------------------------------------
    def _send(self, msg) -> None:
        """Pack (signed if keyed) and send; never raises."""
        try:
            if self._key is not None:
                # Signing timestamps must follow the wall clock, or a GCS that starts later
                # rejects our stream as more than a minute old (MAVLink 2 signing spec).
                sig = self._mav.signing
                sig.timestamp = max(sig.timestamp, signing_timestamp_now())
            self._mav.send(msg)
            self.counts["sent"] += 1
        except Exception as exc:
            self.counts["send_errors"] += 1
            self._link_error = f"send: {type(exc).__name__}: {exc}"

    def _boot_ms(self, stamp_ns: int) -> int:
        """time_boot_ms of a node-clock stamp (from the node's start, wraps at 2^32 ms)."""
        return max(0, (stamp_ns - self.context.boot_ns) // 1_000_000) & 0xFFFFFFFF

    def _heartbeat(self, status: int | None = None) -> None:
        base_mode = mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self._state in ARMED_STATES:
            base_mode |= mav2.MAV_MODE_FLAG_SAFETY_ARMED
        if status is None:
            if self._state == "FAULT":
                status = mav2.MAV_STATE_CRITICAL
            elif self._state in ACTIVE_STATES:
                status = mav2.MAV_STATE_ACTIVE
            else:
                status = mav2.MAV_STATE_STANDBY
        custom = CUSTOM_MODES.get(self._state, UNKNOWN_CUSTOM_MODE)
        self._send(self._mav.heartbeat_encode(MAV_TYPE, MAV_AUTOPILOT, base_mode, custom, status, 3))

    def _extended_sys_state(self) -> None:
        self._send(self._mav.extended_sys_state_encode(mav2.MAV_VTOL_STATE_UNDEFINED, self._landed))

    def _set_landed(self, landed: int) -> None:
        if landed != self._landed:
            self._landed = landed
            self._extended_sys_state()

    def statustext(self, severity: int, text: str) -> None:
        """Send a STATUSTEXT (chunked beyond 50 characters)."""
        chunks = statustext_chunks(text)
        if len(chunks) == 1:
            self._send(self._mav.statustext_encode(severity, chunks[0], 0, 0))
            return
        self._statustext_id = self._statustext_id % 65535 + 1  # 0 means "not chunked"
        for seq, chunk in enumerate(chunks):
            self._send(self._mav.statustext_encode(severity, chunk, self._statustext_id, seq))

    def _hud(self, sample: Sample | None, stamp_ns: int) -> None:
        speed, throttle, alt, climb = self._hud_values(sample, stamp_ns)
        self._send(self._mav.vfr_hud_encode(speed, speed, 0, throttle, alt, climb))

    def _hud_values(self, sample: Sample | None, stamp_ns: int) -> tuple[float, int, float, float]:
        """(air/ground speed m/s, throttle %, alt m, climb m/s) of the UAV.

        Attached: the trolley's speed and the propeller model's thrust T(v) as a percentage
        of static thrust T0. After separation the twin does not model the flight: the UAV
        keeps its launch speed along the guides' direction (thrust at that speed).
        """
        p = self._params
        sin_phi = math.sin(p.elevation) if p is not None else 0.0
        t0 = p.static_thrust if p is not None else 0.0
        sep = self._separation
        if sep is not None:
            speed = sep.v
            dt = max(0.0, (stamp_ns - self._separation_ns) * 1e-9)
            alt = (sep.s + sep.v * dt) * sin_phi
            thrust = t0 * max(0.0, 1.0 - sep.v / p.zero_thrust_speed) if p is not None and p.zero_thrust_speed > 0 else 0.0
        elif sample is not None:
            speed = sample.d.v
            alt = sample.d.s * sin_phi
            thrust = sample.d.thrust
        else:
            return 0.0, 0, 0.0, 0.0
        throttle = round(100.0 * thrust / t0) if t0 > 0.0 else 0
        return float(speed), max(0, min(100, throttle)), float(alt), float(speed * sin_phi)

    # --- TwinObserver hooks ----------------------------------------------------------------
    def on_state(self, state: str, previous: str, reason: str, stamp_ns: int) -> None:
        try:
            self._state = state
            if state in GROUND_STATES:
                self._separation = None
                self._set_landed(mav2.MAV_LANDED_STATE_ON_GROUND)
            elif state == "LAUNCHING":
                self._set_landed(mav2.MAV_LANDED_STATE_TAKEOFF)
            elif state in ("BRAKING", "LAUNCHED"):
                self._set_landed(mav2.MAV_LANDED_STATE_IN_AIR)
            self._heartbeat()  # the armed flag and mode show at once, not up to 1 s later
        except Exception as exc:
            self._hook_error("on_state", exc)

    def on_arm(self, params: CatapultParams, prediction: LaunchResult, launch_number: int, stamp_ns: int) -> None:
        try:
            self._params = params
            self._separation = None
            self._takeoff_sent = False
            self.statustext(
                mav2.MAV_SEVERITY_INFO,
                f"Launch {launch_number}: predicted {prediction.launch_speed:.2f} m/s, {prediction.peak_launch_accel_g:.1f} g",
            )
        except Exception as exc:
            self._hook_error("on_arm", exc)

    def on_release(self, stamp_ns: int) -> None:
        try:
            self._separation = None
            self._takeoff_sent = False
            self._hud_active = True
            self._set_landed(mav2.MAV_LANDED_STATE_TAKEOFF)
            self._hud(None, stamp_ns)
            self._next_hud_ns = stamp_ns + self._hud_period_ns
        except Exception as exc:
            self._hook_error("on_release", exc)

    def on_sample(self, sample: Sample, stamp_ns: int) -> None:
        self._last_sample = sample
        nxt = self._next_hud_ns
        if nxt is not None and nxt - self._hud_period_ns <= stamp_ns < nxt:
            return  # between two HUD messages (39 of 40 steps at 25 Hz): nothing to do
        if not self._hud_active or (self._separation is None and not sample.attached):
            # The step holding the separation comes before on_separation: its sample is the
            # trolley alone, not the UAV. Wait for the launch speed (the HUD stays due).
            return
        try:
            due, self._next_hud_ns = _schedule(self._next_hud_ns, stamp_ns, self._hud_period_ns)
            if due:
                self._hud(sample, stamp_ns)
        except Exception as exc:
            self._hook_error("on_sample", exc)

    def on_separation(self, separation: Separation, peak_accel_g: float, stamp_ns: int) -> None:
        try:
            if self._takeoff_sent:
                return
            self._takeoff_sent = True
            # The takeoff-speed event first: it is what the benchmark's latency measures.
            self._send(self._mav.named_value_float_encode(self._boot_ms(stamp_ns), b"LAUNCH_SPD", float(separation.v)))
            self.statustext(mav2.MAV_SEVERITY_NOTICE, launch_text(separation.v, peak_accel_g))
            self._separation = separation
            self._separation_ns = stamp_ns
            self._set_landed(mav2.MAV_LANDED_STATE_IN_AIR)
        except Exception as exc:
            self._hook_error("on_separation", exc)

    def on_settled(self, result: LaunchResult, stamp_ns: int) -> None:
        try:
            if self._hud_active:
                self._hud(self._last_sample, stamp_ns)
            self._hud_active = False
        except Exception as exc:
            self._hook_error("on_settled", exc)

    def on_launch_end(self, reason: str, result: LaunchResult | None, stamp_ns: int) -> None:
        self._hud_active = False

    def on_command(self, command: str, source: str, result: CommandResult, stamp_ns: int) -> None:
        try:
            if source == "mavlink" and self._own_command == command:
                self._own_reported = True
            self._command_text(command, result)
        except Exception as exc:
            self._hook_error("on_command", exc)

    def on_fault(self, name: str, message: str, stamp_ns: int) -> None:
        try:
            self.statustext(mav2.MAV_SEVERITY_CRITICAL, f"Fault {name}: {message}")
        except Exception as exc:
            self._hook_error("on_fault", exc)

    def poll(self, stamp_ns: int) -> None:
        try:
            self._service_transport()
            self._read(stamp_ns)
            due, self._next_periodic_ns = _schedule(self._next_periodic_ns, stamp_ns, HEARTBEAT_PERIOD_NS)
            if due:
                self._heartbeat()
                self._extended_sys_state()
                if not self._hud_active:
                    self._hud(None, stamp_ns)  # on the ground / settled: 1 Hz, so a HUD is never stale
        except Exception as exc:
            self._hook_error("poll", exc)

    def diagnostics(self) -> list[DiagnosticEntry]:
        t = self._transport
        c = self.counts
        if t is None:
            level, message = 2, f"{self.endpoint.url} down: {self._link_error} (retry in {max(0.0, self._next_open - monotonic()):.1f} s)"
        elif not t.connected:
            level, message = 1, f"{self.endpoint.url} open, waiting for a ground station"
        else:
            level, message = 0, f"{self.endpoint.url} up"
        rejected = c["signing_rejected_unsigned"] + c["signing_rejected_bad_signature"]
        if level == 0 and rejected:
            level, message = 1, f"{message}; {rejected} message(s) rejected by signing"
        gcs_age = "" if self._gcs_heartbeat_at is None else f"{monotonic() - self._gcs_heartbeat_at:.1f}"
        values = {
            "url": self.endpoint.url,
            "system_id": str(self.settings.system_id),
            "component_id": str(self.settings.component_id),
            "signing": "on" if self._key is not None else "off",
            "link_up": str(t is not None and t.connected).lower(),
            "opens": str(self._opens),
            "open_failures": str(self._open_failures),
            "last_error": self._link_error or (t.last_error if t is not None else ""),
            "gcs": "" if self._gcs_id is None else f"{self._gcs_id[0]}/{self._gcs_id[1]}",
            "gcs_heartbeat_age_s": gcs_age,
            "send_drops": str(t.send_drops if t is not None else 0),
            **{k: str(v) for k, v in c.items()},
        }
        name = f"{self.context.node_name}: mavlink"
        return [DiagnosticEntry(name=name, level=level, message=message, values=values)]

    def close(self) -> None:
        try:
            if self._transport is not None:
                self._heartbeat(mav2.MAV_STATE_POWEROFF)  # tell the GCS the twin went away on purpose
                self._transport.service()
                self._transport.close()
        except Exception as exc:
            self._hook_error("close", exc)
        self._transport = None

    # --- receiving --------------------------------------------------------------------------
    def _read(self, stamp_ns: int) -> None:
        t = self._transport
        if t is None:
            return
        deadline = time.perf_counter() + READ_BUDGET_S
        self._commands_this_poll = 0
        for _ in range(READ_MAX_CHUNKS):
            data = t.read()
            if data is None:
                return
            self._parse(data, stamp_ns, t.endpoint.datagram)
            if time.perf_counter() >= deadline:
                break
        self.counts["read_budget_exhausted"] += 1

    def _parse(self, data: bytes, stamp_ns: int, datagram: bool) -> None:
        mav = self._mav
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception:  # robust parsing should not raise; count it if it does
            msgs = []
            self.counts["bad_data"] += 1
            self._reset_parser()
        if datagram:
            # A UDP datagram holds whole frames: a truncated one must not swallow the next datagram.
            self._reset_parser()
        sig = mav.signing
        self.counts["signing_rejected_bad_signature"] = sig.badsig_count
        self.counts["signing_rejected_unsigned"] = sig.reject_count - sig.badsig_count
        for msg in msgs:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                if getattr(msg, "reason", "") != _SIGNATURE_REASON:
                    self.counts["bad_data"] += 1
                continue
            self.counts["received"] += 1
            try:
                self._handle(msg, mtype, stamp_ns)
            except Exception as exc:
                self._hook_error(f"handling {mtype}", exc)

    def _reset_parser(self) -> None:
        """Drop a partial frame from the codec's buffer (pymavlink 2.4 parser fields)."""
        mav = self._mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mav2.HEADER_LEN_V1 + 2

    def _handle(self, msg, mtype: str, stamp_ns: int) -> None:
        if mtype == "HEARTBEAT":
            if msg.type == mav2.MAV_TYPE_GCS:
                self._gcs_heartbeat_at = monotonic()
                self._gcs_id = (msg.get_srcSystem(), msg.get_srcComponent())
        elif mtype in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, mtype, stamp_ns)
        elif mtype in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "MISSION_REQUEST_LIST"):
            if self._for_us(msg.target_system, msg.target_component):
                self._ground_station_setup(msg, mtype)

    def _ground_station_setup(self, msg, mtype: str) -> None:
        """What QGroundControl asks at connect, answered so it completes its set-up.

        One read-only parameter (a vehicle with none leaves QGroundControl's parameter
        download unfinished) and an empty mission, fence and rally list.
        """
        if mtype == "MISSION_REQUEST_LIST":
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            self._send(self._mav.mission_count_encode(src[0], src[1], 0, getattr(msg, "mission_type", 0)))
            return
        if mtype == "PARAM_REQUEST_READ":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
            if msg.param_index not in (-1, 0) or (msg.param_index == -1 and name != PARAM_SYSID):
                return  # unknown parameter: no answer (MAVLink parameter protocol)
        elif mtype == "PARAM_SET":
            self.counts["param_set_refused"] += 1  # read-only: the answer carries the unchanged value
        self._send(self._mav.param_value_encode(PARAM_SYSID.encode(), float(self.settings.system_id), mav2.MAV_PARAM_TYPE_REAL32, 1, 0))

    def _autopilot_version(self) -> None:
        major, minor, patch = (int(x) for x in [*__version__.split("."), "0", "0"][:3])
        sw = (major << 24) | (minor << 16) | (patch << 8) | FIRMWARE_VERSION_TYPE_DEV
        self._send(self._mav.autopilot_version_encode(CAPABILITIES, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0))

    def _for_us(self, target_system: int, target_component: int) -> bool:
        """MAVLink routing: ours or broadcast (0)."""
        s = self.settings
        return target_system in (0, s.system_id) and target_component in (0, s.component_id)

    def _command(self, msg, mtype: str, stamp_ns: int) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.counts["commands_other_target"] += 1
            return
        cmd = int(msg.command)
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        key = (src[0], src[1], cmd)
        now = monotonic()
        confirmation = getattr(msg, "confirmation", 0)
        cached = self._ack_cache.get(key)
        if confirmation > 0 and cached is not None and now - cached[0] <= COMMAND_CACHE_S:
            # A retransmission (our ACK was lost): answer again, do not act twice.
            self._ack(cmd, cached[1], src)
            return
        if (cmd == mav2.MAV_CMD_REQUEST_MESSAGE and msg.param1 == float(mav2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)) or (
            cmd == mav2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
        ):
            self._ack(cmd, mav2.MAV_RESULT_ACCEPTED, src)
            self._autopilot_version()
            return
        if cmd in (CMD_ARM_DISARM, CMD_TAKEOFF):
            self._commands_this_poll += 1
            if self._commands_this_poll > COMMANDS_PER_POLL:
                # A command flood (e.g. arm repeated, each one an arm-time prediction) must not
                # stall the executor: answer "not now" without running the state machine.
                self.counts["commands_rate_limited"] += 1
                self._ack(cmd, mav2.MAV_RESULT_TEMPORARILY_REJECTED, src)
                return
        if cmd == CMD_ARM_DISARM:
            p1 = msg.param1
            if p1 == 1.0:
                name = "arm"
            elif p1 == 0.0:
                name = "abort"
            else:
                self._ack(cmd, mav2.MAV_RESULT_DENIED, src)
                self.counts["commands_refused"] += 1
                self.statustext(mav2.MAV_SEVERITY_WARNING, f"ARM_DISARM refused: param1 {p1!r} is not 0 or 1")
                return
        elif cmd == CMD_TAKEOFF:
            name = "release"
        else:
            self.counts["commands_unsupported"] += 1
            self._ack(cmd, mav2.MAV_RESULT_UNSUPPORTED, src)
            return
        self._own_command, self._own_reported = name, False
        try:
            result = self.context.request(name, "mavlink")
        except Exception as exc:
            result = None
            self._hook_error(f"request({name!r})", exc)
        finally:
            self._own_command = None
        if result is None:
            code = mav2.MAV_RESULT_FAILED
        elif result.accepted:
            code = mav2.MAV_RESULT_ACCEPTED
        elif result.retry_later:
            code = mav2.MAV_RESULT_TEMPORARILY_REJECTED
        else:
            code = mav2.MAV_RESULT_DENIED
        self.counts["commands_accepted" if code == mav2.MAV_RESULT_ACCEPTED else "commands_refused"] += 1
        if len(self._ack_cache) >= ACK_CACHE_MAX:
            self._ack_cache = {k: v for k, v in self._ack_cache.items() if now - v[0] <= COMMAND_CACHE_S}
        self._ack_cache[key] = (now, code)
        self._ack(cmd, code, src)
        if result is None:
            self.statustext(mav2.MAV_SEVERITY_ERROR, f"{name} failed: internal error")
        elif not self._own_reported:  # the node did not echo it through on_command
            self._command_text(name, result)

    def _ack(self, command: int, result: int, target: tuple[int, int]) -> None:
        self._send(self._mav.command_ack_encode(command, result, 0, 0, target[0], target[1]))

    def _command_text(self, command: str, result: CommandResult) -> None:
        """STATUSTEXT of a command: ``Arm: SAFE -> CHARGING``, ``Release refused in SAFE: ...``."""
        msg = result.message.strip()
        if msg.lower().startswith(command.replace("_", " ")) or msg.lower().startswith(command):
            text = msg[:1].upper() + msg[1:]  # the node's messages already name the command
        elif result.accepted:
            text = f"{command.capitalize()}: {msg}" if msg else command.capitalize()
        else:
            text = f"{command.capitalize()} refused: {msg}"
        if result.accepted:
            severity = COMMAND_SEVERITY.get(command, mav2.MAV_SEVERITY_INFO)
        else:
            severity = mav2.MAV_SEVERITY_WARNING
        self.statustext(severity, text)

    # --- misc -------------------------------------------------------------------------------
    def _hook_error(self, where: str, exc: Exception) -> None:
        self.counts["hook_errors"] += 1
        first = where not in self._errors_logged
        self._errors_logged.add(where)
        if first:  # once per place: a repeating error must not flood the log
            self._log("error", f"MAVLink link: error in {where}: {type(exc).__name__}: {exc} (further ones counted)")

    def _log(self, level: str, text: str) -> None:
        logger = self.context.logger
        if logger is None:
            return
        try:
            getattr(logger, level, logger.info)(text)
        except Exception:
            pass


class DisabledLink(TwinObserver):
    """``mavlink.enabled`` false: no socket; diagnostics say so."""

    def __init__(self, context: ObserverContext):
        self._name = f"{context.node_name}: mavlink"

    def diagnostics(self) -> list[DiagnosticEntry]:
        return [DiagnosticEntry(self._name, 0, "disabled (mavlink.enabled false)", {"enabled": "false"})]


def create(values: dict[str, Any], context: ObserverContext) -> TwinObserver:
    """The plug-in entry point: a MavlinkLink from the parameter values (ValueError on a bad one)."""
    settings = MavlinkSettings.from_values(values)
    if not settings.enabled:
        return DisabledLink(context)
    parse_url(settings.url)  # validate before opening anything
    key = signing_key_from_file(settings.signing_key_file) if settings.signing_key_file else None
    return MavlinkLink(settings, context, key)


def severity_name(severity: int) -> str:
    """MAV_SEVERITY name, for logs and docs."""
    return _SEVERITY_NAMES.get(severity, str(severity))
