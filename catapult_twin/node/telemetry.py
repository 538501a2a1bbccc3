"""Publishing: every message goes out through ``_publish`` (and to the observers as CDR bytes).

The state changes (``~/transitions``), the seven telemetry streams (CDR written straight from the sample, ``telemetry_cdr``; built
only for topics someone listens to, the subscriber counts refreshed on matched events), /clock
when the node is the clock source, the arm-time prediction and the launch report.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rosgraph_msgs.msg import Clock as ClockMsg

from ..log.cdr import serialize_exact
from ..model import RESULT_FIELDS, LaunchResult, Sample
from .diagnostics import _fmt
from .faults import sensor_full_scale
from .state_machine import CHARGING, COMMAND_TABLE, EVENT_TABLE, FAULT, Transition
from .timing import CLOCK_PERIOD, LISTENER_REFRESH, _stamp

RCLError = _rclpy.RCLError

#: Joint names of ~/joint_states.
JOINTS = ("trolley", "piston")
#: Frame ids of the stamped messages.
FRAME_GUIDES = "guides"  # x forward along the guides
FRAME_RECEIVER = "receiver"
FRAME_UAV = "uav"
KELVIN = 273.15  #: 0 degC in K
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
)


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


class TelemetryMixin:
    """Publishing (a part of ``CatapultNode``).

    Sets ``_listeners``, ``_listeners_due``, ``_matched_counted``, ``_last_clock_ns``. Relies on the
    node for ``_pubs``, ``_topic_names``, ``_telemetry_layouts``, ``_hooked``, ``_matched_events``,
    ``_params``, ``_stepper``, ``_schedule``, ``_sensor``, ``_pressure``, ``_charge``, ``_charge_start_ns``, ``_sm``, ``_temperature``,
    ``_launch_number``, ``_transitions`` (count), ``_max_accel_g``, ``_min_speed_margin``, ``_min_launch_speed``, ``_time_scale``, ``_running``, and
    on ``_notify``, ``now_ns`` and rclpy's ``Node``.
    """

    def _publish(self, key: str, msg, stamp_ns: int, to_dds: bool = True) -> None:
        """Publish an rclpy message or its CDR bytes; the observers get the bytes."""
        try:
            if to_dds:
                self._pubs[key].publish(msg)
        except RCLError:
            if not self.context.ok():  # SIGINT/SIGTERM shut the context down under us: stopping
                self._running = False
                return
            raise
        if self._hooked.get("on_publish"):
            data = msg if isinstance(msg, bytes) else serialize_exact(msg)
            self._notify("on_publish", self._topic_names[key], data, stamp_ns)


    def _publish_clock(self) -> None:
        """/clock, when a CLOCK_PERIOD of wall time has passed (the node is the clock source)."""
        now = self.now_ns()
        if now - self._last_clock_ns >= CLOCK_PERIOD * 1e9 * self._time_scale * 0.9:
            self._last_clock_ns = now
            self._publish("clock", ClockMsg(clock=_stamp(now)), now)


    # --- telemetry ----------------------------------------------------------------------
    def _on_matched(self, info) -> None:
        """A subscriber matched or left a stream topic (executor thread): recount at the next round.
        A counter, not a reset of the due time: a recount under way in the twin thread would
        overwrite that, and one event during it must still bring another recount."""
        self._matched_events += 1

    def _current(self) -> tuple[Sample | None, int]:
        """The sample to publish and its stamp (None at rest before release)."""
        if self._stepper is None:
            return None, self.now_ns()
        if self._schedule.anchor_ns is not None:  # launching or braking: stamped at its physics time
            return self._stepper.sample, self._schedule.step_stamp_ns(self._schedule.steps)
        return self._stepper.sample, self.now_ns()  # launched or fault: the final sample, held

    def _publish_telemetry(self) -> None:
        """One telemetry round: the current sample on the seven stream topics (CDR bytes)."""
        now = time.monotonic()
        if now >= self._listeners_due or self._matched_events != self._matched_counted:  # they change only with discovery
            self._matched_counted = self._matched_events  # read before counting
            # (at shutdown this raises RCLError: the twin thread's loop then stops quietly)
            self._listeners = {key: self._pubs[key].get_subscription_count() for key in self._telemetry_layouts}
            self._listeners_due = now + LISTENER_REFRESH
        sample, stamp_ns = self._current()
        d = sample.d if sample is not None else None
        stream = self._stream
        if d is not None:
            mass = self._params.uav.mass + self._params.trolley.mass if sample.attached else self._params.trolley.mass
            a, a_p, beta = float(d.a), float(d.a_p), float(d.beta)
            stream("joint_states", stamp_ns, float(d.s), float(d.x_p), float(d.v), float(d.v_p), mass * a, float(d.tension))
        else:
            a = a_p = beta = 0.0
            stream("joint_states", stamp_ns, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        env = self._params.environment
        pressure = self._pressure
        if self._charge is not None and self._sm.state == CHARGING:  # the charge at this round's stamp, not at the last tick
            pressure = self._charge.pressure((stamp_ns - self._charge_start_ns) * 1e-9)
        shown = self._sensor.read(float(pressure), sensor_full_scale(env.ambient_pressure, self._params.receiver.max_pressure_gauge))
        if shown is not None:  # dropout: no message at all
            stream("pressure", stamp_ns, float(shown), 0.0)
        stream("temperature", stamp_ns, float(self._temperature - KELVIN), 0.0)
        stream("trolley_accel", stamp_ns, a, 0.0, 0.0, 0.0, 0.0, 0.0)
        stream("piston_accel", stamp_ns, a_p, 0.0, 0.0, 0.0, 0.0, 0.0)
        stream("cable_angle", stamp_ns, beta, math.degrees(beta), 0.0)
        if sample is not None and sample.attached:
            stream("uav_aero", stamp_ns, float(d.thrust - d.drag), float(d.drag), float(d.lift), 0.0, 0.0, 0.0)
        else:
            stream("uav_aero", stamp_ns, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._publish_markers_if_due(sample, stamp_ns)  # markers.py: 30 Hz launching, 1 Hz at rest

    def _stream(self, key: str, stamp_ns: int, *values: float) -> None:
        """Publish one telemetry message from its float fields; nothing is built for a topic
        nobody listens to (no subscriber matched, no observer logging it)."""
        listeners = self._listeners[key]
        if listeners or self._hooked.get("on_publish"):
            data = self._telemetry_layouts[key].encode(stamp_ns, *values)
            self._publish(key, data, stamp_ns, to_dds=listeners > 0)

    def _publish_prediction(self, prediction: LaunchResult, reason: str | None, now: int) -> None:
        status = DiagnosticStatus(
            name=f"{self.get_fully_qualified_name()}: predicted launch",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.OK if reason is None else DiagnosticStatus.ERROR,
            message="arm accepted" if reason is None else f"arm refused: {reason}",
        )
        status.values = [KeyValue(key=k, value=_fmt(getattr(prediction, k))) for k in PREDICTION_KEYS]
        status.values += [
            KeyValue(key="accepted", value="true" if reason is None else "false"),
            KeyValue(key="receiver.charge_pressure_gauge", value=_fmt(self._params.receiver.charge_pressure_gauge)),
            KeyValue(key="uav.max_accel_g", value=_fmt(self._max_accel_g)),
            KeyValue(key="uav.min_speed_margin", value=_fmt(self._min_speed_margin)),
            KeyValue(key="uav.min_launch_speed", value=_fmt(self._min_launch_speed)),
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = _stamp(now)
        self._publish("predicted_launch", msg, now)

    def _publish_transition(self, t: Transition, stamp_ns: int) -> None:
        """One message on ~/transitions per state change (msg_docs/topics.md)."""
        self._transitions += 1
        status = DiagnosticStatus(
            name=f"{self.get_fully_qualified_name()}: transition",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.ERROR if t.state == FAULT else DiagnosticStatus.OK,
            message=f"{t.previous} -> {t.state}: {t.reason}",
        )
        status.values = [
            KeyValue(key="from", value=t.previous),
            KeyValue(key="to", value=t.state),
            KeyValue(key="command", value=transition_cause(t)),
            KeyValue(key="reason", value=t.reason),
            KeyValue(key="sequence", value=str(self._transitions)),
            KeyValue(key="launch_number", value=str(self._launch_number)),
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = _stamp(stamp_ns)
        self._publish("transitions", msg, stamp_ns)

    def _publish_report(self, result: LaunchResult) -> None:
        sep_ns = self._schedule.stamp_ns(self._stepper.separation.t)
        status = DiagnosticStatus(
            name=f"{self.get_fully_qualified_name()}: launch report",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.OK if self._stepper.settled else DiagnosticStatus.WARN,
            message=f"launch {self._launch_number}" + ("" if self._stepper.settled else ": not settled by solver.t_max"),
        )
        # every field generically, from the dataclass itself (not to_dict, which maps inf to
        # None): floats as repr (nan, inf kept), the integer and the outcome text as they are
        status.values = [KeyValue(key=k, value=_fmt(getattr(result, k))) for k in RESULT_FIELDS]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = _stamp(sep_ns)
        self._publish("launch_report", msg, sep_ns)

