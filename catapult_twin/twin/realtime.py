"""``TwinThread``: the real-time driver of the core, on a wall clock, in a thread of its own.

It hands jobs over from other threads (``run``: a ROS service or parameter request), runs the
idle loop (charge updates, telemetry at ``publish_rate``, the observers' poll, /diagnostics)
and, while the physics runs, the lean stepping loop that wakes every ``loop_period`` and asks
the core for the steps due (``Twin.run_due_steps``). The ROS node and the MAVLink-only twin
both drive their core with it; the node's docstring (``node/twin_node.py``) describes the timing.
The clock (``now_ns``) and the publisher (subscriber counts, ``/clock``) are the driver's.
"""

from __future__ import annotations

import gc
import math
import os
import queue
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import Future
from typing import Protocol

from .core import Twin
from .cpu_latency import CpuLatencyRequest
from .injected_stall import InjectedStall
from .state_machine import FAULT
from .timing import CHARGE_TICK, CLOCK_PERIOD, DIAGNOSTICS_PERIOD, POLL_PERIOD
from .timing import next_time as _next_time


class JobWithdrawnError(TimeoutError):
    """A job the twin thread did not take in time: withdrawn, it never runs."""


class Clock(Protocol):
    """The driver's clock: ``now_ns()``, node-clock ns."""

    def now_ns(self) -> int: ...


class LoopPublisher(Protocol):
    """What the loop asks of the driver's publisher."""

    clock_source: bool  #: the driver publishes /clock (its own scaled clock)

    def refresh_if_due(self) -> None: ...

    def publish_clock(self, now_ns: int) -> None: ...


