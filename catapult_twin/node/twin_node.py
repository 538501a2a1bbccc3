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

Threads: the executor thread only answers services and parameter requests; it hands them
to the twin thread (``_in_twin``) and waits for the answer, so the state machine, the
physics and every observer hook run in the twin thread alone, never concurrently.

Interfaces: ``ros_interfaces.py`` (names, types, QoS), documented in ``msg_docs/``.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
import traceback
from concurrent.futures import Future
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from ..log.cdr import serialize_exact
from ..model import CatapultParams, LaunchResult, LaunchStepper, Sample, config
from ..model.config import ConfigError
from ..plugin_api import observers as plugins
from ..plugin_api.events import CommandResult, DiagnosticEntry, TwinObserver
from . import telemetry_cdr
from .charging import Charge, charge_for
from .cpu_latency import CpuLatencyRequest
from .faults import FAULT_KEYS, LOCK_RELEASE_TIMEOUT, FaultConfig, FaultError, PressureSensor, charge_timeout, check_fault
from .ros_interfaces import CLOCK_TOPIC, SERVICES, STREAM, TOPICS
from .ros_params import (
    AT_START,
    NODE_KEY,
    NODE_KEYS,
    SAFE_ONLY,
    check_plugin_value,
    fault_descriptor,
    node_descriptor,
    physics_descriptor,
    plugin_descriptor,
    preset_values,
)
from .state_machine import BRAKING, CHARGING, FAULT, LAUNCHING, SAFE, StateMachine, Transition
from .step_schedule import StepSchedule

RCLError = _rclpy.RCLError

#: Wall period of the charge update (and idle wake-up), s: the pressure changes slowly.
CHARGE_TICK = 0.01
#: Wall period of /clock when the node is the clock source (time_scale != 1), s.
CLOCK_PERIOD = 0.001
#: Wall period of the observers' poll timer, s (twin_events: "about 100 Hz").
POLL_PERIOD = 0.01
#: Wall period of the telemetry topics' subscriber counts, s: each count is a call into the
#: middleware that costs 5-10 µs of CPU here, seven of them 200 times a second otherwise.
#: A subscriber matching or leaving (the publishers' matched event) forces a recount at the
#: next telemetry round, so a new subscriber gets its first message one round after it
#: matched; this period is the fallback.
LISTENER_REFRESH = 0.1
#: Wall period of /diagnostics, s (1 Hz).
DIAGNOSTICS_PERIOD = 1.0
#: Catch-up per tick, wall s: more than this many steps due in one tick is an overrun.
MAX_CATCH_UP = 0.02
#: Backlog beyond which steps are given up (lost), wall s.
MAX_BACKLOG = 0.25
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
)


class StartupError(Exception):
    """The node cannot start with this configuration (message names key, value and range)."""


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _next_time(due: float, now: float, period: float) -> float:
    """The next due time of a periodic job that ran at ``now`` (due at ``due``), s: one period on,
    or one period from now after a stall (no burst of missed runs)."""
    return due + period if now - due < period else now + period


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


