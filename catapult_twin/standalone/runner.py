"""The MAVLink-only twin: the core in real time with its plug-ins, and no ROS graph at all.

The same ``Twin`` as the node's, driven by the same real-time loop (``twin.realtime.TwinThread``)
on a clock of its own: ROS time's convention (the system clock, ns since the epoch) at
``time_scale`` 1, or a scaled clock from the start's system time otherwise. The plug-ins (the
MAVLink link and the MCAP launch log) are loaded by name as the node loads them, and every
topic the node would publish goes to them as the same CDR bytes under the same names and QoS
(``topics/``): a ground station sees the same MAVLink, and the logs open in
``catapult-twin report`` and ``replay``. A command from a ground station runs in the loop's own
thread (the plug-ins are polled there), so nothing is handed between threads.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

from ..plugin_api import observers as plugins
from ..plugin_api.events import CommandAnswer
from ..topics.diagnostics import diagnostics_array, twin_statuses
from ..topics.outlet import Publisher, TopicOutlet
from ..topics.table import CLOCK_TOPIC, TOPICS, resolve
from ..twin.core import Twin
from ..twin.cpu_latency import CpuLatencyRequest
from ..twin.injected_stall import InjectedStall
from ..twin.realtime import TwinThread


class StderrLog:
    """Log lines as the ROS node prints them: ``[LEVEL] [unix time] [name]: text`` on stderr."""

    def __init__(self, name: str, stream=None):
        self.name = name
        self._stream = stream

    def _line(self, level: str, text: str) -> None:
        print(f"[{level}] [{time.time():.9f}] [{self.name}]: {text}", file=self._stream or sys.stderr, flush=True)

    def debug(self, text: str) -> None:
        """A DEBUG line (not printed)."""

    def info(self, text: str) -> None:
        """An INFO line."""
        self._line("INFO", text)

    def warning(self, text: str) -> None:
        """A WARN line."""
        self._line("WARN", text)

    warn = warning  # rclpy's loggers have both names; the plug-ins use either

    def error(self, text: str) -> None:
        """An ERROR line."""
        self._line("ERROR", text)


class StandaloneClock:
    """The twin's clock without ROS: the system clock, or a scaled clock from the start (ns)."""

    def __init__(self, time_scale: float = 1.0):
        self.time_scale = time_scale
        self.boot_ns = time.time_ns()
        self._mono_base_ns = time.monotonic_ns()

    def now_ns(self) -> int:
        """ns since the epoch (scaled from the start when ``time_scale != 1``)."""
        if self.time_scale == 1.0:
            return time.time_ns()
        return self.boot_ns + int((time.monotonic_ns() - self._mono_base_ns) * self.time_scale)


class ObserverPublisher(Publisher):
    """Every message to the observers (``on_publish``) under the node's topic names; no middleware."""

    def __init__(self, twin: Twin, node_name: str, namespace: str = "/"):
        self.twin = twin
        self.clock_source = twin.time_scale != 1.0
        topics = [*TOPICS, CLOCK_TOPIC] if self.clock_source else list(TOPICS)
        self.topics = {t.key: t for t in topics}
        self.topic_names = {t.key: resolve(t.name, node_name, namespace) for t in topics}

    def advertise(self) -> None:
        """``on_advertise`` of every topic (the launch log creates its channels)."""
        for key, topic in self.topics.items():
            self.twin.notify("on_advertise", self.topic_names[key], topic.type_name, topic.qos)

    def refresh_if_due(self) -> None:
        """Nothing to count: no middleware."""

    def publish(self, key: str, msg: Any, stamp_ns: int, to_dds: bool = True) -> None:
        self.to_observers(key, msg, stamp_ns)


class StandaloneTwin:
    """A twin with its plug-ins on a wall clock: ``start()``, then ``request`` / ``stop()``."""

    def __init__(self, values: dict[str, Any], plugin_specs: dict, node_name: str = "catapult", log=None):
        """``values``: validated key -> value (``params_file.configuration``), plug-in keys included.
        ConfigError / FaultError on a set the core refuses."""
        self.log = log or StderrLog(node_name)
        time_scale = float(values.get("time_scale", 1.0))
        twin_values = {k: v for k, v in values.items() if k not in plugin_specs}
        self.twin = Twin(twin_values, log=self.log, time_scale=time_scale)
        self.clock = StandaloneClock(time_scale)
        self.fqn = f"/{node_name}"
        self.node_name = node_name
        self.publisher = ObserverPublisher(self.twin, node_name)
        self.outlet = TopicOutlet(self.publisher, self.fqn, node_name, lambda: self.twin.hooked("on_publish"))
        self.twin.out = self.outlet
        self._running = False
        self.thread = TwinThread(
            self.twin, self.clock, self.publisher, lambda: self._running, self.log,
            name_check=lambda now: None, diagnostics=self._diagnostics,
            stall=InjectedStall(), cpu_latency=CpuLatencyRequest(int(self.twin.value("cpu_latency_limit_us"))),
            realtime_priority=int(self.twin.value("realtime_priority")),
        )
        plugin_values = {name: values.get(name, spec.default) for name, spec in plugin_specs.items()}
        context = plugins.ObserverContext(
            node_name=node_name, namespace="/", boot_ns=self.clock.boot_ns, now_ns=self.clock.now_ns,
            request=self.request, logger=self.log, mavlink_frame=self._mavlink_frame,
        )
        self.twin.set_observers(plugins.create_observers(plugin_values, context))
        self.publisher.advertise()
        self.outlet.state(self.twin.state, self.clock.now_ns())
        p = self.twin.params
        self.log.info(
            f"{self.fqn} ready (no ROS): SAFE, charge {p.receiver.charge_pressure_gauge:g} Pa gauge, "
            f"UAV {p.uav.mass:g} kg, dt {self.twin.physics_dt:g} s, time_scale {time_scale:g}"
        )

    def _mavlink_frame(self, direction: str, data: bytes, stamp_ns: int) -> None:
        self.twin.notify("on_mavlink_frame", direction, data, stamp_ns)

    def _diagnostics(self) -> None:
        now = self.clock.now_ns()
        statuses = twin_statuses(self.twin, self.fqn, self.node_name, self.thread.cpu_latency.status, self.thread.internal_errors)
        self.publisher.publish("diagnostics", diagnostics_array(self.twin, statuses, self.node_name, now), now)

    def request(self, command: str, source: str) -> CommandAnswer:
        """A command through the core, from any thread (handed to the loop's thread)."""
        return self.thread.run(lambda: self.twin.command(command, source, self.clock.now_ns()))

    def start(self) -> None:
        """Start the real-time loop in its thread."""
        self._running = True
        self.thread.start()

    def stop(self, reason: str = "shutdown") -> None:
        """Stop the loop, end a launch still open (``reason``), close the plug-ins (flush the log)."""
        self._running = False
        self.thread.stop()
        self.twin.close(reason, self.clock.now_ns())
        self.thread.cpu_latency.close()

    def wait(self, should_stop, period: float = 0.05) -> None:
        """Block until ``should_stop()`` (polled every ``period`` s) or the loop's thread ended."""
        done = threading.Event()
        while not should_stop() and self.thread.thread is not None and self.thread.thread.is_alive():
            done.wait(period)
