"""The ``catapult`` ROS 2 node: the physics core in real time, a launch controller around it.

Timing (issue 3 "Timing"): the twin runs in its own thread, the *twin thread*, not in rclpy
timers (a 1 kHz rclpy timer costs ~22 % of a core on its own and drifts). While launching
the thread wakes every ``loop_period`` wall seconds (2 ms by default: each wake-up from
sleep costs CPU, most on a virtual machine, whose idle vCPUs halt; from release until the
physics ends the node therefore asks the kernel to keep CPUs out of idle states,
``cpu_latency.py``), reads the node clock (ROS time, so ``use_sim_time`` is honoured; or the
node's own scaled clock when ``time_scale != 1``) and runs every physics step due since
release (``StepSchedule``); it never runs a step before it is due. While launching,
telemetry goes out on the physics grid: the sample of every step whose time crosses a
``1 / publish_rate`` boundary, so the stamps are evenly spaced and no wake-up of its own is
needed; otherwise at ``publish_rate`` of wall time. Observers are polled at 100 Hz and
/diagnostics at 1 Hz from the same thread, at the first wake-up after they are due
(while launching: the physics wake-ups; otherwise the telemetry ones, which at 200 Hz
also carry the charge updates: 200 wake-ups a second at rest, not 400). Samples are stamped at their physics time: release stamp + sample time.
Telemetry is published as CDR bytes written straight from the sample (``telemetry_cdr``).

Threads: the executor thread only answers services and parameter requests (and takes /clock,
through the door of ``sim_clock.py``); it hands them to the twin thread (``_in_twin``) and
waits for the answer, so the state machine, the physics and every observer hook run in the
twin thread alone, never concurrently. A request the twin thread has not taken within
``timing.JOB_TIMEOUT`` is withdrawn and never runs; one it took is answered with its outcome.

Interfaces: ``ros_interfaces.py`` (names, types, QoS), documented in ``msg_docs/``.

The class is assembled from one mixin per concern, each in its own module of this package:
``parameters.py``, ``commands.py``, ``twin_loop.py``, ``telemetry.py``, ``diagnostics.py``
(constants shared among them: ``timing.py``); here only construction, the observers' hooks and
shutdown.
"""

from __future__ import annotations

import math
import queue
import threading
import time

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from ..model import CatapultParams, LaunchResult, LaunchStepper
from ..plugin_api import observers as plugins
from ..plugin_api.events import TwinObserver
from . import telemetry_cdr
from .charging import Charge
from .commands import CommandsMixin
from .cpu_latency import CpuLatencyRequest
from .diagnostics import DiagnosticsMixin
from .injected_stall import ENV as STALL_ENV
from .injected_stall import InjectedStall
from .markers import MarkersMixin
from .name_check import NameCheck
from .parameters import ParametersMixin, StartupError
from .ros_interfaces import CLOCK_TOPIC, SERVICES, STREAM, TOPICS
from .state_machine import StateMachine
from .telemetry import FRAME_GUIDES, FRAME_RECEIVER, FRAME_UAV, JOINTS, TelemetryMixin
from .twin_loop import TwinLoopMixin

__all__ = ["CatapultNode", "StartupError"]


