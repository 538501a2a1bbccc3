"""``Twin``: the launch controller, driven by explicit time and commands (ROS-free).

What a launcher does lives here and nowhere else: the state machine, the charge and its timeout,
the arm-time prediction and its checks, the lock release, the physics steps on their fixed grid,
separation, settling, the faults and the launch report. It owns no thread, clock or sleep: its
driver (``realtime.TwinThread`` in the node and the MAVLink-only twin, or a test's virtual clock)
calls

- ``advance(now_ns)``: run everything due by ``now_ns`` (charge, timeouts, physics steps);
- ``command(name, source, now_ns)``: take or refuse an operator command;
- ``refusal(changes)`` / ``apply(changes, now_ns)``: validate a parameter set, then take it;
- ``telemetry_round(now_ns)``: one telemetry round at rest (while the physics runs the
  telemetry goes out on the physics grid by itself).

It tells the plug-ins what happened through the ``TwinObserver`` hooks, and gives what is to
be published to its ``Outlet`` (``outlet.py``). The same values, commands and times give the
same samples and results, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from ..model import CatapultParams, LaunchResult, LaunchStepper, arm, config, flyout
from ..model.arm import ArmLimits
from ..plugin_api import observers as plugins
from ..plugin_api.events import CommandAnswer, TwinObserver
from .aircraft import Aircraft
from .charging import charge_for
from .faults import (
    FAULT_KEYS,
    LOCK_RELEASE_TIMEOUT,
    FaultConfig,
    PressureSensor,
    charge_timeout,
    charge_timeout_fault,
    clear_fault_refusal,
)
from .keys import AT_START, NODE_KEY, NODE_KEYS, SAFE_ONLY, check_value, default_values
from .launch import LaunchRecord
from .outlet import NullLog, Outlet
from .state_machine import BRAKING, CHARGING, LAUNCHING, SAFE, StateMachine, Transition
from .step_schedule import StepSchedule
from .timing import MAX_BACKLOG, MAX_CATCH_UP


def _sensor_setting(cfg: FaultConfig) -> tuple[str, float, int]:
    """What the pressure sensor is configured with (``fault.pressure_sensor``, its noise, the seed)."""
    return cfg.pressure_sensor, cfg.pressure_noise_std, cfg.seed


class Twin:
    """The catapult's launch controller. Not thread-safe: one driver thread calls it."""

    def __init__(
        self,
        values: dict[str, Any] | None = None,
        *,
        outlet: Outlet | None = None,
        log: Any = None,
        time_scale: float = 1.0,
        observers: Iterable[TwinObserver] = (),
    ):
        """``values``: key -> value (``keys.check_value``), missing keys at their defaults;
        ``time_scale``: node-clock s per wall s (the telemetry grid and the budgets are wall time).
        ConfigError / FaultError on a bad set of values."""
        self.values = default_values()
        self.values.update(values or {})
        self.out = outlet or Outlet()
        self.log = log or NullLog()
        self.time_scale = float(time_scale)
        self.sm = StateMachine(on_change=self._on_transition)
        self.params: CatapultParams = config.build(self.flat)
        self.faults_cfg = FaultConfig.from_values({fk.name: self.values[fk.name] for fk in FAULT_KEYS})
        for key in NODE_KEYS:
            key.check(self.values[key.name])
        self.sensor = PressureSensor(*_sensor_setting(self.faults_cfg))
        self.schedule = self._new_schedule()
        self.launch: LaunchRecord | None = None  #: the launch from arm until the pad is vented
        self.launch_number = 0
        self.transitions = 0  #: state changes so far (``~/transitions`` sequence numbers)
        self.faults: list[str] = []  #: the faults that put the machine in FAULT ("name: message")
        self.fault_cause: str | None = None  #: the fault.* key whose effect put the machine in FAULT
        self.pressure = self.params.environment.ambient_pressure  # vented, Pa absolute
        self.temperature = self.params.environment.temperature  # K
        self.hook_errors: dict[tuple[int, str], int] = {}
        self._now = 0
        self.observers: list[TwinObserver] = []
        self._hooked: dict[str, list[TwinObserver]] = {}
        self.aircraft = Aircraft(self)  #: the aircraft a ground station sees (``on_vehicle``)
        self.set_observers(list(observers))

    # --- configuration ------------------------------------------------------------------
    def value(self, name: str) -> Any:
        """The current value of key ``name``."""
        return self.values[name]

    @property
    def flat(self) -> dict[str, Any]:
        """The physics keys' values (``model.config.SCHEMA``), dotted key -> value."""
        return {name: self.values[name] for name in config.SCHEMA}

    @property
    def physics_dt(self) -> float:
        """The fixed physics step, s (``physics_dt``)."""
        return float(self.values["physics_dt"])

    @property
    def publish_rate(self) -> float:
        """Telemetry rate, wall Hz (``publish_rate``)."""
        return float(self.values["publish_rate"])

    @property
    def limits(self) -> ArmLimits:
        """The arm checks' limits (``uav.max_accel_g``, ``uav.min_speed_margin``, ``uav.min_launch_speed``)."""
        v = self.values
        floor = float(v["uav.min_flyout_height"]) if v["uav.check_flyout"] else -math.inf
        return ArmLimits(float(v["uav.max_accel_g"]), float(v["uav.min_speed_margin"]), float(v["uav.min_launch_speed"]), floor)

    def _new_schedule(self) -> StepSchedule:
        dt = self.physics_dt
        return StepSchedule(
            dt,
            max_per_tick=math.ceil(MAX_CATCH_UP * self.time_scale / dt),
            max_backlog=math.ceil(MAX_BACKLOG * self.time_scale / dt),
            clock_per_wall=self.time_scale,
        )

    def refusal(self, changes: dict[str, Any], plugin_specs: dict | None = None) -> str | None:
        """Why the set ``changes`` (key -> value) cannot be taken now (None: it can); nothing applied.

        Every value passes its key's check, physics keys only in SAFE and cross-checked on the
        whole new set (``config.build``), keys read at start only are refused.
        """
        physics = {}
        for name, value in changes.items():
            settable = SAFE_ONLY if name in config.SCHEMA else None
            if name in NODE_KEY:
                settable = NODE_KEY[name].settable
            if settable == SAFE_ONLY and self.sm.state != SAFE:
                return f"{name} can be set only in SAFE (state is {self.sm.state}); abort or reset first"
            if settable == AT_START:
                return f"{name} is read at start only"
            try:
                checked = check_value(name, value, plugin_specs or {})
            except ValueError as exc:  # ConfigError, FaultError
                return str(exc)
            if name in config.SCHEMA:
                physics[name] = checked
        if physics:
            try:
                config.build({**self.flat, **physics})
            except ValueError as exc:
                return str(exc)
        return None

    def apply(self, changes: dict[str, Any], now_ns: int) -> None:
        """Take a validated set into use (``refusal`` said None). Plug-in keys are the caller's."""
        self._now = now_ns
        ours = {k: v for k, v in changes.items() if k in self.values}
        for name, value in ours.items():
            self.values[name] = check_value(name, value, {})
        if any(k in config.SCHEMA for k in ours):
            self.params = config.build(self.flat)
            if self.sm.state == SAFE:
                self.pressure = self.params.environment.ambient_pressure
                self.temperature = self.params.environment.temperature
        if "physics_dt" in ours:
            self.schedule = self._new_schedule()
        if any(name.startswith("fault.") for name in ours):
            self._apply_faults(now_ns)

    def _apply_faults(self, now_ns: int) -> None:
        previous = self.faults_cfg
        old = dict(previous.active())
        cfg = self.faults_cfg = FaultConfig.from_values({fk.name: self.values[fk.name] for fk in FAULT_KEYS})
        if _sensor_setting(cfg) != _sensor_setting(previous):  # the noise restarts from the seed only when the sensor changes
            self.sensor.configure(*_sensor_setting(cfg))
        for name, text in cfg.active():
            if old.get(name) != text:
                self.log.warning(f"fault injected: {name}: {text}")
                self.notify("on_fault", name, f"injected: {text}", now_ns)

    def launch_params(self) -> CatapultParams:
        """The physics of the next launch: the parameters with the worn seal of fault.piston_gap."""
        gap = self.faults_cfg.piston_gap
        if gap > self.params.cylinder.piston_gap:
            return config.build({**self.flat, "cylinder.piston_gap": gap})
        return self.params

    # --- observers ----------------------------------------------------------------------
    def set_observers(self, observers: list[TwinObserver]) -> None:
        """The plug-ins to tell (each hook only to those that implement it)."""
        self.observers = list(observers)
        self._hooked = plugins.hook_table(self.observers)

    def hooked(self, hook: str) -> bool:
        """Some observer implements ``hook``."""
        return bool(self._hooked.get(hook))

    def call(self, obs: TwinObserver, hook: str, fn, *args):
        """``fn(*args)`` of one observer; an exception is counted and logged once, never raised."""
        try:
            return fn(*args)
        except Exception as exc:
            key = (id(obs), hook)
            self.hook_errors[key] = self.hook_errors.get(key, 0) + 1
            if self.hook_errors[key] == 1:
                self.log.error(f"observer {type(obs).__name__}.{hook} failed: {exc!r} (further errors counted)")
            return None

    def notify(self, hook: str, *args) -> None:
        """Call ``hook`` on every observer implementing it."""
        for obs in self._hooked.get(hook, ()):
            self.call(obs, hook, getattr(obs, hook), *args)

    # --- state --------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """The state machine's state."""
        return self.sm.state

    @property
    def stepping(self) -> bool:
        """The physics is running (released, not yet settled or faulted)."""
        return self.schedule.anchor_ns is not None and self.sm.state in (LAUNCHING, BRAKING)

    @property
    def stepper(self) -> LaunchStepper | None:
        """The physics of the current launch (None before release or after a vent)."""
        return self.launch.stepper if self.launch is not None else None

    def _on_transition(self, t: Transition) -> None:
        now = self._now
        self.transitions += 1
        self.out.state(t.state, now)
        self.out.transition(t, self.transitions, self.launch_number, now)
        self.notify("on_state", t.state, t.previous, t.reason, now)

    # --- commands -----------------------------------------------------------------------
    def command(self, command: str, source: str, now_ns: int) -> CommandAnswer:
        """Run ``command`` through the state machine (from ROS, MAVLink or a test alike)."""
        self._now = now_ns
        if command == "arm" and self.sm.allowed("arm"):
            result = self._arm(now_ns)
        elif self.sm.allowed(command):
            guard = self._clear_fault_guard if command == "clear_fault" else None
            result = self.sm.command(command, guard=guard, detail=f"from {source}")
            if result.accepted:
                self._after_command(command, now_ns)
        else:
            result = self.sm.command(command)
        if result.accepted:
            self.log.info(f"{command} from {source}: accepted: {result.message}")
        else:
            self.log.warning(f"{command} from {source}: refused: {result.message}")
        self.notify("on_command", command, source, result, now_ns)
        return result

    def predict(self) -> tuple[CatapultParams, LaunchResult, str | None]:
        """The next launch's parameters, its offline prediction and the reason to refuse it (None: fine).

        ``model.arm.predict``: the adaptive kernel, interpreted (never numba: a start stays fast),
        to separation only (~1-2 ms) — everything the arm checks need is known by then. The
        launch speed equals the fixed-step launch's to ~1e-7 relative, not to the bit.
        """
        p = self.launch_params()
        run, reason = arm.predict(p, self.limits)
        return p, run.result, reason

    def _arm(self, now: int) -> CommandAnswer:
        params, prediction, reason = self.predict()
        self.out.prediction(self, prediction, reason, now)
        if reason:
            return self.sm.command("arm", guard=lambda: reason)
        self.launch_number += 1
        faults = self.faults_cfg
        rec = self.launch = LaunchRecord(self.launch_number, params, faults, now)
        self.notify("on_arm", params, prediction, rec.number, now)
        for name, text in faults.active():  # into this launch's log and to the ground station
            self.notify("on_fault", name, f"active: {text}", now)
        flow0, instant = float(self.values["compressor.free_air_flow"]), bool(self.values["charge.instant"])
        nominal = charge_for(self.params, flow0, start_pressure=self.pressure, instant=instant)
        rec.charge_timeout_s = charge_timeout(nominal.duration)
        flow = flow0 * faults.compressor_flow_factor
        rec.charge = charge_for(self.params, flow, self.pressure, instant) if flow > 0.0 else None
        return self.sm.command("arm", detail=f"launch {rec.number}, charge {nominal.duration:.1f} s")

    def _clear_fault_guard(self) -> str | None:
        """Why FAULT cannot be left yet: the injected fault that caused it is still switched on."""
        flow = float(self.values["compressor.free_air_flow"])
        return clear_fault_refusal(self.fault_cause, self.faults_cfg, self.values, self.params, flow)

    def _after_command(self, command: str, now: int) -> None:
        if command == "release":
            self._release(now)
        elif command in ("abort", "reset", "clear_fault"):
            if command == "abort":
                self.end_launch("aborted", None, now)
            self._vent()

    def _release(self, now: int) -> None:
        rec = self.launch
        rec.charge = None
        self.notify("on_release", now)
        if rec.faults.lock_release_fails:  # accepted, but the locks hold: no physics runs
            rec.lock_stuck_since_ns = now
            return
        rec.stepper = LaunchStepper(rec.params, self.physics_dt, faults=rec.faults.physics())
        self.schedule.start(now)

    def end_launch(self, reason: str, result: LaunchResult | None, stamp_ns: int) -> None:
        """``on_launch_end``, once per launch (settled / aborted / fault / shutdown / crashed)."""
        rec = self.launch
        if rec is not None and not rec.closed:
            rec.closed = True
            self.notify("on_launch_end", reason, result, stamp_ns)

    def close(self, reason: str, now_ns: int) -> None:
        """The driver stops: end a launch still open (``shutdown`` or ``crashed``), close the observers."""
        self._now = now_ns
        stepper = self.stepper
        self.end_launch(reason, stepper.result() if stepper is not None else None, now_ns)
        self.notify("close")
        self.set_observers([])

    def _vent(self) -> None:
        """Dump valve open: the receiver and cylinder go to ambient at once; locks engaged."""
        self.launch = None
        self.schedule.stop()
        self.pressure = self.params.environment.ambient_pressure
        self.temperature = self.params.environment.temperature
        self.faults = []
        self.fault_cause = None

    def fault(self, name: str, message: str, now: int, cause: str | None = None) -> None:
        """Enter FAULT: ``name: message`` on /diagnostics, to the observers, the launch ended."""
        self._now = max(self._now, now)
        if cause is not None:
            self.fault_cause = cause
        self.faults.append(f"{name}: {message}")
        self.log.error(f"FAULT {name}: {message}")
        self.notify("on_fault", name, message, now)
        self.sm.fault(f"{name}: {message}")
        stepper = self.stepper
        self.end_launch("fault", stepper.result() if stepper is not None else None, now)
        self.schedule.stop()
        if self.launch is not None:
            self.launch.charge = None
            self.launch.lock_stuck_since_ns = None
            self.launch.charge_timeout_s = math.inf

    # --- time ---------------------------------------------------------------------------
    def advance(self, now_ns: int) -> None:
        """Everything due by ``now_ns`` (node clock, ns): the charge and its timeout, the lock
        release timeout, the physics steps due (with their telemetry on the physics grid)."""
        self._now = now_ns
        state, rec = self.sm.state, self.launch
        if state == CHARGING and rec is not None:
            elapsed = (now_ns - rec.armed_ns) * 1e-9
            if rec.charge is not None:
                self.pressure = rec.charge.pressure(elapsed)
                if rec.charge.done(elapsed) and not rec.faults.valve_stuck_closed:
                    self.pressure = rec.charge.target_pressure
                    rec.charge = None
                    self.sm.event("charged", f"{self.params.receiver.charge_pressure_gauge:g} Pa gauge")
                    return
            if elapsed >= rec.charge_timeout_s:
                self._charge_timed_out(elapsed, now_ns)
        elif state == LAUNCHING and rec is not None and rec.lock_stuck_since_ns is not None:
            if (now_ns - rec.lock_stuck_since_ns) * 1e-9 >= LOCK_RELEASE_TIMEOUT:
                rec.lock_stuck_since_ns = None
                self.fault(
                    "lock_release_fails",
                    f"trolley locks did not release: no trolley motion within {LOCK_RELEASE_TIMEOUT:g} s of release",
                    now_ns,
                    cause="fault.lock_release_fails",
                )
        elif self.stepping:
            self.run_due_steps(now_ns)

    def _charge_timed_out(self, elapsed: float, now: int) -> None:
        rec = self.launch
        gauge = self.pressure - self.params.environment.ambient_pressure
        cause, message = charge_timeout_fault(rec.faults, rec.charge_timeout_s, gauge, elapsed)
        self.fault("charge_timeout", message, now, cause=cause)

    def run_due_steps(self, now: int) -> None:
        """The physics steps due by ``now`` (node clock ns), each with its events and telemetry."""
        self._now = now
        schedule, rec = self.schedule, self.launch
        stepper = rec.stepper
        n = schedule.due(now)
        # telemetry rounds per physics step; +1e-9: k * x lands on an integer despite rounding
        per_step = self.physics_dt * self.publish_rate / self.time_scale
        for _ in range(n):
            try:
                sample = stepper.step()
            except Exception as exc:
                self.fault("physics", f"step failed at t = {stepper.t:.4f} s: {exc!r}", now)
                return
            schedule.ran(now)
            stamp = schedule.step_stamp_ns(schedule.steps)
            if not (math.isfinite(sample.d.s) and math.isfinite(sample.d.p)):
                self.fault("physics", f"non-finite state at t = {sample.t:.4f} s", stamp)
                return
            self.pressure, self.temperature = sample.d.p, sample.d.T
            self.notify("on_sample", sample, stamp)
            if stepper.end_stop is not None and not rec.end_stop_reported:
                rec.end_stop_reported = True
                es = stepper.end_stop
                self.fault("end_stop", f"piston left its stroke at t = {es.t:.4f} s (x_p = {es.x_p:.3f} m, v_p = {es.v_p:.2f} m/s)", stamp)
                return
            if stepper.cable_break is not None and not rec.cable_break_reported:
                rec.cable_break_reported = True
                brk = stepper.cable_break
                self.fault(
                    "cable_break",
                    f"cable parted at {brk.s:.3f} m of trolley travel (t = {brk.t:.4f} s, v = {brk.v:.2f} m/s): no launch",
                    schedule.stamp_ns(brk.t),
                    cause="fault.cable_break_at",
                )
                return
            k = schedule.steps
            if math.floor(k * per_step + 1e-9) != math.floor((k - 1) * per_step + 1e-9):
                self.telemetry_round(now)  # on the physics grid: evenly spaced stamps
                rec.first_motion_sent = True
            if stepper.separation is not None and not rec.separation_sent:
                self._separated()
            self.aircraft.step(sample, stamp)
            if stepper.settled or stepper.t >= self.params.solver.t_max - 1e-9:
                self._settled(stamp)
                return
        if n and not rec.first_motion_sent:
            rec.first_motion_sent = True  # the first moving sample goes out at once, not at the next round
            self.telemetry_round(now)

    def _separated(self) -> None:
        rec = self.launch
        sep = rec.stepper.separation
        rec.separation_sent = True
        stamp = self.schedule.stamp_ns(sep.t)
        peak_g = rec.stepper.result().peak_launch_accel_g
        self.out.launch_speed(float(sep.v), stamp)
        self.notify("on_separation", sep, peak_g, stamp)
        self.sm.event("separated", f"{sep.v:.3f} m/s at t = {sep.t:.4f} s")
        self.log.info(f"separation: launch speed {sep.v:.3f} m/s at t = {sep.t:.4f} s, peak {peak_g:.2f} g")

    def _settled(self, stamp: int) -> None:
        rec = self.launch
        stepper = rec.stepper
        result = stepper.result()
        if flyout.flies(rec.params, stepper.separation):  # the report's flyout_* (a few ms, after the steps)
            result = flyout.with_flyout(rec.params, result, stepper.separation)
        if stepper.separation is None and rec.faults.uav_hang_up:
            self.fault(
                "uav_hang_up",
                f"the UAV did not leave the trolley: no takeoff; both stopped at {stepper.sample.d.s:.3f} m travel, t = {stepper.t:.3f} s",
                stamp,
                cause="fault.uav_hang_up",
            )
            return
        if stepper.separation is None:
            self.fault("no_separation", f"the UAV did not leave the trolley within solver.t_max = {self.params.solver.t_max:g} s", stamp)
            return
        self.out.report(self, result, self.schedule.stamp_ns(stepper.separation.t))
        self.telemetry_round(self._now)  # the settled sample
        self.schedule.stop()
        reason = "settled" if stepper.settled else "t_max"
        if stepper.settled:
            self.notify("on_settled", result, stamp)
        # LAUNCHED before the launch ends, as FAULT and an abort's SAFE are: the launch file
        # holds the launch's last state change (~/state, ~/transitions) too
        self.sm.event("settled", f"{reason} at t = {stepper.t:.3f} s")
        self.end_launch(reason, result, stamp)

    # --- telemetry ----------------------------------------------------------------------
    def current(self, now_ns: int):
        """(the sample to publish, its stamp): None at rest before release; while the physics
        runs stamped at its physics time; after it the final sample, held, stamped now."""
        stepper = self.stepper
        if stepper is None:
            return None, now_ns
        if self.schedule.anchor_ns is not None:
            return stepper.sample, self.schedule.step_stamp_ns(self.schedule.steps)
        return stepper.sample, now_ns

    def telemetry_round(self, now_ns: int) -> None:
        """One telemetry round: the current sample to the outlet (``Outlet.telemetry``)."""
        sample, stamp = self.current(now_ns)
        self.out.telemetry(self, sample, stamp)
        self.aircraft.at_rest(now_ns)

    def poll(self, now_ns: int) -> None:
        """The observers' poll (about 100 Hz: sockets, periodic messages)."""
        if self.observers:
            self.notify("poll", now_ns)
