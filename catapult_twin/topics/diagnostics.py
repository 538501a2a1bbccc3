"""``/diagnostics`` (1 Hz): the twin's state, configuration, loop, faults, and what the driver adds.

The core's four statuses come from the ``Twin``; the driver adds its own (the ROS node: the
clock and the name check) and the observers' entries. Every status is named
``"<fully qualified node name>: <what>"`` (msg_docs/topics.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..plugin_api.events import DiagnosticEntry
from ..twin.keys import NODE_KEYS
from ..twin.state_machine import FAULT
from .frames import stamp
from .outlet import fmt

if TYPE_CHECKING:
    from ..twin.core import Twin

#: The configuration keys shown in the config status besides the node keys.
CONFIG_KEYS = ("uav.mass", "receiver.charge_pressure_gauge", "receiver.volume", "trolley.mass", "launcher.elevation_deg")


def status(name: str, hardware_id: str, level: int | bytes, message: str, values: dict[str, str]) -> DiagnosticStatus:
    """One DiagnosticStatus from plain values."""
    lv = level if isinstance(level, bytes) else bytes([level])
    return DiagnosticStatus(
        name=name, hardware_id=hardware_id, level=lv, message=message, values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    )


def entry_status(e: DiagnosticEntry, hardware_id: str) -> DiagnosticStatus:
    """An observer's ``DiagnosticEntry`` as a status."""
    return status(e.name, hardware_id, e.level, e.message, e.values)


def twin_statuses(twin: Twin, fqn: str, node_name: str, cpu_latency: str, internal_errors: int) -> list[DiagnosticStatus]:
    """The core's statuses: state, config, loop, faults."""
    st = twin.state
    p = twin.params
    ok, warn, error = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
    state = status(
        f"{fqn}: state", node_name, error if st == FAULT else ok, st,
        {
            "state": st,
            "launch_number": str(twin.launch_number),
            "pressure_gauge": fmt(float(twin.pressure - p.environment.ambient_pressure)),
            "faults": "; ".join(twin.faults) or "none",
        },
    )
    cfg = status(
        f"{fqn}: config", node_name, ok, f"UAV {p.uav.mass:g} kg, charge {p.receiver.charge_pressure_gauge:g} Pa gauge",
        {**{k: fmt(twin.value(k)) for k in CONFIG_KEYS}, **{k.name: fmt(twin.value(k.name)) for k in NODE_KEYS}},
    )
    s = twin.schedule
    p50, p99 = s.lateness_percentiles()
    _, own_p99 = s.lateness_percentiles(own=True)
    hook_errors = sum(twin.hook_errors.values())
    loop = status(
        f"{fqn}: loop", node_name, warn if (s.overruns or s.lost_steps or hook_errors) else ok,
        "ok" if not (s.overruns or s.lost_steps) else f"{s.overruns} overruns, {s.lost_steps} lost steps",
        {
            "steps": str(s.total_steps),
            "overruns": str(s.overruns),
            "lost_steps": str(s.lost_steps),
            "lateness_p50_ms": fmt(p50 * 1e3),
            "lateness_p99_ms": fmt(p99 * 1e3),
            "lateness_max_ms": fmt(s.max_lateness * 1e3),
            "own_lateness_p99_ms": fmt(own_p99 * 1e3),
            "wake_stalls": str(s.wake_stalls),
            "wake_stall_max_ms": fmt(s.max_wake_stall * 1e3),
            "sleep_cpu_ms": fmt(s.sleep_cpu * 1e3),
            **{f"longest_{part}_ms": fmt(sec * 1e3) for part, sec in s.longest_work.items()},
            "cpu_latency": cpu_latency,
            "observer_errors": str(hook_errors),
            "internal_errors": str(internal_errors),
        },
    )
    active = twin.faults_cfg.active()
    in_fault = st == FAULT
    faults = status(
        f"{fqn}: faults", node_name, error if in_fault else (warn if active else ok),
        "; ".join([*twin.faults, *(text for _, text in active)]) if (in_fault or active) else "no faults",
        {**dict(active), "cause": twin.fault_cause or "none"},
    )
    return [state, cfg, loop, faults]


def diagnostics_array(twin: Twin, statuses: list[DiagnosticStatus], node_name: str, stamp_ns: int) -> DiagnosticArray:
    """``statuses`` and every observer's entries, stamped ``stamp_ns``."""
    msg = DiagnosticArray(status=list(statuses))
    for obs in twin.observers:
        entries = twin.call(obs, "diagnostics", obs.diagnostics) or []
        msg.status += [entry_status(e, node_name) for e in entries]
    msg.header.stamp = stamp(stamp_ns)
    return msg
