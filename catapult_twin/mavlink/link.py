"""MAVLink 2 link: the twin plays the UAV's autopilot for a ground station (msg_docs/mavlink.md).

A node plug-in (``plugin_api/observers.py``): ``PARAMETERS`` and ``create(values, context)``.
The ``MavlinkLink`` observer speaks like a fixed-wing autopilot sitting on a catapult:
HEARTBEAT and EXTENDED_SYS_STATE at 1 Hz, VFR_HUD at ``mavlink.vfr_hud_rate`` from
release until settled, the takeoff-speed event (NAMED_VALUE_FLOAT ``LAUNCH_SPD`` +
STATUSTEXT) once at separation, STATUSTEXT for commands and faults, and it takes
COMMAND_LONG ARM_DISARM / NAV_TAKEOFF into the node's state machine. Every message is
listed in ``msg_docs/mavlink.md``.

Never blocks the node: reads are non-blocking and bounded per ``poll()`` (a flood at the
port costs at most ``READ_BUDGET_S`` per call), sends never raise out of a hook, and an
endpoint that is not there is retried with exponential backoff while the twin simulates on.

The codec is pymavlink's MAVLink 2 ``common`` dialect module used directly (the wire
version is then 2.0 whatever ``MAVLINK20`` says). Around this module: ``settings`` (the
parameters), ``messages`` (what is sent), ``commands`` (what is received), ``signing``,
``health`` (reconnect, presence, diagnostics) and ``transport``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav2

from ..model import CatapultParams, LaunchResult, Sample, Separation
from ..model.results import speed_margin
from ..plugin_api.events import BRAKING, LAUNCHED, SAFE, CommandAnswer, DiagnosticEntry, TwinObserver, VehicleState
from ..plugin_api.observers import ObserverContext
from .commands import CommandHandler
from .health import SIGNING_WARN_WINDOW_S, Backoff, GcsPresence, RecentEvents, link_level
from .messages import (
    GROUND_STATES,
    HEARTBEAT_PERIOD_NS,
    MAV_AUTOPILOT,
    MAV_TYPE,
    MAVLINK_VERSION,
    boot_ms,
    heartbeat_fields,
    hud_values,
    launch_text,
    propeller_thrust,
    schedule,
    severity_name,
    statustext_chunks,
)
from .receive import Receiver
from .settings import PARAMETERS, MavlinkSettings
from .signing import enable_signing, follow_wall_clock, signing_key_from_file, signing_timestamp_now
from .streams import ENCODERS, HOME_POSITION, STREAM_ORDER, VFR_HUD, Streams
from .transport import Endpoint, Transport, monotonic, open_transport, parse_url

#: Messages MAV_CMD_REQUEST_MESSAGE sends once (AUTOPILOT_VERSION is the command handler's).
REQUESTABLE = frozenset({*ENCODERS, VFR_HUD, mav2.MAVLINK_MSG_ID_HEARTBEAT, mav2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE})

__all__ = ["PARAMETERS", "DisabledLink", "MavlinkLink", "MavlinkSettings", "create", "severity_name", "signing_timestamp_now"]

#: The link's counters, reported in its diagnostics (msg_docs/mavlink.md, "Link health").
COUNTERS = (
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


class _Sink:
    """The codec's ``file``: hands each packed frame to the current transport."""

    def __init__(self, link: MavlinkLink):
        self._link = link

    def write(self, buf: bytes) -> None:
        self._link._write_frame(buf)


