"""The ``catapult`` ROS 2 node: the core (``twin.Twin``) in real time, with ROS around it.

The node does only ROS work: parameters to the core's configuration (``parameters.py``),
services to commands (``commands.py``), the twin thread calling the core on the node clock
(``twin/realtime.py``, on ``node_clock.py``), publishing what the core produced (``telemetry.py``, messages from
``topics/``), /diagnostics (``diagnostics.py``), the /clock door (``sim_clock.py``) and the
name check (``name_check.py``). Each part is an object that receives what it uses.

Timing: the twin runs in its own thread, the *twin thread*, not in rclpy timers (a 1 kHz rclpy
timer costs ~22 % of a core on its own and drifts). While launching the thread wakes every
``loop_period`` wall seconds (2 ms by default: each wake-up from sleep costs CPU, most on a
virtual machine, whose idle vCPUs halt; from release until the physics ends the node therefore
asks the kernel to keep CPUs out of idle states, ``twin/cpu_latency.py``), reads the node clock
(ROS time, so ``use_sim_time`` is honoured; or the node's own scaled clock when
``time_scale != 1``) and runs every physics step due since release (``twin/step_schedule.py``);
it never runs a step before it is due. While launching, telemetry goes out on the physics grid:
the sample of every step whose time crosses a ``1 / publish_rate`` boundary, so the stamps are
evenly spaced and no wake-up of its own is needed; otherwise at ``publish_rate`` of wall time.
Observers are polled at 100 Hz and /diagnostics at 1 Hz from the same thread, at the first
wake-up after they are due (while launching: the physics wake-ups; otherwise the telemetry
ones, which at 200 Hz also carry the charge updates: 200 wake-ups a second at rest, not 400).
Samples are stamped at their physics time: release stamp + sample time. Telemetry is
published as CDR bytes written straight from the sample (``topics/telemetry_cdr.py``).

Threads: the executor thread only answers services and parameter requests (and takes /clock,
through the door of ``sim_clock.py``); it hands them to the twin thread (``TwinThread.run``)
and waits for the answer, so the core, the physics and every observer hook run in the twin
thread alone, never concurrently. A request the twin thread has not taken within
``timing.JOB_TIMEOUT`` is withdrawn and never runs; one it took is answered with its outcome.

Interfaces: ``ros_interfaces.py`` (names, types, QoS), documented in ``msg_docs/``.
"""

from __future__ import annotations

import os
import socket
import time

from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from ..model.config import ConfigError
from ..plugin_api import observers as plugins
from ..topics.outlet import TopicOutlet
from ..twin.core import Twin
from ..twin.cpu_latency import CpuLatencyRequest
from ..twin.faults import FaultError
from ..twin.injected_stall import ENV as STALL_ENV
from ..twin.injected_stall import InjectedStall
from ..twin.realtime import TwinThread
from .commands import NodeCommands
from .diagnostics import node_diagnostics
from .name_check import START_WINDOW_S, WINDOW_ENV, NameCheck, start_stamp
from .node_clock import NodeClock
from .parameters import NodeParameters, StartupError, declare
from .ros_interfaces import SERVICES, START_READER, START_TOPIC
from .telemetry import RCLError, RosPublisher

__all__ = ["CatapultNode", "StartupError"]


