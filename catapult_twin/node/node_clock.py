"""The twin's clock on the node: ROS time, so ``use_sim_time`` is honoured, or its own scaled clock.

The loop that drives the core on it is ``twin/realtime.py``'s ``TwinThread``.
"""

from __future__ import annotations

import time

from .sim_clock import ClockMonitor, guard_time_source


class NodeClock:
    """The twin's clock on a node: ROS time (``/clock`` with ``use_sim_time``), or its own scaled clock."""

    def __init__(self, node, time_scale: float):
        self._clock = node.get_clock()
        self.time_scale = time_scale
        self.monitor = ClockMonitor()
        guard_time_source(node, self.monitor)  # a bad /clock is refused, never fatal
        self.monitor.activated(self._clock.ros_time_is_active)
        self._clock_base_ns = self._clock.now().nanoseconds
        self._mono_base_ns = time.monotonic_ns()
        self.boot_ns = self._clock_base_ns

    def sim_time(self) -> bool:
        """The node follows /clock (use_sim_time, and not its own scaled clock)."""
        return self.time_scale == 1.0 and self._clock.ros_time_is_active

    def now_ns(self) -> int:
        """The twin's clock, ns: the node clock (ROS time), or the node's own scaled clock."""
        if self.time_scale == 1.0:
            clock = self._clock
            if clock.ros_time_is_active:  # use_sim_time: /clock
                return clock.now().nanoseconds
            # ROS time without /clock is the system clock (rcutils: CLOCK_REALTIME), read
            # here without building an rclpy Time (a few µs, several times per wake-up)
            return time.time_ns()
        return self._clock_base_ns + int((time.monotonic_ns() - self._mono_base_ns) * self.time_scale)

    def switched(self) -> None:
        """``use_sim_time`` was set: the clock monitor follows."""
        self.monitor.activated(self._clock.ros_time_is_active)