class CatapultNode(ParametersMixin, CommandsMixin, TwinLoopMixin, TelemetryMixin, MarkersMixin, DiagnosticsMixin, Node):
    """The twin. Created by ``node.main.main``; all callbacks run in one executor thread."""

    def __init__(self, **kwargs):
        super().__init__("catapult", **kwargs)
        self._name_check = NameCheck(self.get_fully_qualified_name(), self.context.get_domain_id(), time.monotonic())
        self._sm = StateMachine(on_change=self._on_transition)
        self._observers: list[TwinObserver] = []
        self._hooked: dict[str, list[TwinObserver]] = {}  # hook -> the observers that implement it
        self._hook_errors: dict[tuple[int, str], int] = {}
        self._declare_parameters()
        self._setup_clock()
        self._schedule = self._new_schedule()
        self._stepper: LaunchStepper | None = None
        self._charge: Charge | None = None
        self._charge_start_ns = 0
        self._pressure = self._params.environment.ambient_pressure  # vented
        self._temperature = self._params.environment.temperature
        self._launch_number = 0
        self._transitions = 0  # messages on ~/transitions (their sequence numbers)
        self._separation_sent = False
        self._first_motion_sent = False
        self._last_result: LaunchResult | None = None
        self._faults: list[str] = []
        self._end_stop_reported = False
        self._charge_timeout_s = math.inf  # node-clock s after arm by which ARMED must be reached
        self._lock_stuck_since: int | None = None  # release accepted, locks holding (fault.lock_release_fails)
        self._fault_cause: str | None = None  # the fault.* key whose effect put the machine in FAULT
        self._launch_params: CatapultParams = self._params
        self._launch_faults = self._fault_cfg
        self._cable_break_reported = False
        self._pubs = {}
        for topic in TOPICS:
            # a stream learns of a subscriber joining or leaving at once, not at the next LISTENER_REFRESH
            events = PublisherEventCallbacks(matched=self._on_matched) if topic.qos is STREAM else None
            self._pubs[topic.key] = self.create_publisher(_msg_type(topic.type_name), topic.name, topic.qos, event_callbacks=events)
        if self._time_scale != 1.0:
            self._pubs["clock"] = self.create_publisher(ClockMsg, CLOCK_TOPIC.name, CLOCK_TOPIC.qos)
        self._topic_names = {key: pub.topic_name for key, pub in self._pubs.items()}
        self._srvs = [
            self.create_service(Trigger, name, self._service_handler(command)) for name, command in SERVICES.items()
        ]
        self._create_observers()
        for key, pub in self._pubs.items():
            type_name = CLOCK_TOPIC.type_name if key == "clock" else next(t.type_name for t in TOPICS if t.key == key)
            self._notify("on_advertise", pub.topic_name, type_name, pub.qos_profile)
        self._last_clock_ns = 0
        self._listeners: dict[str, int] = {}  # telemetry key -> matched subscriptions (refreshed)
        self._listeners_due = -math.inf  # monotonic s
        self._matched_events = 0  # matched events seen (executor thread), and counted (twin thread)
        self._matched_counted = 0
        self._telemetry_layouts = {
            "joint_states": telemetry_cdr.joint_state("", JOINTS),
            "pressure": telemetry_cdr.fluid_pressure(FRAME_RECEIVER),
            "temperature": telemetry_cdr.temperature(FRAME_RECEIVER),
            "trolley_accel": telemetry_cdr.accel_stamped(FRAME_GUIDES),
            "piston_accel": telemetry_cdr.accel_stamped(FRAME_GUIDES),
            "cable_angle": telemetry_cdr.vector3_stamped(FRAME_GUIDES),
            "uav_aero": telemetry_cdr.wrench_stamped(FRAME_UAV),
        }
        self._launch_open = False  # between on_arm and on_launch_end
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        try:
            self._stall = InjectedStall.from_environment()  # test only (injected_stall.py)
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        self._stalled_jobs = 0
        if self._stall != InjectedStall():
            self.get_logger().warn(f"test only: {STALL_ENV} injects {self._stall}")
        self._wake = threading.Event()
        self._running = False
        self._thread: threading.Thread | None = None
        self._params_pending = False  # validated, not yet applied: arm waits (retry later)
        self._internal_errors = 0
        self._cpu_latency = CpuLatencyRequest(int(self.get_parameter("cpu_latency_limit_us").value))
        if self._cpu_latency.limit_us >= 0 and not self._cpu_latency.available:
            self.get_logger().info(
                f"cpu_latency_limit_us = {self._cpu_latency.limit_us} not applied ({self._cpu_latency.status}); "
                "wake-ups while launching cost more CPU (msg_docs/parameters.md)"
            )
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._publish_state()
        self.get_logger().info(
            f"{self.get_fully_qualified_name()} ready: SAFE, charge {self._params.receiver.charge_pressure_gauge:g} Pa gauge, "
            f"UAV {self._params.uav.mass:g} kg, dt {self._physics_dt:g} s, time_scale {self._time_scale:g}"
        )

    # --- observers ----------------------------------------------------------------------
    def _create_observers(self) -> None:
        values = {name: self.get_parameter(name).value for name in self._plugin_specs}
        context = plugins.ObserverContext(
            node_name=self.get_name(),
            namespace=self.get_namespace(),
            boot_ns=self._boot_ns,
            now_ns=self.now_ns,
            request=self.request,
            logger=self.get_logger(),
            mavlink_frame=self._mavlink_frame,
        )
        self._observers = plugins.create_observers(values, context)
        self._hooked = plugins.hook_table(self._observers)

    def _call(self, obs, hook: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:
            key = (id(obs), hook)
            self._hook_errors[key] = self._hook_errors.get(key, 0) + 1
            if self._hook_errors[key] == 1:
                self.get_logger().error(f"observer {type(obs).__name__}.{hook} failed: {exc!r} (further errors counted)")
            return None

    def _notify(self, hook: str, *args) -> None:
        for obs in self._hooked.get(hook, ()):
            self._call(obs, hook, getattr(obs, hook), *args)

    def _mavlink_frame(self, direction: str, data: bytes, stamp_ns: int) -> None:
        """A plug-in's raw MAVLink frame, to every observer (the launch log records it)."""
        self._notify("on_mavlink_frame", direction, data, stamp_ns)

    def _poll(self) -> None:
        if self._observers:
            self._notify("poll", self.now_ns())


    @property
    def refusal(self) -> str | None:
        """Why this node must not run (its name was taken when it started: ``name_check.py``), or None."""
        return self._name_check.refusal

    # --- shutdown -----------------------------------------------------------------------
    def close(self, reason: str = "shutdown") -> None:
        """Close the observers (flush logs); called once before destroy_node. ``reason`` ends a
        launch still open: ``shutdown`` (SIGINT/SIGTERM) or ``crashed`` (an exception)."""
        now = self.now_ns()
        self._end_launch(reason, self._stepper.result() if self._stepper else None, now)
        self._notify("close")
        self._observers = []
        self._hooked = {}
        self._cpu_latency.close()


def _msg_type(type_name: str):
    from .ros_interfaces import message_class

    return message_class(type_name)

