"""/diagnostics on the node (1 Hz): the core's statuses, the clock, the name, the observers' entries."""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticStatus

from ..topics.diagnostics import diagnostics_array, status, twin_statuses


def node_diagnostics(node) -> None:
    """Publish /diagnostics of ``node`` (a ``CatapultNode``) at its clock's now."""
    twin, clock = node.twin, node.clock
    now = clock.now_ns()
    fqn, name = node.get_fully_qualified_name(), node.get_name()
    statuses: list[DiagnosticStatus] = twin_statuses(twin, fqn, name, node.thread.cpu_latency.status, node.thread.internal_errors)
    level, message, values = clock.monitor.status(clock.sim_time(), twin.time_scale)
    statuses.append(status(f"{fqn}: clock", name, level, message, values))
    level, message, values = node.name_check.status(time.monotonic())
    statuses.append(status(f"{fqn}: name", name, level, message, values))
    node.publisher.publish("diagnostics", diagnostics_array(twin, statuses, name, now), now)