class MavlinkLink(TwinObserver):
    """The twin's MAVLink 2 autopilot link (see module docstring and msg_docs/mavlink.md).

    ``clock`` is the wall clock of reconnects, presence and the command cache (monotonic s).
    """

    def __init__(
        self, settings: MavlinkSettings, context: ObserverContext, key: bytes | None = None, clock: Callable[[], float] = monotonic
    ):
        self.settings = settings
        self.context = context
        self.endpoint: Endpoint = parse_url(settings.url)
        self._key = key
        self._clock = clock
        mav = mav2.MAVLink(_Sink(self), srcSystem=settings.system_id, srcComponent=settings.component_id)
        mav.robust_parsing = True  # bad bytes become BAD_DATA messages, never exceptions
        if key is not None:
            enable_signing(mav, key)
        self._mav = mav
        # transport and reconnect
        self._transport: Transport | None = None
        self._backoff = Backoff(clock)
        self._opens = 0
        self._link_error = ""
        # twin state as the ground station sees it
        self._state = SAFE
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
        self._statustext_id = 0
        # the aircraft (on_vehicle) and its telemetry streams
        self._vehicle: VehicleState | None = None
        self._streams = Streams()
        # counters for diagnostics
        self.counts: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self._errors_logged: set[str] = set()
        self._gcs = GcsPresence(clock)
        self._rejections = RecentEvents(clock, SIGNING_WARN_WINDOW_S)
        self._commands = CommandHandler(mav, settings, context.request, self._send, self.statustext, self.counts, self._hook_error, clock,
            telemetry_command=self._telemetry_command,
        )
        self._receiver = Receiver(
            mav, self.counts, self._gcs, self._commands, self._hook_error, self._rejections,
            on_frame=lambda frame: self._record("received", frame),
        )
        self._try_open()

    # --- transport ------------------------------------------------------------------------
    def _try_open(self) -> None:
        if not self._backoff.due():
            return
        try:
            self._transport = open_transport(self.endpoint, self.settings.system_id, self.settings.component_id, self._clock)
        except Exception as exc:  # OSError (refused, in use), ImportError (no pyserial), SerialException
            self._transport = None
            self._schedule_retry(f"{type(exc).__name__}: {exc}")
            return
        self._opens += 1

    def _schedule_retry(self, why: str) -> None:
        if why != self._link_error:
            self._log("warn", f"MAVLink {self.endpoint.url}: {why}; retrying with backoff")
        self._link_error = why
        self._backoff.failed()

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
            self._schedule_retry(why)
        elif t.connected and self._backoff.reset():  # a good connection resets the backoff
            if self._link_error:
                self._log("info", f"MAVLink {self.endpoint.url}: connected")
            self._link_error = ""

    def _write_frame(self, buf: bytes) -> None:
        t = self._transport
        if t is None:
            self.counts["dropped_link_down"] += 1
            return
        frame = bytes(buf)
        t.write(frame)
        self._record("sent", frame)

    def _record(self, direction: str, frame: bytes) -> None:
        """Hand a raw frame to the node's observers (the launch log's MAVLink record); never raises."""
        try:
            self.context.mavlink_frame(direction, frame, self.context.now_ns())
        except Exception as exc:
            self._hook_error("recording a frame", exc)

    # --- sending ---------------------------------------------------------------------------
    def _send(self, msg) -> None:
        """Pack (signed if keyed) and send; never raises."""
        try:
            if self._key is not None:
                follow_wall_clock(self._mav)
            self._mav.send(msg)
            self.counts["sent"] += 1
        except Exception as exc:
            self.counts["send_errors"] += 1
            self._link_error = f"send: {type(exc).__name__}: {exc}"

    def _boot_ms(self, stamp_ns: int) -> int:
        return boot_ms(stamp_ns, self.context.boot_ns)

    def _heartbeat(self, status: int | None = None) -> None:
        base_mode, custom_mode, system_status = heartbeat_fields(self._state, status)
        self._send(self._mav.heartbeat_encode(MAV_TYPE, MAV_AUTOPILOT, base_mode, custom_mode, system_status, MAVLINK_VERSION))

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

    def _hud(self, sample: Sample | None, stamp_ns: int, at_release: bool = False) -> None:
        speed, throttle, alt, climb = hud_values(self._params, self._separation, self._separation_ns, sample, stamp_ns, at_release)
        ground, heading = speed, 0
        v = self._vehicle
        if v is not None:  # the twin tells where the aircraft is: the HUD follows it (MSL altitude, heading)
            speed, ground, alt, climb, heading = v.airspeed, v.groundspeed, v.alt_msl_m, v.climb_rate, int(v.heading_deg) % 360
            p = self._params
            if v.in_air and p is not None and p.static_thrust > 0.0:
                throttle = max(0, min(100, round(100.0 * propeller_thrust(p, v.airspeed) / p.static_thrust)))
        self._send(self._mav.vfr_hud_encode(speed, ground, heading, throttle, alt, climb))

    # --- the aircraft's telemetry ------------------------------------------------------------
    def _telemetry(self, msg_id: int, stamp_ns: int) -> None:
        """Send one position/health message of the current vehicle state."""
        if msg_id == VFR_HUD:
            self._hud(self._last_sample, stamp_ns)
            return
        ms = self._boot_ms(stamp_ns)
        us = max(0, stamp_ns - self.context.boot_ns) // 1000
        self._send(ENCODERS[msg_id](self._mav, self._vehicle, ms, us))

    def _send_streams(self, stamp_ns: int) -> None:
        v = self._vehicle
        if v is None:
            return  # the twin has not said where the aircraft is: no position to send
        for msg_id in STREAM_ORDER:
            if msg_id == VFR_HUD and (self._hud_active or not v.in_air):
                continue  # the launch's HUD, or the 1 Hz ground HUD with the heartbeat
            if self._streams.due(msg_id, stamp_ns):
                self._telemetry(msg_id, stamp_ns)

    def _landed_by_flight(self) -> bool:
        """True when the twin says the UAV came down after its flight (vehicle phase on_ground)."""
        v = self._vehicle
        return v is not None and v.phase == "on_ground"

    def _telemetry_command(self, cmd: int, msg) -> tuple[int, Callable[[], None] | None] | None:
        """The stream commands (msg_docs/mavlink.md "Telemetry streams"); None for any other."""
        stamp_ns = self.context.now_ns()
        if cmd == mav2.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._streams.set_interval(int(msg.param1), float(msg.param2)), None
        if cmd == mav2.MAV_CMD_GET_MESSAGE_INTERVAL:
            mid = int(msg.param1)
            return mav2.MAV_RESULT_ACCEPTED, lambda: self._send(self._mav.message_interval_encode(mid, self._streams.interval_us(mid)))
        if cmd == mav2.MAV_CMD_GET_HOME_POSITION:
            mid = HOME_POSITION
        elif cmd == mav2.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) in REQUESTABLE:
            mid = int(msg.param1)
        else:
            return None
        if mid == mav2.MAVLINK_MSG_ID_HEARTBEAT:
            return mav2.MAV_RESULT_ACCEPTED, self._heartbeat
        if mid == mav2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return mav2.MAV_RESULT_ACCEPTED, self._extended_sys_state
        if self._vehicle is None and mid != VFR_HUD:
            return mav2.MAV_RESULT_TEMPORARILY_REJECTED, None  # no position known yet
        return mav2.MAV_RESULT_ACCEPTED, lambda: self._telemetry(mid, stamp_ns)

    # --- TwinObserver hooks ----------------------------------------------------------------
    def on_state(self, state: str, previous: str, reason: str, stamp_ns: int) -> None:
        try:
            self._state = state
            if state in GROUND_STATES:
                self._separation = None
                self._set_landed(mav2.MAV_LANDED_STATE_ON_GROUND)
            elif state == "LAUNCHING":
                self._set_landed(mav2.MAV_LANDED_STATE_TAKEOFF)
            elif state in (BRAKING, LAUNCHED) and not self._landed_by_flight():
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
            self._hud(None, stamp_ns, at_release=True)  # at rest, full static thrust: throttle 100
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
            due, self._next_hud_ns = schedule(self._next_hud_ns, stamp_ns, self._hud_period_ns)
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
            lift_off = self._params.lift_off_speed if self._params is not None else math.nan
            self.statustext(mav2.MAV_SEVERITY_NOTICE, launch_text(separation.v, peak_accel_g, speed_margin(separation.v, lift_off)))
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

    def on_vehicle(self, vehicle: VehicleState, stamp_ns: int) -> None:
        self._vehicle = vehicle  # at the physics rate: store only; poll() sends

    def on_command(self, command: str, source: str, result: CommandAnswer, stamp_ns: int) -> None:
        try:
            self._commands.on_command(command, source, result)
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
            if self._transport is not None:
                self._receiver.read(self._transport)
            due, self._next_periodic_ns = schedule(self._next_periodic_ns, stamp_ns, HEARTBEAT_PERIOD_NS)
            if due:
                self._heartbeat()
                self._extended_sys_state()
                v = self._vehicle
                if not self._hud_active and (v is None or not v.in_air):
                    self._hud(None, stamp_ns)  # on the ground / settled: 1 Hz, so a HUD is never stale
            if self._landed_by_flight():
                self._set_landed(mav2.MAV_LANDED_STATE_ON_GROUND)  # the climb-out ended on the ground
            self._send_streams(stamp_ns)
        except Exception as exc:
            self._hook_error("poll", exc)

    def diagnostics(self) -> list[DiagnosticEntry]:
        t = self._transport
        c = self.counts
        recent = self._rejections.count()
        level, message = link_level(self.endpoint, t, self._link_error, self._backoff.retry_in(), recent)
        peers = t.peer_count if t is not None else None
        values = {
            "url": self.endpoint.url,
            "system_id": str(self.settings.system_id),
            "component_id": str(self.settings.component_id),
            "signing": "on" if self._key is not None else "off",
            "link_up": str(t is not None and t.connected).lower(),
            "opens": str(self._opens),
            "open_failures": str(self._backoff.failures),
            "last_error": self._link_error or (t.last_error if t is not None else ""),
            **self._gcs.values(),
            "send_drops": str(t.send_drops if t is not None else 0),
            "peers": "" if peers is None else str(peers),
            "peers_timed_out": str(t.peers_timed_out if t is not None else 0),
            "peers_evicted": str(t.peers_evicted if t is not None else 0),
            **{k: str(v) for k, v in c.items()},
            "signing_rejected_recent": str(recent),
        }
        name = f"{self.context.fully_qualified_name}: mavlink"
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
        self._name = f"{context.fully_qualified_name}: mavlink"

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
