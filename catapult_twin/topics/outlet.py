"""``TopicOutlet``: the core's outputs as the twin's ROS messages, through a ``Publisher``.

The state (``~/state``), the state changes (``~/transitions``), the seven telemetry streams
(CDR written straight from the sample, ``telemetry_cdr``: built only for topics someone
listens to or an observer logs), ``~/markers`` (30 Hz while the physics runs, 1 Hz at rest,
riding on the telemetry rounds), the launch speed, the arm-time prediction and the launch
report. Message classes only, never rclpy: the ROS node and the MAVLink-only twin publish the
same bytes (msg_docs/topics.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, String

from ..log.cdr import serialize_exact
from ..model import RESULT_FIELDS, LaunchResult, Sample
from ..plugin_api.events import VehicleState
from ..twin import scene
from ..twin.faults import sensor_full_scale
from ..twin.outlet import Outlet
from ..twin.state_machine import CHARGING, COMMAND_TABLE, EVENT_TABLE, FAULT, Transition
from ..twin.timing import CLOCK_PERIOD, next_time
from . import telemetry_cdr
from .frames import FRAME_GUIDES, FRAME_RECEIVER, FRAME_UAV, JOINTS, KELVIN, stamp
from .markers import MARKERS_RATE_AT_REST, MARKERS_RATE_LAUNCHING, encode_markers
from .vehicle import VEHICLE_KEYS, VEHICLE_RATE_HZ, nav_sat_fix, odometry

if TYPE_CHECKING:
    from ..twin.core import Twin

#: Keys of the arm-time prediction shown on ~/predicted_launch (LaunchResult fields known at separation).
PREDICTION_KEYS = (
    "launch_speed",
    "peak_launch_accel_g",
    "separation_time",
    "separation_travel",
    "pressure_at_separation",
    "peak_cable_tension",
    "peak_piston_accel",
    "min_temperature",
    "lift_off_speed",
    "speed_margin",
    "flyout_min_height",
)


def fmt(value: Any) -> str:
    """A value as a diagnostic KeyValue shows it: floats as repr (nan, inf kept), the rest as text."""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def transition_cause(t: Transition) -> str:
    """The command (``arm``, ...), physics event (``charged``, ...) or ``fault`` that made ``t``:
    read from the state machine's tables, where each (from, to) pair has one cause."""
    if t.state == FAULT:
        return "fault"
    for table in (COMMAND_TABLE, EVENT_TABLE):
        for (state, cause), target in table.items():
            if state == t.previous and target == t.state:
                return cause
    return "unknown"


class Publisher:
    """Where the messages go: ``publish(key, msg, stamp_ns, to_dds)`` takes a message object or its
    CDR bytes; ``subscribers(key)`` counts the middleware's subscribers of the topic ``key``
    (0 where there is no middleware). The base class sends nothing; its subclasses set ``twin``
    (the core: its observers get every message) and ``topic_names`` (key -> full name)."""

    twin = None
    topic_names: dict[str, str]
    _last_clock_ns = 0

    def subscribers(self, key: str) -> int:
        """Subscribers of topic ``key`` on the middleware."""
        return 0

    def publish(self, key: str, msg: Any, stamp_ns: int, to_dds: bool = True) -> None:
        """Send ``msg`` on topic ``key`` (to the middleware only when ``to_dds``)."""

    def to_observers(self, key: str, msg: Any, stamp_ns: int) -> None:
        """``on_publish`` of the observers that log: the message's exact CDR bytes under its full name."""
        if self.twin.hooked("on_publish"):
            data = msg if isinstance(msg, bytes) else serialize_exact(msg)
            self.twin.notify("on_publish", self.topic_names[key], data, stamp_ns)

    def publish_clock(self, now_ns: int) -> None:
        """/clock, when ``CLOCK_PERIOD`` of wall time has passed (the twin is the clock source)."""
        if now_ns - self._last_clock_ns >= CLOCK_PERIOD * 1e9 * self.twin.time_scale * 0.9:
            self._last_clock_ns = now_ns
            self.publish("clock", ClockMsg(clock=stamp(now_ns)), now_ns)


