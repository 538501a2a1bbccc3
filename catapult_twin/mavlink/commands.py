"""What the link does with what a ground station sends: commands, and QGroundControl's set-up requests.

COMMAND_LONG / COMMAND_INT ARM_DISARM and NAV_TAKEOFF run the node's state machine through
``ObserverContext.request``; each command addressed to us gets a COMMAND_ACK (retransmissions
answered from a cache, a flood rate-limited) and a STATUSTEXT with the node's reason.
PARAM_* and MISSION_REQUEST_LIST get the minimal answers QGroundControl's connect sequence
needs. Documented in msg_docs/mavlink.md ("Messages accepted").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav2

from .. import __version__
from ..plugin_api.events import CommandAnswer, CommandRequest
from .messages import CAPABILITIES, PARAM_SYSID, flight_sw_version
from .settings import MavlinkSettings

#: A retransmitted COMMAND_LONG (confirmation > 0) within this window is answered from the cache, s.
COMMAND_CACHE_S = 3.0
#: Entries of that cache before old ones are pruned.
ACK_CACHE_MAX = 256
#: Most state-machine commands (ARM_DISARM, NAV_TAKEOFF) run per poll(); more are TEMPORARILY_REJECTED.
COMMANDS_PER_POLL = 4

#: Commands from COMMAND_LONG/COMMAND_INT this link maps onto the state machine.
CMD_ARM_DISARM = mav2.MAV_CMD_COMPONENT_ARM_DISARM
CMD_TAKEOFF = mav2.MAV_CMD_NAV_TAKEOFF

#: Severity of the STATUSTEXT of an accepted command (refusals are WARNING).
COMMAND_SEVERITY = {
    "arm": mav2.MAV_SEVERITY_NOTICE,
    "release": mav2.MAV_SEVERITY_NOTICE,
    "abort": mav2.MAV_SEVERITY_WARNING,
    "reset": mav2.MAV_SEVERITY_INFO,
    "clear_fault": mav2.MAV_SEVERITY_INFO,
}

#: Messages handled here (HEARTBEAT is the link's: it is about presence, not a request).
HANDLED = frozenset({"COMMAND_LONG", "COMMAND_INT", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "MISSION_REQUEST_LIST"})


class CommandHandler:
    """Answers the ground station's requests; the link's counters are shared (``counts``)."""

    def __init__(
        self,
        mav: mav2.MAVLink,
        settings: MavlinkSettings,
        request: CommandRequest,
        send: Callable[[Any], None],
        statustext: Callable[[int, str], None],
        counts: dict[str, int],
        hook_error: Callable[[str, Exception], None],
        clock: Callable[[], float],
        telemetry_command: Callable[[int, Any], tuple[int, Callable[[], None] | None] | None] | None = None,
    ):
        #: ``telemetry_command(command, msg)``: the link's stream commands (SET/GET_MESSAGE_INTERVAL,
        #: REQUEST_MESSAGE of a streamed message, GET_HOME_POSITION): (MAV_RESULT, what to send
        #: after the ACK) or None when the command is not one of them.
        self._telemetry_command = telemetry_command
        self._mav = mav
        self._settings = settings
        self._request = request
        self._send = send
        self._statustext = statustext
        self._counts = counts
        self._hook_error = hook_error
        self._clock = clock  #: monotonic s (the retransmission window is wall time, not the node clock)
        self._own_command: str | None = None  # set while our own request() runs
        self._own_reported = False
        self._ack_cache: dict[tuple[int, int, int], tuple[float, int]] = {}
        self._commands_this_poll = 0

    def new_poll(self) -> None:
        """A poll() begins: its command budget (``COMMANDS_PER_POLL``) is full again."""
        self._commands_this_poll = 0

    def handle(self, msg, mtype: str) -> None:
        """Act on one received message of a type in ``HANDLED``."""
        if mtype in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg)
        elif self.for_us(msg.target_system, msg.target_component):
            self._ground_station_setup(msg, mtype)

    def on_command(self, command: str, source: str, result: CommandAnswer) -> None:
        """The node's ``on_command``: a command was taken or refused (from any source); say so in a STATUSTEXT."""
        if source == "mavlink" and self._own_command == command:
            self._own_reported = True
        self.command_text(command, result)

    def for_us(self, target_system: int, target_component: int) -> bool:
        """MAVLink routing: ours or broadcast (0)."""
        s = self._settings
        return target_system in (0, s.system_id) and target_component in (0, s.component_id)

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
            self._counts["param_set_refused"] += 1  # read-only: the answer carries the unchanged value
        self._send(self._mav.param_value_encode(PARAM_SYSID.encode(), float(self._settings.system_id), mav2.MAV_PARAM_TYPE_REAL32, 1, 0))

    def _autopilot_version(self) -> None:
        sw = flight_sw_version(__version__)
        self._send(self._mav.autopilot_version_encode(CAPABILITIES, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0))

    def _command(self, msg) -> None:
        counts = self._counts
        if not self.for_us(msg.target_system, msg.target_component):
            counts["commands_other_target"] += 1
            return
        cmd = int(msg.command)
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        key = (src[0], src[1], cmd)
        now = self._clock()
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
        answer = self._telemetry_command(cmd, msg) if self._telemetry_command is not None else None
        if answer is not None:
            code, then = answer
            self._ack(cmd, code, src)
            if then is not None:
                then()
            return
        if cmd in (CMD_ARM_DISARM, CMD_TAKEOFF):
            self._commands_this_poll += 1
            if self._commands_this_poll > COMMANDS_PER_POLL:
                # A command flood (e.g. arm repeated, each one an arm-time prediction) must not
                # stall the executor: answer "not now" without running the state machine.
                counts["commands_rate_limited"] += 1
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
                counts["commands_refused"] += 1
                self._statustext(mav2.MAV_SEVERITY_WARNING, f"ARM_DISARM refused: param1 {p1!r} is not 0 or 1")
                return
        elif cmd == CMD_TAKEOFF:
            name = "release"
        else:
            counts["commands_unsupported"] += 1
            self._ack(cmd, mav2.MAV_RESULT_UNSUPPORTED, src)
            return
        self._run(name, cmd, src, key, now)

    def _run(self, name: str, cmd: int, src: tuple[int, int], key: tuple[int, int, int], now: float) -> None:
        """Run state-machine command ``name`` for ``src``: ACK (cached for retransmissions), then its STATUSTEXT."""
        self._own_command, self._own_reported = name, False
        try:
            result = self._request(name, "mavlink")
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
        self._counts["commands_accepted" if code == mav2.MAV_RESULT_ACCEPTED else "commands_refused"] += 1
        if len(self._ack_cache) >= ACK_CACHE_MAX:
            self._ack_cache = {k: v for k, v in self._ack_cache.items() if now - v[0] <= COMMAND_CACHE_S}
        self._ack_cache[key] = (now, code)
        self._ack(cmd, code, src)
        if result is None:
            self._statustext(mav2.MAV_SEVERITY_ERROR, f"{name} failed: internal error")
        elif not self._own_reported:  # the node did not echo it through on_command
            self.command_text(name, result)

    def _ack(self, command: int, result: int, target: tuple[int, int]) -> None:
        self._send(self._mav.command_ack_encode(command, result, 0, 0, target[0], target[1]))

    def command_text(self, command: str, result: CommandAnswer) -> None:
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
        self._statustext(severity, text)