class TwinThread:
    """The one thread that calls the core (and so every observer hook), with its schedule."""

    def __init__(
        self,
        twin: Twin,
        clock: Clock,
        publisher: LoopPublisher,
        ok: Callable[[], bool],
        logger,
        name_check: Callable[[float], None],
        diagnostics: Callable[[], None],
        stall: InjectedStall,
        cpu_latency: CpuLatencyRequest,
        realtime_priority: int,
        stop_errors: tuple[type[Exception], ...] = (),
    ):
        """``name_check(now)``: the node's name check (it keeps its own due time; monotonic s);
        ``diagnostics()``: publish /diagnostics (called at ``DIAGNOSTICS_PERIOD``); ``ok()``: the
        driver still runs (False: the loop ends); ``stop_errors``: exceptions that end the loop
        quietly when ``ok()`` is False (a middleware shut down under a publish)."""
        self.twin, self.clock, self.pub = twin, clock, publisher
        self._ok, self._log, self._stop_errors = ok, logger, stop_errors
        self._name_check, self._diagnostics = name_check, diagnostics
        self.stall = stall
        self.stalled_jobs = 0
        self.cpu_latency = cpu_latency
        self._priority = realtime_priority
        self.internal_errors = 0
        self.jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._wake = threading.Event()
        self.running = False
        self.thread: threading.Thread | None = None
        self.next_poll = self.next_diag = 0.0
        self._clock_source = publisher.clock_source

    # --- start, stop, jobs --------------------------------------------------------------
    def start(self) -> None:
        """Start the twin thread."""
        self.running = True
        self.thread = threading.Thread(target=self._loop, name="twin", daemon=True)
        self.thread.start()

    def stop(self) -> None:
        """Stop the twin thread and wait for it (a few ms)."""
        self.running = False
        self._wake.set()
        if self.thread is not None:
            self.thread.join(timeout=5.0)

    def in_thread(self) -> bool:
        """The caller is the twin thread, or it is not running (then the caller may call the core)."""
        return not self.running or threading.current_thread() is self.thread

    def run(self, fn, *args, withdraw: bool = True):
        """Run ``fn(*args)`` in the twin thread and return its result (directly if already there).

        The twin thread takes jobs in order. One it has not taken within the job timeout
        (``timing.JOB_TIMEOUT``) is withdrawn — it will never run — and ``JobWithdrawnError`` says
        so; one it has taken is waited for to its end, so the answer is its outcome (a "try
        again" that ran anyway would have armed the twin behind the caller's back).
        ``withdraw=False`` (values rclpy has stored already): a job not yet taken stays queued
        and TimeoutError is raised.
        """
        if self.in_thread():
            return fn(*args)
        future: Future = Future()
        self.jobs.put((fn, args, future))
        self._wake.set()
        timeout = self.stall.answer_timeout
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
        if self.jobs.empty():  # the usual case, 500-1000 times a second: no exception raised
            return
        while True:
            stalled = self.stalled_jobs < self.stall.jobs  # test only (injected_stall.py)
            if stalled and not self.jobs.empty():
                time.sleep(self.stall.before)
            try:
                fn, args, future = self.jobs.get_nowait()
            except queue.Empty:
                return
            if stalled:
                self.stalled_jobs += 1
            if not future.set_running_or_notify_cancel():
                continue  # withdrawn by its caller: it timed out waiting and was told so
            if stalled:
                time.sleep(self.stall.during)
            try:
                future.set_result(fn(*args))
            except Exception as exc:
                future.set_exception(exc)

    def _set_priority(self) -> None:
        """Real-time scheduling of this (the twin) thread if asked for and permitted."""
        prio = self._priority
        if prio <= 0:
            return
        try:  # Linux: pid 0 = the calling thread only
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            self._log.info(f"twin thread runs SCHED_FIFO priority {prio}")
        except (AttributeError, OSError) as exc:
            self._log.warning(f"realtime_priority = {prio} not applied ({exc}); normal scheduling")

    # --- the loops ----------------------------------------------------------------------
    def telemetry_round(self) -> None:
        """One telemetry round at the node clock's now (subscriber counts refreshed when due)."""
        self.pub.refresh_if_due()
        self.twin.telemetry_round(self.clock.now_ns())

    def _loop(self) -> None:
        """The twin thread: jobs, physics, telemetry, polls and diagnostics, each on its schedule."""
        self._set_priority()
        mono = time.monotonic
        twin = self.twin
        next_pub = self.next_poll = self.next_diag = mono()
        while self.running and self._ok():
            try:
                if twin.stepping:
                    self._run_stepping()  # until the physics ends (or the node stops)
                self._run_jobs()
                self._tick()
                now = mono()
                pub_period = 1.0 / twin.publish_rate
                if now >= next_pub:
                    if not twin.stepping:  # released by a job just now: the grid takes over
                        self.telemetry_round()
                    next_pub = _next_time(next_pub, now, pub_period)
                self._run_periodic(now)
                tick_wait = self.tick_wait()
                tick = mono() + tick_wait
                # what is due more often than telemetry rides on the telemetry wake-ups
                deadline = min(
                    next_pub,
                    self.next_diag,
                    self.next_poll if POLL_PERIOD < pub_period else math.inf,
                    tick if tick_wait < pub_period else math.inf,
                )
                if twin.stepping:  # released meanwhile (a job): no waiting
                    deadline = 0.0
            except Exception as exc:  # a bug must not silently stop the twin: fault and go on
                if isinstance(exc, self._stop_errors) and not self._ok():
                    break  # SIGINT/SIGTERM shut the context down under a middleware call: stopping
                self.internal_errors += 1
                if self.internal_errors <= 3:
                    self._log.error(f"twin thread error: {exc!r}\n{traceback.format_exc()}")
                try:
                    if twin.state != FAULT and self._ok():
                        twin.fault("internal", repr(exc), self.clock.now_ns())
                except Exception:
                    pass
                deadline = mono() + POLL_PERIOD
            wait = deadline - mono()
            if wait > 0.0:
                self._wake.wait(wait)
            self._wake.clear()

    def _run_periodic(self, now: float) -> None:
        """The node's periodic work (name check, /diagnostics) and the observers' poll, when due."""
        self._name_check(now)
        mono, schedule = time.monotonic, self.twin.schedule
        timed = self.twin.stepping  # the longest runs are those of a launch (the loop status's longest_*)
        if now >= self.next_poll:
            start = mono()  # not from ``now``: the name check above is no part of the poll
            self.twin.poll(self.clock.now_ns())
            self.next_poll = _next_time(self.next_poll, now, POLL_PERIOD)
            if timed:
                schedule.worked("poll", mono() - start)
        if now >= self.next_diag:
            start = mono()
            self._diagnostics()
            self.next_diag = _next_time(self.next_diag, now, DIAGNOSTICS_PERIOD)
            if timed:
                schedule.worked("diagnostics", mono() - start)

    def _run_stepping(self) -> None:
        """While the physics runs: the stepping loop, with the CPU latency request held (cheap
        wake-ups, ``cpu_latency.py`` says why) until it ends (settled, fault or stop).

        Also for that time only: no garbage collection. A pass runs in whichever thread
        allocates and holds the GIL throughout; main.py freezes what exists at start, but a
        full pass over what the launches made could still land inside the loop (a 20 ms step
        late). Re-enabled when the physics ends (a launch's cyclic garbage waits until then;
        what is not cyclic is freed at once by reference counting as always).

        Not changed: the GIL switch interval (CPython's 5 ms). A shorter one was tried and
        dropped: the twin thread, asked to let go more often, then waits until the other
        thread is scheduled, which on a loaded machine is the longer wait.
        """
        self.cpu_latency.hold()
        collecting = gc.isenabled()
        gc.disable()
        try:
            self._run_stepping_loop()
        finally:
            if collecting:
                gc.enable()
            self.cpu_latency.drop()

    def _run_stepping_loop(self) -> None:
        """The due steps (telemetry on their grid), then jobs, polls and diagnostics when due,
        then sleep to the next ``loop_period`` worth of steps.

        Kept this lean on purpose: it runs 500 times a second and each pass starts with cold
        caches; time.sleep costs ~13 µs less CPU than Event.wait, and a job (a service call,
        a parameter) waits at most one loop_period for it.
        """
        mono, sleep, thread_cpu = time.monotonic, time.sleep, time.thread_time
        twin, clock = self.twin, self.clock
        schedule = twin.schedule
        clock_source = self._clock_source
        while self.running and twin.stepping:
            start = mono()
            self.pub.refresh_if_due()
            twin.run_due_steps(clock.now_ns())
            if clock_source:
                self.pub.publish_clock(clock.now_ns())
            now = mono()
            if twin.stepping:  # the pass that ended the launch (report, log file) held up no step
                schedule.worked("steps", now - start)
            if not self.jobs.empty():
                self._run_jobs()
                start, now = now, mono()
                schedule.worked("jobs", now - start)
            if now >= self.next_poll:
                if not self._ok():  # shut down under us (checked at 100 Hz, not every pass)
                    return
                self._run_periodic(now)
            if twin.stepping:
                wait = self.tick_wait()
                if wait > 0.0:
                    cpu, target = thread_cpu(), mono() + wait
                    sleep(wait)
                    schedule.woke(mono() - target, clock.now_ns(), thread_cpu() - cpu)

    def tick_wait(self) -> float:
        """Wall seconds until the twin thread must run the physics again."""
        twin = self.twin
        if twin.stepping:
            s, dt, scale = twin.schedule, twin.physics_dt, twin.time_scale
            period = max(float(twin.value("loop_period")), dt / scale)  # at least one step per wake-up
            batch = max(1, round(period * scale / dt))
            due = s.step_stamp_ns(s.steps + batch) - self.clock.now_ns()
            return min(period, max(0.0, due * 1e-9 / scale))
        if self._clock_source:
            return CLOCK_PERIOD
        return CHARGE_TICK

    def _tick(self) -> None:
        self.twin.advance(self.clock.now_ns())
        if self._clock_source:
            self.pub.publish_clock(self.clock.now_ns())