class TopicOutlet(Outlet):
    """The core's outlet onto the twin's topics (keys of ``node/ros_interfaces.TOPICS``)."""

    def __init__(
        self,
        publisher: Publisher,
        fully_qualified_name: str,
        node_name: str,
        logging: Callable[[], bool],
        wall_clock: Callable[[], float] = time.monotonic,
    ):
        """``logging()``: an observer records what is published (build even with no subscriber);
        ``wall_clock``: monotonic s, for the markers' wall rate."""
        self.pub = publisher
        self.fqn, self.node_name = fully_qualified_name, node_name
        self._logging = logging
        self._wall = wall_clock
        self._layouts = {
            "joint_states": telemetry_cdr.joint_state("", JOINTS),
            "pressure": telemetry_cdr.fluid_pressure(FRAME_RECEIVER),
            "temperature": telemetry_cdr.temperature(FRAME_RECEIVER),
            "trolley_accel": telemetry_cdr.accel_stamped(FRAME_GUIDES),
            "piston_accel": telemetry_cdr.accel_stamped(FRAME_GUIDES),
            "cable_angle": telemetry_cdr.vector3_stamped(FRAME_GUIDES),
            "uav_aero": telemetry_cdr.wrench_stamped(FRAME_UAV),
        }
        self.stream_keys = (*self._layouts, *VEHICLE_KEYS)
        self._listeners: dict[str, int] = dict.fromkeys(self.stream_keys, 0)
        self._markers_due = -math.inf
        self._markers_stepping = False
        self._vehicle_due = -math.inf

    def refresh_listeners(self) -> None:
        """Recount the streams' subscribers (the node does it on matched events and every 0.1 s)."""
        self._listeners = {key: self.pub.subscribers(key) for key in self.stream_keys}

    def _status(self, what: str, level: bytes, message: str, values: list[KeyValue]) -> DiagnosticStatus:
        return DiagnosticStatus(name=f"{self.fqn}: {what}", hardware_id=self.node_name, level=level, message=message, values=values)

    def _array(self, status: DiagnosticStatus, stamp_ns: int) -> DiagnosticArray:
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp(stamp_ns)
        return msg

    # --- Outlet -------------------------------------------------------------------------
    def state(self, state: str, stamp_ns: int) -> None:
        self.pub.publish("state", String(data=state), stamp_ns)

    def transition(self, t: Transition, sequence: int, launch_number: int, stamp_ns: int) -> None:
        values = [
            KeyValue(key="from", value=t.previous),
            KeyValue(key="to", value=t.state),
            KeyValue(key="command", value=transition_cause(t)),
            KeyValue(key="reason", value=t.reason),
            KeyValue(key="sequence", value=str(sequence)),
            KeyValue(key="launch_number", value=str(launch_number)),
        ]
        level = DiagnosticStatus.ERROR if t.state == FAULT else DiagnosticStatus.OK
        status = self._status("transition", level, f"{t.previous} -> {t.state}: {t.reason}", values)
        self.pub.publish("transitions", self._array(status, stamp_ns), stamp_ns)

    def launch_speed(self, speed: float, stamp_ns: int) -> None:
        self.pub.publish("launch_speed", Float64(data=float(speed)), stamp_ns)

    def prediction(self, twin: Twin, result: LaunchResult, reason: str | None, stamp_ns: int) -> None:
        values = [KeyValue(key=k, value=fmt(getattr(result, k))) for k in PREDICTION_KEYS]
        values += [
            KeyValue(key="accepted", value="true" if reason is None else "false"),
            KeyValue(key="receiver.charge_pressure_gauge", value=fmt(twin.params.receiver.charge_pressure_gauge)),
            *(KeyValue(key=k, value=fmt(float(twin.value(k)))) for k in ("uav.max_accel_g", "uav.min_speed_margin", "uav.min_launch_speed")),
            KeyValue(key="uav.min_flyout_height", value=fmt(twin.limits.min_flyout_height)),
        ]
        level = DiagnosticStatus.OK if reason is None else DiagnosticStatus.ERROR
        status = self._status("predicted launch", level, "arm accepted" if reason is None else f"arm refused: {reason}", values)
        self.pub.publish("predicted_launch", self._array(status, stamp_ns), stamp_ns)

    def report(self, twin: Twin, result: LaunchResult, stamp_ns: int) -> None:
        settled = twin.stepper.settled
        message = f"launch {twin.launch_number}" + ("" if settled else ": not settled by solver.t_max")
        # every field generically, from the dataclass itself (not to_dict, which maps inf to
        # None): floats as repr (nan, inf kept), the integer and the outcome text as they are
        values = [KeyValue(key=k, value=fmt(getattr(result, k))) for k in RESULT_FIELDS]
        status = self._status("launch report", DiagnosticStatus.OK if settled else DiagnosticStatus.WARN, message, values)
        self.pub.publish("launch_report", self._array(status, stamp_ns), stamp_ns)

    def vehicle_due(self) -> bool:
        """A period of ``VEHICLE_RATE_HZ`` is up and someone listens or an observer logs."""
        if self._wall() < self._vehicle_due:
            return False
        return self._logging() or any(self._listeners.get(key, 0) for key in VEHICLE_KEYS)

    def vehicle(self, state: VehicleState, stamp_ns: int) -> None:
        """``~/uav/odometry`` and ``~/uav/fix``: the aircraft in the site frame and on the Earth, at
        ``VEHICLE_RATE_HZ`` of wall time (the first telemetry round after each period)."""
        now = self._wall()
        if now < self._vehicle_due:
            return
        self._vehicle_due = next_time(self._vehicle_due, now, 1.0 / VEHICLE_RATE_HZ) if math.isfinite(self._vehicle_due) else now + 1.0 / VEHICLE_RATE_HZ
        for key, build in (("uav_odometry", odometry), ("uav_fix", nav_sat_fix)):
            listeners = self._listeners.get(key, 0)
            if listeners or self._logging():
                self.pub.publish(key, build(state, stamp_ns), stamp_ns, to_dds=listeners > 0)

    def telemetry(self, twin: Twin, sample: Sample | None, stamp_ns: int) -> None:
        """One telemetry round: the current sample on the seven stream topics (CDR bytes)."""
        d = sample.d if sample is not None else None
        stream = self._stream
        p = twin.params
        if d is not None:
            mass = p.uav.mass + p.trolley.mass if sample.attached else p.trolley.mass
            a, a_p, beta = float(d.a), float(d.a_p), float(d.beta)
            stream("joint_states", stamp_ns, float(d.s), float(d.x_p), float(d.v), float(d.v_p), mass * a, float(d.tension))
        else:
            a = a_p = beta = 0.0
            stream("joint_states", stamp_ns, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        env = p.environment
        pressure = twin.pressure
        rec = twin.launch
        if rec is not None and rec.charge is not None and twin.state == CHARGING:  # the charge at this round's stamp, not at the last tick
            pressure = rec.charge.pressure((stamp_ns - rec.armed_ns) * 1e-9)
        shown = twin.sensor.read(float(pressure), sensor_full_scale(env.ambient_pressure, p.receiver.max_pressure_gauge))
        if shown is not None:  # dropout: no message at all
            stream("pressure", stamp_ns, float(shown), 0.0)
        stream("temperature", stamp_ns, float(twin.temperature - KELVIN), 0.0)
        stream("trolley_accel", stamp_ns, a, 0.0, 0.0, 0.0, 0.0, 0.0)
        stream("piston_accel", stamp_ns, a_p, 0.0, 0.0, 0.0, 0.0, 0.0)
        stream("cable_angle", stamp_ns, beta, math.degrees(beta), 0.0)
        if sample is not None and sample.attached:
            stream("uav_aero", stamp_ns, float(d.thrust - d.drag), float(d.drag), float(d.lift), 0.0, 0.0, 0.0)
        else:
            stream("uav_aero", stamp_ns, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._markers_if_due(twin, sample, stamp_ns)

    def _stream(self, key: str, stamp_ns: int, *values: float) -> None:
        """One telemetry message from its float fields; nothing is built for a topic nobody
        listens to (no subscriber matched, no observer logging it)."""
        listeners = self._listeners[key]
        if listeners or self._logging():
            self.pub.publish(key, self._layouts[key].encode(stamp_ns, *values), stamp_ns, to_dds=listeners > 0)

    def _markers_if_due(self, twin: Twin, sample: Sample | None, stamp_ns: int) -> None:
        """At a telemetry round: the markers, when their period (30 Hz launching, 1 Hz at rest) is
        up, and at once when the physics starts or ends (the picture follows the release)."""
        now = self._wall()
        stepping = twin.stepping
        if now < self._markers_due and stepping == self._markers_stepping:
            return
        period = 1.0 / (MARKERS_RATE_LAUNCHING if stepping else MARKERS_RATE_AT_REST)
        switched = stepping != self._markers_stepping or not math.isfinite(self._markers_due)
        self._markers_due = now + period if switched else next_time(self._markers_due, now, period)
        self._markers_stepping = stepping
        listeners = self.pub.subscribers("markers")
        if not listeners and not self._logging():
            return
        stepper = twin.stepper
        params = twin.launch.params if stepper is not None else twin.params
        if sample is None:
            shapes = scene.scene(params, 0.0, 0.0, 0.0)
        else:
            d = sample.d
            travel = scene.uav_travel(float(d.s), float(sample.t), stepper.separation if stepper is not None else None)
            lift = 0.0
            flight = getattr(getattr(twin, "aircraft", None), "vehicle", None)
            flight = flight.flight if flight is not None and not sample.attached else None
            if travel is not None and flight is not None:  # the climb-out: drawn where the UAV flies
                travel, lift = scene.flight_in_guides(float(flight.x), float(flight.h), math.radians(params.launcher.elevation_deg))
            shapes = scene.scene(params, float(d.s), float(d.x_p), travel, lift)
        self.pub.publish("markers", encode_markers(shapes, stamp_ns), stamp_ns, to_dds=listeners > 0)
