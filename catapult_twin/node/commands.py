"""Commands: the service handlers and ``request`` (ROS and plug-ins alike), through the state machine.

Arm (with the offline ``predict`` of the launch and its checks), release, abort / reset /
clear_fault (vent; the ``clear_fault`` guard), the end of a launch, and entering FAULT.
"""

from __future__ import annotations

import math
import threading
import traceback

from std_msgs.msg import String

from ..model import LaunchResult, LaunchStepper, arm
from ..model.arm import ArmLimits
from ..plugin_api.events import CommandResult
from .charging import charge_for
from .faults import charge_timeout
from .state_machine import Transition
from .twin_loop import JobWithdrawnError


class CommandsMixin:
    """Commands and the state machine's side effects (a part of ``CatapultNode``).

    Relies on the node for ``_sm``, ``_params``, ``_fault_cfg``, ``_launch_faults``, ``_launch_params``,
    ``_stepper``, ``_schedule``, ``_charge*``, ``_pressure``, ``_temperature``, ``_faults``,
    ``_fault_cause``, the launch flags (``_launch_number``, ``_launch_open``, ``_*_sent``,
    ``_*_reported``), ``_thread``, ``_running``, and on ``_in_twin``, ``launch_params``, ``_publish``,
    ``_publish_prediction``, ``_publish_transition``, ``_notify``, ``now_ns`` and rclpy's ``Node``.
    """

    # --- commands -----------------------------------------------------------------------
    def _service_handler(self, command: str):
        def handle(request, response):
            try:
                result = self.request(command, "ros")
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
            try:
                return self._in_twin(self.request, command, source)
            except JobWithdrawnError as exc:  # it never ran: nothing changed, and the caller is told so
                self.get_logger().warn(f"{command} from {source}: not done: {exc}")
                return CommandResult(False, f"{command} not done: {exc}; try again", retry_later=True)
        now = self.now_ns()
        stopped = self._clock_monitor.not_running() if command == "arm" and self._sim_time() else None
        if command == "arm" and self._sm.allowed("arm") and self._params_pending:
            result = CommandResult(False, "arm refused: parameters are being set; try again", retry_later=True)
        elif command == "arm" and self._sm.allowed("arm") and stopped:
            # the charge timeout and every stamp count node time: without a running clock the
            # launch would sit in CHARGING for ever (issue 13)
            result = CommandResult(False, f"arm refused: {stopped}; try again when the clock runs", retry_later=True)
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

        ``model.arm.predict``: the adaptive kernel, interpreted (never numba: the node's start
        stays fast), to separation only (~1-2 ms) — everything the arm checks need is known by
        then — so the service answers without stalling the loop. The launch speed equals the
        fixed-step launch's to ~1e-7 relative (README, the offline model's accuracy), not to the bit.
        """
        p = self._launch_params = self.launch_params()
        limits = ArmLimits(self._max_accel_g, self._min_speed_margin, self._min_launch_speed)
        run, reason = arm.predict(p, limits)
        return run.result, reason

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
        now = self.now_ns()
        self._publish_state()
        self._publish_transition(t, now)
        self._notify("on_state", t.state, t.previous, t.reason, now)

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