class CatapultNode(Node):
    """The twin on ROS. Created by ``node.main.main``; its callbacks run in one executor thread."""

    def __init__(self, **kwargs):
        super().__init__("catapult", **kwargs)
        log = self.get_logger()
        stamp = start_stamp(time.time_ns(), socket.gethostname(), os.getpid())
        window = float(os.environ.get(WINDOW_ENV) or START_WINDOW_S)  # test only: a late clash
        self.name_check = NameCheck(self.get_fully_qualified_name(), self.context.get_domain_id(), time.monotonic(), stamp, window)
        self._start_pub = self.create_publisher(String, START_TOPIC.name, START_TOPIC.qos)
        self._start_sub = self.create_subscription(String, START_TOPIC.name, lambda m: self.name_check.heard(m.data), START_READER)
        self._start_pub.publish(String(data=stamp))
        values, specs = declare(self)
        time_scale = float(values["time_scale"])
        if time_scale != 1.0 and self.get_parameter("use_sim_time").value:
            raise StartupError(
                f"time_scale = {time_scale:g} makes this node the /clock source; it cannot also follow "
                "/clock (use_sim_time = true): use time_scale = 1.0 with use_sim_time"
            )
        try:
            self.twin = Twin(values, log=log, time_scale=time_scale)
        except (ConfigError, FaultError) as exc:
            raise StartupError(str(exc)) from None
        self.clock = NodeClock(self, time_scale)
        try:
            stall = InjectedStall.from_environment()  # test only (injected_stall.py)
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        if stall != InjectedStall():
            log.warning(f"test only: {STALL_ENV} injects {stall}")
        self.publisher = RosPublisher(self, self.twin, clock_source=time_scale != 1.0, on_stopped=self._stopped)
        outlet = TopicOutlet(self.publisher, self.get_fully_qualified_name(), self.get_name(), lambda: self.twin.hooked("on_publish"))
        self.publisher.outlet = outlet
        self.twin.out = outlet
        cpu_latency = CpuLatencyRequest(int(values["cpu_latency_limit_us"]))
        if cpu_latency.limit_us >= 0 and not cpu_latency.available:
            log.info(
                f"cpu_latency_limit_us = {cpu_latency.limit_us} not applied ({cpu_latency.status}); "
                "wake-ups while launching cost more CPU (msg_docs/parameters.md)"
            )
        self.thread = TwinThread(
            self.twin, self.clock, self.publisher, self.context.ok, log,
            name_check=self._check_name, diagnostics=lambda: node_diagnostics(self),
            stall=stall, cpu_latency=cpu_latency, realtime_priority=int(values["realtime_priority"]),
            stop_errors=(RCLError,),
        )
        self.parameters = NodeParameters(self, self.twin, self.thread, self.clock, specs)
        self.commands = NodeCommands(self.twin, self.thread, self.clock, lambda: self.parameters.pending, log)
        self._srvs = [self.create_service(Trigger, name, self.commands.handler(command)) for name, command in SERVICES.items()]
        context = plugins.ObserverContext(
            node_name=self.get_name(),
            namespace=self.get_namespace(),
            boot_ns=self.clock.boot_ns,
            now_ns=self.clock.now_ns,
            request=self.commands.request,
            logger=log,
            mavlink_frame=self._mavlink_frame,
        )
        self.twin.set_observers(plugins.create_observers({name: self.get_parameter(name).value for name in specs}, context))
        self.publisher.advertise()
        outlet.state(self.twin.state, self.clock.now_ns())
        p = self.twin.params
        log.info(
            f"{self.get_fully_qualified_name()} ready: SAFE, charge {p.receiver.charge_pressure_gauge:g} Pa gauge, "
            f"UAV {p.uav.mass:g} kg, dt {self.twin.physics_dt:g} s, time_scale {time_scale:g}"
        )

    def _mavlink_frame(self, direction: str, data: bytes, stamp_ns: int) -> None:
        """A plug-in's raw MAVLink frame, to every observer (the launch log records it)."""
        self.twin.notify("on_mavlink_frame", direction, data, stamp_ns)

    def _check_name(self, now: float) -> None:
        check = self.name_check
        if now >= check.due and check.refusal is None:
            # a refusal: main() logs it and exits with status 2 (logged there, in the main thread
            # before its stderr line: logged here, rcl's line could land inside that line)
            check.observe(self.get_fully_qualified_node_names().count(check.fqn), now)

    def _stopped(self) -> None:
        self.thread.running = False

    @property
    def refusal(self) -> str | None:
        """Why this node must not run (an older twin has its name: ``name_check.py``), or None."""
        return self.name_check.refusal

    def set_parameters_atomically(self, parameter_list):
        """As rclpy's, but a refusal for a wrong type names the parameter and its value.

        rclpy checks the declared type before our callback and answers only "Wrong parameter
        type, expected 'Type.DOUBLE' got 'Type.STRING'"; the operator must see which one.
        Undeclared names are refused naming them (rclpy's message lists none).
        """
        undeclared = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if undeclared:  # rclpy's own exception lists [] here; the operator needs the names
            raise self.parameters.undeclared_error(undeclared)
        result = super().set_parameters_atomically(parameter_list)
        if not result.successful and result.reason.startswith("Wrong parameter type"):
            wrong = [
                f"{p.name} = {p.value!r}"
                for p in parameter_list
                if self.has_parameter(p.name) and p.type_ != self.get_parameter(p.name).type_
            ]
            result.reason = f"{', '.join(wrong)}: {result.reason}" if wrong else result.reason
        return result

    # --- start / stop -------------------------------------------------------------------
    def start(self) -> None:
        """Start the twin thread (after the node is constructed)."""
        self.thread.start()

    def stop(self) -> None:
        """Stop the twin thread and wait for it."""
        self.thread.stop()

    def close(self, reason: str = "shutdown") -> None:
        """Close the observers (flush logs); called once before destroy_node. ``reason`` ends a
        launch still open: ``shutdown`` (SIGINT/SIGTERM) or ``crashed`` (an exception)."""
        self.twin.close(reason, self.clock.now_ns())
        self.thread.cpu_latency.close()
