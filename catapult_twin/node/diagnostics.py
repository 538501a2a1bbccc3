"""/diagnostics: the node's state, config, loop, faults, clock and name, and the observers' own entries (1 Hz)."""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..plugin_api.events import DiagnosticEntry
from .ros_params import NODE_KEYS
from .state_machine import FAULT
from .timing import _stamp


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


class DiagnosticsMixin:
    """The /diagnostics message (a part of ``CatapultNode``).

    Relies on the node for ``_sm``, ``_params``, ``_flat``, ``_pressure``, ``_launch_number``,
    ``_faults``, ``_fault_cause``, ``_fault_cfg``, ``_schedule``, ``_cpu_latency``, ``_observers``,
    ``_hook_errors``, ``_internal_errors``, ``_clock_monitor``, ``_name_check``, ``_time_scale``, and on ``_call``, ``_publish``,
    ``_sim_time``, ``now_ns`` and rclpy's ``Node``.
    """

    def _publish_diagnostics(self) -> None:
        now = self.now_ns()
        name = self.get_fully_qualified_name()
        st = self._sm.state
        p = self._params
        state = DiagnosticStatus(
            name=f"{name}: state",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.ERROR if st == FAULT else DiagnosticStatus.OK,
            message=st,
            values=[
                KeyValue(key="state", value=st),
                KeyValue(key="launch_number", value=str(self._launch_number)),
                KeyValue(key="pressure_gauge", value=_fmt(float(self._pressure - p.environment.ambient_pressure))),
                KeyValue(key="faults", value="; ".join(self._faults) or "none"),
            ],
        )
        cfg = DiagnosticStatus(
            name=f"{name}: config",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.OK,
            message=f"UAV {p.uav.mass:g} kg, charge {p.receiver.charge_pressure_gauge:g} Pa gauge",
            values=[
                KeyValue(key=k, value=_fmt(self._flat[k]))
                for k in ("uav.mass", "receiver.charge_pressure_gauge", "receiver.volume", "trolley.mass", "launcher.elevation_deg")
            ]
            + [KeyValue(key=k.name, value=_fmt(self.get_parameter(k.name).value)) for k in NODE_KEYS],
        )
        s = self._schedule
        p50, p99 = s.lateness_percentiles()
        _, own_p99 = s.lateness_percentiles(own=True)
        hook_errors = sum(self._hook_errors.values())
        loop = DiagnosticStatus(
            name=f"{name}: loop",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.WARN if (s.overruns or s.lost_steps or hook_errors) else DiagnosticStatus.OK,
            message="ok" if not (s.overruns or s.lost_steps) else f"{s.overruns} overruns, {s.lost_steps} lost steps",
            values=[
                KeyValue(key="steps", value=str(s.total_steps)),
                KeyValue(key="overruns", value=str(s.overruns)),
                KeyValue(key="lost_steps", value=str(s.lost_steps)),
                KeyValue(key="lateness_p50_ms", value=_fmt(p50 * 1e3)),
                KeyValue(key="lateness_p99_ms", value=_fmt(p99 * 1e3)),
                KeyValue(key="lateness_max_ms", value=_fmt(s.max_lateness * 1e3)),
                KeyValue(key="own_lateness_p99_ms", value=_fmt(own_p99 * 1e3)),
                KeyValue(key="wake_stalls", value=str(s.wake_stalls)),
                KeyValue(key="wake_stall_max_ms", value=_fmt(s.max_wake_stall * 1e3)),
                KeyValue(key="sleep_cpu_ms", value=_fmt(s.sleep_cpu * 1e3)),
                *(KeyValue(key=f"longest_{part}_ms", value=_fmt(sec * 1e3)) for part, sec in s.longest_work.items()),
                KeyValue(key="cpu_latency", value=self._cpu_latency.status),
                KeyValue(key="observer_errors", value=str(hook_errors)),
                KeyValue(key="internal_errors", value=str(self._internal_errors)),
            ],
        )
        active = self._fault_cfg.active()
        in_fault = st == FAULT
        faults = DiagnosticStatus(
            name=f"{name}: faults",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.ERROR if in_fault else (DiagnosticStatus.WARN if active else DiagnosticStatus.OK),
            message="; ".join([*self._faults, *(text for _, text in active)]) if (in_fault or active) else "no faults",
            values=[KeyValue(key=k, value=text) for k, text in active]
            + [KeyValue(key="cause", value=self._fault_cause or "none")],
        )
        level, message, clock_values = self._clock_monitor.status(self._sim_time(), self._time_scale)
        clock = DiagnosticStatus(
            name=f"{name}: clock",
            hardware_id=self.get_name(),
            level=bytes([level]),
            message=message,
            values=[KeyValue(key=k, value=v) for k, v in clock_values.items()],
        )
        level, message, name_values = self._name_check.status(time.monotonic())
        unique = DiagnosticStatus(
            name=f"{name}: name",
            hardware_id=self.get_name(),
            level=bytes([level]),
            message=message,
            values=[KeyValue(key=k, value=v) for k, v in name_values.items()],
        )
        msg = DiagnosticArray(status=[state, cfg, loop, faults, clock, unique])
        for obs in self._observers:
            entries = self._call(obs, "diagnostics", obs.diagnostics) or []
            msg.status += [_entry(e, self.get_name()) for e in entries]
        msg.header.stamp = _stamp(now)
        self._publish("diagnostics", msg, now)


def _entry(e: DiagnosticEntry, hardware_id: str) -> DiagnosticStatus:
    return DiagnosticStatus(
        name=e.name,
        level=bytes([e.level]),
        message=e.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in e.values.items()],
    )
