"""The twin thread: the twin's clock, the loop and its schedule, the physics steps and their outcome.

Start / stop, the jobs handed over from the executor thread (``_in_twin``), the idle loop and
the lean stepping loop while the physics runs, the charge tick and its timeout, the due steps
(telemetry on the physics grid), separation and settling. The module docstring of
``twin_node.py`` describes the threads and the timing.
"""

from __future__ import annotations

import gc
import math
import os
import queue
import threading
import time
import traceback
from concurrent.futures import Future

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from std_msgs.msg import Float64

from .faults import LOCK_RELEASE_TIMEOUT
from .sim_clock import ClockMonitor, guard_time_source
from .state_machine import BRAKING, CHARGING, FAULT, LAUNCHING
from .step_schedule import StepSchedule
from .timing import (
    CHARGE_TICK,
    CLOCK_PERIOD,
    DIAGNOSTICS_PERIOD,
    MAX_BACKLOG,
    MAX_CATCH_UP,
    POLL_PERIOD,
    _next_time,
)

RCLError = _rclpy.RCLError


class JobWithdrawnError(TimeoutError):
    """A job the twin thread did not take in time: withdrawn, it never runs."""


class TwinLoopMixin:
    """The twin thread and the physics in it (a part of ``CatapultNode``).

    Sets the clock bases (``_clock_base_ns``, ``_mono_base_ns``, ``_boot_ns``), ``_clock_monitor``
    (the /clock door, ``sim_clock.py``), ``_next_poll``,
    ``_next_diag``. Relies on the node for ``_name_check``, ``_sm``, ``_params``, ``_stepper``, ``_schedule``, ``_charge*``,
    ``_launch_faults``, ``_lock_stuck_since``, ``_pressure``, ``_temperature``, ``_pubs``, ``_jobs``,
    ``_wake``, ``_running``, ``_thread``, ``_stall`` (test only), ``_stalled_jobs``, ``_cpu_latency``, ``_internal_errors``, the node keys
    (``_physics_dt``, ``_publish_rate``, ``_loop_period``, ``_time_scale``), and on ``_fault``,
    ``_end_launch``, ``_notify``, ``_poll``, the ``_publish*`` methods and rclpy's ``Node``.
    """

    # --- clock --------------------------------------------------------------------------
    def _setup_clock(self) -> None:
        self._clock_monitor = ClockMonitor()
        guard_time_source(self, self._clock_monitor)  # a bad /clock is refused, never fatal
        self._clock_monitor.activated(self.get_clock().ros_time_is_active)
        self._clock_base_ns = self.get_clock().now().nanoseconds
        self._mono_base_ns = time.monotonic_ns()
        self._boot_ns = self._clock_base_ns

    def _sim_time(self) -> bool:
        """The node follows /clock (use_sim_time, and not its own scaled clock)."""
        return self._time_scale == 1.0 and self.get_clock().ros_time_is_active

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

    def _in_twin(self, fn, *args, withdraw: bool = True):
        """Run ``fn(*args)`` in the twin thread and return its result (directly if already there).

        The twin thread takes jobs in order. One it has not taken within the job timeout
        (``timing.JOB_TIMEOUT``) is withdrawn — it will never run — and ``JobWithdrawnError`` says
        so; one it has taken is waited for to its end, so the answer is its outcome (a "try
        again" that ran anyway armed the twin, issue 13). ``withdraw=False`` (values rclpy has
        stored already): a job not yet taken stays queued and TimeoutError is raised.
        """
        if not self._running or threading.current_thread() is self._thread:
            return fn(*args)
        future: Future = Future()
        self._jobs.put((fn, args, future))
        self._wake.set()
        timeout = self._stall.answer_timeout
        try:
            return future.result(timeout=timeout)
        except TimeoutError:
            pass
        if withdraw and future.cancel():  # atomic with the twin thread's taking it (Future's lock)
            raise JobWithdrawnError(f"the twin thread did not take it within {timeout:g} s (withdrawn: it will not run)")
        if not withdraw and not future.running() and not future.done():
            raise TimeoutError(f"the twin thread did not take it within {timeout:g} s (queued: it runs when the thread does)")
        return future.result()  # taken: its outcome is the answer, however long it runs

    def _run_jobs(self) -> None:
        if self._jobs.empty():  # the usual case, 500-1000 times a second: no exception raised
            return
        while True:
            stalled = self._stalled_jobs < self._stall.jobs  # test only (injected_stall.py)
            if stalled and not self._jobs.empty():
                time.sleep(self._stall.before)
            try:
                fn, args, future = self._jobs.get_nowait()
            except queue.Empty:
                return
            if stalled:
                self._stalled_jobs += 1
            if not future.set_running_or_notify_cancel():
                continue  # withdrawn by its caller: it timed out waiting and was told so
            if stalled:
                time.sleep(self._stall.during)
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
        """The name check, the observers' poll and /diagnostics, when due (``now``: monotonic s)."""
        check = self._name_check
        if now >= check.due and check.refusal is None:
            # a refusal: main() logs it and exits with status 2 (logged there, in the main thread
            # before its stderr line: logged here, rcl's line could land inside that line)
            check.observe(self.get_fully_qualified_node_names().count(check.fqn), now)
        mono, schedule = time.monotonic, self._schedule
        timed = self._stepping()  # the longest runs are those of a launch (the loop status's longest_*)
        if now >= self._next_poll:
            start = mono()  # not from ``now``: the name check above is no part of the poll
            self._poll()
            self._next_poll = _next_time(self._next_poll, now, POLL_PERIOD)
            if timed:
                schedule.worked("poll", mono() - start)
        if now >= self._next_diag:
            start = mono()
            self._publish_diagnostics()
            self._next_diag = _next_time(self._next_diag, now, DIAGNOSTICS_PERIOD)
            if timed:
                schedule.worked("diagnostics", mono() - start)

    def _run_stepping(self) -> None:
        """While the physics runs: the stepping loop, with the CPU latency request held (cheap
        wake-ups, ``cpu_latency.py`` says why) until it ends (settled, fault or stop).

        Also for that time only (issue 14 item 22): no garbage collection. A pass runs in
        whichever thread allocates and holds the GIL throughout; main.py freezes what exists at
        start, but a full pass over what the launches made could still land inside the loop.
        Re-enabled when the physics ends (a launch's cyclic garbage waits until then; what is
        not cyclic is freed at once by reference counting as always).

        Not changed: the GIL switch interval (CPython's 5 ms). A shorter one was tried and
        dropped: the twin thread, asked to let go more often, then waits until the other
        thread is scheduled, which on a loaded machine is the longer wait.
        """
        self._cpu_latency.hold()
        collecting = gc.isenabled()
        gc.disable()
        try:
            self._run_stepping_loop()
        finally:
            if collecting:
                gc.enable()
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
        schedule = self._schedule
        while self._running and self._stepping():
            start = mono()
            self._run_due_steps()
            if clock:
                self._publish_clock()
            now = mono()
            if self._stepping():  # the pass that ended the launch (report, log file) held up no step
                schedule.worked("steps", now - start)
            if not self._jobs.empty():
                self._run_jobs()
                start, now = now, mono()
                schedule.worked("jobs", now - start)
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
        # LAUNCHED before the launch ends, as FAULT and an abort's SAFE are: the launch file
        # holds the launch's last state change (~/state, ~/transitions) too
        self._sm.event("settled", f"{reason} at t = {stepper.t:.3f} s")
        self._end_launch(reason, result, stamp)