class CatapultNode(Node):
    """The twin. Created by ``node_main.main``; all callbacks run in one executor thread."""

    def __init__(self, **kwargs):
        super().__init__("catapult", **kwargs)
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

    # --- parameters ---------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        preset = preset_values()
        for key in config.SCHEMA.values():
            self.declare_parameter(key.name, preset[key.name], physics_descriptor(key))
        for key in NODE_KEYS:
            self.declare_parameter(key.name, key.default, node_descriptor(key))
        self._plugin_specs = {}
        for module in plugins.load_plugins():
            for spec in module.PARAMETERS:
                self._plugin_specs[spec.name] = spec
                self.declare_parameter(spec.name, spec.default, plugin_descriptor(spec))
        for fk in FAULT_KEYS:
            self.declare_parameter(fk.name, fk.default, fault_descriptor(fk))
        self._flat = {name: self.get_parameter(name).value for name in config.SCHEMA}
        try:
            self._params: CatapultParams = config.build(self._flat)
            for key in NODE_KEYS:
                key.check(self.get_parameter(key.name).value)
            for spec in self._plugin_specs.values():
                check_plugin_value(spec, self.get_parameter(spec.name).value)
            self._fault_cfg = FaultConfig.from_values({fk.name: self.get_parameter(fk.name).value for fk in FAULT_KEYS})
        except (ConfigError, FaultError) as exc:
            raise StartupError(str(exc)) from None
        cfg = self._fault_cfg
        self._sensor_setting = (cfg.pressure_sensor, cfg.pressure_noise_std, cfg.seed)
        self._sensor = PressureSensor(*self._sensor_setting)
        self._read_node_keys()
        self._time_scale = float(self.get_parameter("time_scale").value)
        if self._time_scale != 1.0 and self.get_parameter("use_sim_time").value:
            raise StartupError(
                f"time_scale = {self._time_scale:g} makes this node the /clock source; it cannot also follow "
                "/clock (use_sim_time = true): use time_scale = 1.0 with use_sim_time"
            )

    def _read_node_keys(self) -> None:
        self._free_air_flow = float(self.get_parameter("compressor.free_air_flow").value)
        self._publish_rate = float(self.get_parameter("publish_rate").value)
        self._physics_dt = float(self.get_parameter("physics_dt").value)
        self._loop_period = float(self.get_parameter("loop_period").value)
        self._max_accel_g = float(self.get_parameter("uav.max_accel_g").value)
        self._min_launch_speed = float(self.get_parameter("uav.min_launch_speed").value)
        self._charge_instant = bool(self.get_parameter("charge.instant").value)

    def set_parameters_atomically(self, parameter_list):
        """As rclpy's, but a refusal for a wrong type names the parameter and its value.

        rclpy checks the declared type before our callback and answers only "Wrong parameter
        type, expected 'Type.DOUBLE' got 'Type.STRING'"; the operator must see which one.
        Undeclared names are refused naming them (rclpy's message lists none).
        """
        undeclared = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if undeclared:  # rclpy's own exception lists [] here; the operator needs the names
            raise ParameterNotDeclaredException([f"{name} (not a parameter of this node)" for name in undeclared])
        result = super().set_parameters_atomically(parameter_list)
        if not result.successful and result.reason.startswith("Wrong parameter type"):
            wrong = [
                f"{p.name} = {p.value!r}"
                for p in parameter_list
                if self.has_parameter(p.name) and p.type_ != self.get_parameter(p.name).type_
            ]
            result.reason = f"{', '.join(wrong)}: {result.reason}" if wrong else result.reason
        return result

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """on-set callback: refuse the whole set if any value is wrong or not settable now."""
        try:
            return self._in_twin(self._validate_in_twin, parameters)
        except TimeoutError:
            return SetParametersResult(successful=False, reason="the twin thread did not answer; try again")
        except Exception as exc:  # never take the executor down with a parameter request
            self.get_logger().error(f"parameter validation failed: {exc!r}\n{traceback.format_exc()}")
            return SetParametersResult(successful=False, reason=f"validation failed inside the twin: {exc!r}")

    def _validate_in_twin(self, parameters) -> SetParametersResult:
        """Validate (nothing applied here); on success hold arm until the post-set applies them."""
        result = self._check_parameters(parameters)
        if result.successful:
            self._params_pending = True
        return result

    def _check_parameters(self, parameters) -> SetParametersResult:
        physics = {}
        for p in parameters:
            settable = SAFE_ONLY if p.name in config.SCHEMA else None
            if p.name in NODE_KEY:
                settable = NODE_KEY[p.name].settable
            if settable == SAFE_ONLY and self._sm.state != SAFE:
                return SetParametersResult(
                    successful=False,
                    reason=f"{p.name} can be set only in SAFE (state is {self._sm.state}); abort or reset first",
                )
            if settable == AT_START:
                return SetParametersResult(successful=False, reason=f"{p.name} is read at start only")
            try:
                if p.name in config.SCHEMA:
                    physics[p.name] = config.SCHEMA[p.name].check(p.value)
                elif p.name in NODE_KEY:
                    NODE_KEY[p.name].check(p.value)
                elif p.name in self._plugin_specs:
                    check_plugin_value(self._plugin_specs[p.name], p.value)
                elif p.name.startswith("fault."):
                    check_fault(p.name, p.value)
            except (ConfigError, FaultError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if physics:
            try:
                config.build({**self._flat, **physics})  # cross-checks on the whole new set
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        """Post-set callback: the values passed validation and are stored; take them into use."""
        try:
            self._in_twin(self._apply_in_twin, parameters)
        except TimeoutError:
            self.get_logger().error("the twin thread did not apply the parameters in time; they apply when it runs")
        except Exception as exc:
            self.get_logger().error(f"applying parameters failed: {exc!r}\n{traceback.format_exc()}")

    def _apply_in_twin(self, parameters) -> None:
        self._params_pending = False
        names = {p.name for p in parameters}
        physics = {p.name: p.value for p in parameters if p.name in config.SCHEMA}
        if physics:
            self._flat.update(physics)
            self._params = config.build(self._flat)
            if self._sm.state == SAFE:
                self._pressure = self._params.environment.ambient_pressure
                self._temperature = self._params.environment.temperature
        old_dt = self._physics_dt
        self._read_node_keys()
        if self._physics_dt != old_dt:
            self._schedule = self._new_schedule()
        if any(name.startswith("fault.") for name in names):
            self._apply_faults()
        changed = {name: self.get_parameter(name).value for name in names if name in self._plugin_specs}
        if changed:
            for obs in self._observers:
                reconfigure = getattr(obs, "reconfigure", None)
                if reconfigure is not None:
                    self._call(obs, "reconfigure", reconfigure, changed)
        self.get_logger().info("parameters set: " + ", ".join(f"{p.name}={p.value!r}" for p in parameters))

    def _apply_faults(self) -> None:
        """Take the ``fault.*`` parameters into use; tell the observers of each newly switched on."""
        old = dict(self._fault_cfg.active())
        cfg = FaultConfig.from_values({fk.name: self.get_parameter(fk.name).value for fk in FAULT_KEYS})
        self._fault_cfg = cfg
        sensor = (cfg.pressure_sensor, cfg.pressure_noise_std, cfg.seed)
        if sensor != self._sensor_setting:  # the noise restarts from the seed only when the sensor changes
            self._sensor.configure(*sensor)
            self._sensor_setting = sensor
        now = self.now_ns()
        for name, text in cfg.active():
            if old.get(name) != text:
                self.get_logger().warn(f"fault injected: {name}: {text}")
                self._notify("on_fault", name, f"injected: {text}", now)

    def launch_params(self) -> CatapultParams:
        """The physics of the next launch: the parameters with the worn seal of fault.piston_gap."""
        gap = self._fault_cfg.piston_gap
        if gap > self._params.cylinder.piston_gap:
            return config.build({**self._flat, "cylinder.piston_gap": gap})
        return self._params

    # --- clock --------------------------------------------------------------------------
    def _setup_clock(self) -> None:
        self._clock_base_ns = self.get_clock().now().nanoseconds
        self._mono_base_ns = time.monotonic_ns()
        self._boot_ns = self._clock_base_ns

    def now_ns(self) -> int:
        """The twin's clock, ns: the node clock (ROS time), or the node's own scaled clock."""
        if self._time_scale == 1.0:
            clock = self.get_clock()
            if clock.ros_time_is_active:  # use_sim_time: /clock
                return clock.now().nanoseconds
            # ROS time without /clock is the system clock (rcutils: CLOCK_REALTIME), read
            # here without building an rclpy Time (a few µs, several times per wake-up)
            return time.time_ns()
        return self._clock_base_ns + int((time.monotonic_ns() - self._mono_base_ns) * self._time_scale)

    def _new_schedule(self) -> StepSchedule:
        dt = self._physics_dt
        return StepSchedule(
            dt,
            max_per_tick=math.ceil(MAX_CATCH_UP * self._time_scale / dt),
            max_backlog=math.ceil(MAX_BACKLOG * self._time_scale / dt),
            clock_per_wall=self._time_scale,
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

    # --- commands -----------------------------------------------------------------------
    def _service_handler(self, command: str):
        def handle(request, response):
            try:
                result = self._in_twin(self.request, command, "ros")
            except TimeoutError:
                result = CommandResult(False, f"{command}: the twin thread did not answer in time; try again", retry_later=True)
            except Exception as exc:  # never take the executor down with a service call
                self.get_logger().error(f"{command} failed: {exc!r}\n{traceback.format_exc()}")
                result = CommandResult(False, f"{command} failed inside the twin: {exc!r}")
            response.success = result.accepted
            response.message = result.message
            return response

        return handle

    def request(self, command: str, source: str) -> CommandResult:
        """Run a command through the state machine (ROS services and plug-ins alike; any thread)."""
        if threading.current_thread() is not self._thread and self._running:
            return self._in_twin(self.request, command, source)
        now = self.now_ns()
        if command == "arm" and self._sm.allowed("arm") and self._params_pending:
            result = CommandResult(False, "arm refused: parameters are being set; try again", retry_later=True)
        elif command == "arm" and self._sm.allowed("arm"):
            result = self._arm(now)
        elif self._sm.allowed(command):
            guard = self._clear_fault_guard if command == "clear_fault" else None
            result = self._sm.command(command, guard=guard, detail=f"from {source}")
            if result.accepted:
                self._after_command(command, now)
        else:
            result = self._sm.command(command)
        # rclpy wants one severity per call site
        if result.accepted:
            self.get_logger().info(f"{command} from {source}: accepted: {result.message}")
        else:
            self.get_logger().warn(f"{command} from {source}: refused: {result.message}")
        self._notify("on_command", command, source, result, now)
        return result

    def _clear_fault_guard(self) -> str | None:
        """Why FAULT cannot be left yet: the injected fault that caused it is still switched on."""
        cause, cfg = self._fault_cause, self._fault_cfg
        still = {
            "fault.valve_stuck_closed": cfg.valve_stuck_closed,
            "fault.lock_release_fails": cfg.lock_release_fails,
            "fault.cable_break_at": cfg.cable_break_at > 0.0,
            "fault.uav_hang_up": cfg.uav_hang_up,
        }.get(cause, False)
        if cause == "fault.compressor_flow_factor":
            nominal = charge_for(self._params, self._free_air_flow).duration
            flow = self._free_air_flow * cfg.compressor_flow_factor
            still = flow <= 0.0 or charge_for(self._params, flow).duration >= charge_timeout(nominal)
        if still:
            return f"the cause is still present ({cause} = {self.get_parameter(cause).value!r}); set it back to its default first"
        return None

    def _arm(self, now: int) -> CommandResult:
        prediction, reason = self.predict()
        self._publish_prediction(prediction, reason, now)
        if reason:
            return self._sm.command("arm", guard=lambda: reason)
        self._launch_number += 1
        self._last_result = None
        self._launch_open = True
        self._notify("on_arm", self._launch_params, prediction, self._launch_number, now)
        faults = self._launch_faults = self._fault_cfg
        for name, text in faults.active():  # into this launch's log and to the ground station
            self._notify("on_fault", name, f"active: {text}", now)
        nominal = charge_for(self._params, self._free_air_flow, start_pressure=self._pressure, instant=self._charge_instant)
        self._charge_timeout_s = charge_timeout(nominal.duration)
        flow = self._free_air_flow * faults.compressor_flow_factor
        self._charge = charge_for(self._params, flow, self._pressure, self._charge_instant) if flow > 0.0 else None
        self._charge_start_ns = now
        return self._sm.command("arm", detail=f"launch {self._launch_number}, charge {nominal.duration:.1f} s")

    def _after_command(self, command: str, now: int) -> None:
        if command == "release":
            self._release(now)
        elif command in ("abort", "reset", "clear_fault"):
            if command == "abort":
                self._end_launch("aborted", None, now)
            self._vent()

    def _end_launch(self, reason: str, result: LaunchResult | None, stamp_ns: int) -> None:
        """on_launch_end, once per launch (from arm to settled / aborted / fault / shutdown)."""
        if self._launch_open:
            self._launch_open = False
            self._notify("on_launch_end", reason, result, stamp_ns)

    def _vent(self) -> None:
        """Dump valve open: the receiver and cylinder go to ambient at once; locks engaged."""
        self._charge = None
        self._stepper = None
        self._schedule.stop()
        self._pressure = self._params.environment.ambient_pressure
        self._temperature = self._params.environment.temperature
        self._faults = []
        self._fault_cause = None
        self._lock_stuck_since = None
        self._charge_timeout_s = math.inf

    def predict(self) -> tuple[LaunchResult, str | None]:
        """The offline prediction of the armed launch, and the reason to refuse it (None: fine).

        Steps a LaunchStepper only to separation (~450 steps, ~10 ms) — everything the
        arm checks need is known by then — so the service answers without stalling the loop.
        """
        p = self._launch_params = self.launch_params()
        stepper = LaunchStepper(p, self._physics_dt)
        limit = round(p.solver.t_max / self._physics_dt)
        for _ in range(limit):
            if stepper.separation is not None or stepper.end_stop is not None:
                break
            stepper.step()
        result = stepper.result()
        if stepper.end_stop is not None and stepper.separation is None:
            return result, f"predicted piston end-stop impact at t = {stepper.end_stop.t:.3f} s before separation"
        if stepper.separation is None:
            return result, f"predicted no separation within solver.t_max = {p.solver.t_max:g} s"
        if result.peak_launch_accel_g > self._max_accel_g:
            return result, (
                f"predicted peak launch acceleration {result.peak_launch_accel_g:.2f} g exceeds "
                f"uav.max_accel_g = {self._max_accel_g:g} g"
            )
        if result.launch_speed < self._min_launch_speed:
            return result, (
                f"predicted launch speed {result.launch_speed:.2f} m/s is below "
                f"uav.min_launch_speed = {self._min_launch_speed:g} m/s"
            )
        return result, None

    def _release(self, now: int) -> None:
        self._charge = None
        self._separation_sent = False
        self._first_motion_sent = False
        self._end_stop_reported = False
        self._cable_break_reported = False
        self._notify("on_release", now)
        if self._launch_faults.lock_release_fails:  # accepted, but the locks hold: no physics runs
            self._stepper = None
            self._lock_stuck_since = now
            return
        self._stepper = LaunchStepper(self._launch_params, self._physics_dt, faults=self._launch_faults.physics())
        self._schedule.start(now)

    # --- state --------------------------------------------------------------------------
    def _on_transition(self, t: Transition) -> None:
        self._publish_state()
        self._notify("on_state", t.state, t.previous, t.reason, self.now_ns())

    def _publish_state(self) -> None:
        self._publish("state", String(data=self._sm.state), self.now_ns())

    def _fault(self, name: str, message: str, now: int) -> None:
        self._faults.append(f"{name}: {message}")
        self.get_logger().error(f"FAULT {name}: {message}")
        self._notify("on_fault", name, message, now)
        self._sm.fault(f"{name}: {message}")
        self._end_launch("fault", self._stepper.result() if self._stepper is not None else None, now)
        self._schedule.stop()
        self._charge = None
        self._lock_stuck_since = None
        self._charge_timeout_s = math.inf

    # --- the twin thread ----------------------------------------------------------------
    def start(self) -> None:
        """Start the twin thread (after the node is constructed)."""
        self._running = True
        self._thread = threading.Thread(target=self._loop, name="twin", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the twin thread and wait for it (a few ms)."""
        self._running = False
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _in_twin(self, fn, *args, timeout: float = 10.0):
        """Run ``fn(*args)`` in the twin thread and return its result (directly if already there)."""
        if not self._running or threading.current_thread() is self._thread:
            return fn(*args)
        future: Future = Future()
        self._jobs.put((fn, args, future))
        self._wake.set()
        try:
            return future.result(timeout=timeout)
        except TimeoutError:
            raise TimeoutError(f"twin thread busy for {timeout:g} s") from None

    def _run_jobs(self) -> None:
        if self._jobs.empty():  # the usual case, 500-1000 times a second: no exception raised
            return
        while True:
            try:
                fn, args, future = self._jobs.get_nowait()
            except queue.Empty:
                return
            try:
                future.set_result(fn(*args))
            except Exception as exc:
                future.set_exception(exc)

    def _set_priority(self) -> None:
        """Real-time scheduling of this (the twin) thread if asked for and permitted."""
        prio = int(self.get_parameter("realtime_priority").value)
        if prio <= 0:
            return
        try:  # Linux: pid 0 = the calling thread only
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            self.get_logger().info(f"twin thread runs SCHED_FIFO priority {prio}")
        except (AttributeError, OSError) as exc:
            self.get_logger().warn(f"realtime_priority = {prio} not applied ({exc}); normal scheduling")

    def _loop(self) -> None:
        """The twin thread: jobs, physics, telemetry, polls and diagnostics, each on its schedule."""
        self._set_priority()
        mono = time.monotonic
        next_pub = self._next_poll = self._next_diag = mono()
        while self._running and self.context.ok():
            try:
                if self._stepping():
                    self._run_stepping()  # until the physics ends (or the node stops)
                self._run_jobs()
                self._tick()
                now = mono()
                pub_period = 1.0 / self._publish_rate
                if now >= next_pub:
                    if not self._stepping():  # released by a job just now: the grid takes over
                        self._publish_telemetry()
                    next_pub = _next_time(next_pub, now, pub_period)
                self._run_periodic(now)
                tick_wait = self._tick_wait()
                tick = mono() + tick_wait
                # what is due more often than telemetry rides on the telemetry wake-ups
                deadline = min(
                    next_pub,
                    self._next_diag,
                    self._next_poll if POLL_PERIOD < pub_period else math.inf,
                    tick if tick_wait < pub_period else math.inf,
                )
                if self._stepping():  # released meanwhile (a job): no waiting
                    deadline = 0.0
            except Exception as exc:  # a bug must not silently stop the twin: fault and go on
                if isinstance(exc, RCLError) and not self.context.ok():
                    break  # SIGINT/SIGTERM shut the context down under a middleware call: stopping
                self._internal_errors += 1
                if self._internal_errors <= 3:
                    self.get_logger().error(f"twin thread error: {exc!r}\n{traceback.format_exc()}")
                try:
                    if self._sm.state != FAULT and self.context.ok():
                        self._fault("internal", repr(exc), self.now_ns())
                except Exception:
                    pass
                deadline = mono() + POLL_PERIOD
            wait = deadline - mono()
            if wait > 0.0:
                self._wake.wait(wait)
            self._wake.clear()

    def _run_periodic(self, now: float) -> None:
        """The observers' poll and /diagnostics, when due (``now``: monotonic s)."""
        if now >= self._next_poll:
            self._poll()
            self._next_poll = _next_time(self._next_poll, now, POLL_PERIOD)
        if now >= self._next_diag:
            self._publish_diagnostics()
            self._next_diag = _next_time(self._next_diag, now, DIAGNOSTICS_PERIOD)

    def _run_stepping(self) -> None:
        """While the physics runs: the stepping loop, with the CPU latency request held (cheap
        wake-ups, ``cpu_latency.py`` says why) until it ends (settled, fault or stop)."""
        self._cpu_latency.hold()
        try:
            self._run_stepping_loop()
        finally:
            self._cpu_latency.drop()

    def _run_stepping_loop(self) -> None:
        """The due steps (telemetry on their grid), then jobs, polls and diagnostics when due,
        then sleep to the next ``loop_period`` worth of steps.

        Kept this lean on purpose: it runs 500 times a second and each pass starts with cold
        caches; time.sleep costs ~13 µs less CPU than Event.wait, and a job (a service call,
        a parameter) waits at most one loop_period for it.
        """
        mono, sleep, thread_cpu = time.monotonic, time.sleep, time.thread_time
        clock = "clock" in self._pubs
        while self._running and self._stepping():
            self._run_due_steps()
            if clock:
                self._publish_clock()
            if not self._jobs.empty():
                self._run_jobs()
            now = mono()
            if now >= self._next_poll:
                if not self.context.ok():  # shut down under us (checked at 100 Hz, not every pass)
                    return
                self._run_periodic(now)
            if self._stepping():
                wait = self._tick_wait()
                if wait > 0.0:
                    cpu, target = thread_cpu(), mono() + wait
                    sleep(wait)
                    self._schedule.woke(mono() - target, self.now_ns(), thread_cpu() - cpu)

    def _stepping(self) -> bool:
        """The physics is running (released, not yet settled or faulted)."""
        return self._stepper is not None and self._schedule.anchor_ns is not None and self._sm.state in (LAUNCHING, BRAKING)

    def _tick_wait(self) -> float:
        """Wall seconds until the twin thread must run the physics again."""
        if self._stepping():
            s = self._schedule
            period = max(self._loop_period, self._physics_dt / self._time_scale)  # at least one step per wake-up
            batch = max(1, round(period * self._time_scale / self._physics_dt))
            due = s.step_stamp_ns(s.steps + batch) - self.now_ns()
            return min(period, max(0.0, due * 1e-9 / self._time_scale))
        if "clock" in self._pubs:
            return CLOCK_PERIOD
        return CHARGE_TICK

    def _tick(self) -> None:
        state = self._sm.state
        if state == CHARGING:
            now = self.now_ns()
            elapsed = (now - self._charge_start_ns) * 1e-9
            if self._charge is not None:
                self._pressure = self._charge.pressure(elapsed)
                if self._charge.done(elapsed) and not self._launch_faults.valve_stuck_closed:
                    self._pressure = self._charge.target_pressure
                    self._charge = None
                    self._sm.event("charged", f"{self._params.receiver.charge_pressure_gauge:g} Pa gauge")
                    return
            if elapsed >= self._charge_timeout_s:
                self._charge_timed_out(elapsed, now)
        elif state == LAUNCHING and self._lock_stuck_since is not None:
            now = self.now_ns()
            if (now - self._lock_stuck_since) * 1e-9 >= LOCK_RELEASE_TIMEOUT:
                self._lock_stuck_since = None
                self._fault_cause = "fault.lock_release_fails"
                self._fault(
                    "lock_release_fails",
                    f"trolley locks did not release: no trolley motion within {LOCK_RELEASE_TIMEOUT:g} s of release",
                    now,
                )
        elif state in (LAUNCHING, BRAKING) and self._stepper is not None:
            self._run_due_steps()
        if "clock" in self._pubs:
            self._publish_clock()

    def _publish_clock(self) -> None:
        """/clock, when a CLOCK_PERIOD of wall time has passed (the node is the clock source)."""
        now = self.now_ns()
        if now - self._last_clock_ns >= CLOCK_PERIOD * 1e9 * self._time_scale * 0.9:
            self._last_clock_ns = now
            self._publish("clock", ClockMsg(clock=_stamp(now)), now)

    def _charge_timed_out(self, elapsed: float, now: int) -> None:
        gauge = self._pressure - self._params.environment.ambient_pressure
        faults = self._launch_faults
        if faults.valve_stuck_closed:
            self._fault_cause = "fault.valve_stuck_closed"
            why = "receiver valve stuck closed (fault.valve_stuck_closed): the cylinder did not pressurise"
        else:
            self._fault_cause = "fault.compressor_flow_factor"
            why = f"compressor at {faults.compressor_flow_factor * 100:.0f} % flow (fault.compressor_flow_factor)"
        self._fault(
            "charge_timeout",
            f"ARMED not reached within {self._charge_timeout_s:.2f} s of arm ({why}); receiver at {gauge:.0f} Pa gauge after {elapsed:.2f} s",
            now,
        )

    def _run_due_steps(self) -> None:
        schedule, stepper = self._schedule, self._stepper
        now = self.now_ns()
        n = schedule.due(now)
        # telemetry rounds per physics step; +1e-9: k * x lands on an integer despite rounding
        per_step = self._physics_dt * self._publish_rate / self._time_scale
        for _ in range(n):
            try:
                sample = stepper.step()
            except Exception as exc:
                self._fault("physics", f"step failed at t = {stepper.t:.4f} s: {exc!r}", now)
                return
            schedule.ran(now)
            stamp = schedule.step_stamp_ns(schedule.steps)
            if not (math.isfinite(sample.d.s) and math.isfinite(sample.d.p)):
                self._fault("physics", f"non-finite state at t = {sample.t:.4f} s", stamp)
                return
            self._pressure, self._temperature = sample.d.p, sample.d.T
            self._notify("on_sample", sample, stamp)
            if stepper.end_stop is not None and not self._end_stop_reported:
                self._end_stop_reported = True
                es = stepper.end_stop
                self._fault("end_stop", f"piston left its stroke at t = {es.t:.4f} s (x_p = {es.x_p:.3f} m, v_p = {es.v_p:.2f} m/s)", stamp)
                return
            if stepper.cable_break is not None and not self._cable_break_reported:
                self._cable_break_reported = True
                brk = stepper.cable_break
                self._fault_cause = "fault.cable_break_at"
                self._fault(
                    "cable_break",
                    f"cable parted at {brk.s:.3f} m of trolley travel (t = {brk.t:.4f} s, v = {brk.v:.2f} m/s): no launch",
                    self._schedule.stamp_ns(brk.t),
                )
                return
            k = schedule.steps
            if math.floor(k * per_step + 1e-9) != math.floor((k - 1) * per_step + 1e-9):
                self._publish_telemetry()  # on the physics grid: evenly spaced stamps
                self._first_motion_sent = True
            if stepper.separation is not None and not self._separation_sent:
                self._separated()
            if stepper.settled or stepper.t >= self._params.solver.t_max - 1e-9:
                self._settled(stamp)
                return
        if n and not self._first_motion_sent:
            self._first_motion_sent = True  # the first moving sample goes out at once, not at the next publish tick
            self._publish_telemetry()

    def _separated(self) -> None:
        sep = self._stepper.separation
        self._separation_sent = True
        stamp = self._schedule.stamp_ns(sep.t)
        peak_g = self._stepper.result().peak_launch_accel_g
        self._publish("launch_speed", Float64(data=float(sep.v)), stamp)
        self._notify("on_separation", sep, peak_g, stamp)
        self._sm.event("separated", f"{sep.v:.3f} m/s at t = {sep.t:.4f} s")
        self.get_logger().info(f"separation: launch speed {sep.v:.3f} m/s at t = {sep.t:.4f} s, peak {peak_g:.2f} g")

    def _settled(self, stamp: int) -> None:
        stepper = self._stepper
        result = stepper.result()
        self._last_result = result
        if stepper.separation is None and self._launch_faults.uav_hang_up:
            self._fault_cause = "fault.uav_hang_up"
            self._fault(
                "uav_hang_up",
                f"the UAV did not leave the trolley: no takeoff; both stopped at {stepper.sample.d.s:.3f} m travel, t = {stepper.t:.3f} s",
                stamp,
            )
            return
        if stepper.separation is None:
            self._fault("no_separation", f"the UAV did not leave the trolley within solver.t_max = {self._params.solver.t_max:g} s", stamp)
            return
        self._publish_report(result)
        self._publish_telemetry()  # the settled sample
        self._schedule.stop()
        reason = "settled" if stepper.settled else "t_max"
        if stepper.settled:
            self._notify("on_settled", result, stamp)
        self._end_launch(reason, result, stamp)
        self._sm.event("settled", f"{reason} at t = {stepper.t:.3f} s")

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
        shown = self._sensor.read(float(self._pressure))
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

    def _stream(self, key: str, stamp_ns: int, *values: float) -> None:
        """Publish one telemetry message from its float fields; nothing is built for a topic
        nobody listens to (no subscriber matched, no observer logging it)."""
        listeners = self._listeners[key]
        if listeners or self._hooked.get("on_publish"):
            data = self._telemetry_layouts[key].encode(stamp_ns, *values)
            self._publish(key, data, stamp_ns, to_dds=listeners > 0)

    def _publish_prediction(self, prediction: LaunchResult, reason: str | None, now: int) -> None:
        values = prediction.to_dict()
        status = DiagnosticStatus(
            name=f"{self.get_fully_qualified_name()}: predicted launch",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.OK if reason is None else DiagnosticStatus.ERROR,
            message="arm accepted" if reason is None else f"arm refused: {reason}",
        )
        status.values = [KeyValue(key=k, value=_fmt(float("nan") if values[k] is None else values[k])) for k in PREDICTION_KEYS]
        status.values += [
            KeyValue(key="accepted", value="true" if reason is None else "false"),
            KeyValue(key="receiver.charge_pressure_gauge", value=_fmt(self._params.receiver.charge_pressure_gauge)),
            KeyValue(key="uav.max_accel_g", value=_fmt(self._max_accel_g)),
            KeyValue(key="uav.min_launch_speed", value=_fmt(self._min_launch_speed)),
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = _stamp(now)
        self._publish("predicted_launch", msg, now)

    def _publish_report(self, result: LaunchResult) -> None:
        sep_ns = self._schedule.stamp_ns(self._stepper.separation.t)
        status = DiagnosticStatus(
            name=f"{self.get_fully_qualified_name()}: launch report",
            hardware_id=self.get_name(),
            level=DiagnosticStatus.OK if self._stepper.settled else DiagnosticStatus.WARN,
            message=f"launch {self._launch_number}" + ("" if self._stepper.settled else ": not settled by solver.t_max"),
        )
        status.values = [KeyValue(key=k, value=_fmt(float("nan") if v is None else v)) for k, v in result.to_dict().items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = _stamp(sep_ns)
        self._publish("launch_report", msg, sep_ns)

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
        msg = DiagnosticArray(status=[state, cfg, loop, faults])
        for obs in self._observers:
            entries = self._call(obs, "diagnostics", obs.diagnostics) or []
            msg.status += [_entry(e, self.get_name()) for e in entries]
        msg.header.stamp = _stamp(now)
        self._publish("diagnostics", msg, now)

    def _poll(self) -> None:
        if self._observers:
            self._notify("poll", self.now_ns())

    # --- shutdown -----------------------------------------------------------------------
    def close(self) -> None:
        """Close the observers (flush logs); called once before destroy_node."""
        now = self.now_ns()
        self._end_launch("shutdown", self._stepper.result() if self._stepper else None, now)
        self._notify("close")
        self._observers = []
        self._hooked = {}
        self._cpu_latency.close()


def _entry(e: DiagnosticEntry, hardware_id: str) -> DiagnosticStatus:
    return DiagnosticStatus(
        name=e.name,
        level=bytes([e.level]),
        message=e.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in e.values.items()],
    )


def _msg_type(type_name: str):
    from .ros_interfaces import message_class

    return message_class(type_name)

