"""``InProcessTwin``: the twin's core in this process, in virtual time, with ``TwinClient``'s methods.

For launch-logic tests that need neither DDS nor wall time: the same ``Twin`` the node runs,
driven on a virtual clock that advances as fast as the CPU allows, the way the real-time loop
drives it (charge updates every ``CHARGE_TICK``, telemetry at ``publish_rate``, the plug-ins'
poll at 100 Hz, while the physics runs a wake-up every ``loop_period`` that runs the steps due).
A wait (``wait_for_state``, ``launch_speed``, ``report``) advances the virtual clock until what
it waits for has happened or ``timeout`` virtual seconds have passed; ``advance(seconds)``
moves it on by hand. Answers and errors are ``TwinClient``'s (``CommandResult``,
``TwinTimeoutError``, ``TwinFaultError``, ``ParameterRefusedError`` with the node's words,
"did you mean ..." included). Imports no rclpy. docs/testing.md shows it beside the fixture.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from ..model import LaunchResult, config
from ..model.results import NUMERIC_FIELDS, RESULT_FIELDS
from ..plugin_api.events import TwinObserver
from ..twin.core import Twin
from ..twin.keys import known_keys
from ..twin.outlet import Outlet
from ..twin.state_machine import FAULT, STATES, Transition
from ..twin.timing import CHARGE_TICK, POLL_PERIOD
from .errors import ParameterRefusedError, TwinFaultError, TwinTimeoutError
from .records import CommandMethods, CommandResult, state_reached

#: LaunchResult fields that are text (the rest are numbers): as ``TwinClient.report`` gives them.
TEXT_FIELDS = tuple(f for f in RESULT_FIELDS if f not in NUMERIC_FIELDS)
#: The virtual clock's start, ns (any fixed value: the same run gives the same stamps).
START_NS = 1_000_000_000_000


class _Recorder(Outlet):
    """What the core published, numbered in order (as the client's subscriptions number it)."""

    def __init__(self):
        self.seq = 0
        self.states: list[tuple[int, str, int]] = []  # (seq, state, stamp_ns)
        self.transitions: list[tuple[int, Transition, int]] = []
        self.launch_speeds: list[tuple[int, float, int]] = []
        self.reports: list[tuple[int, LaunchResult, int]] = []
        self.predictions: list[tuple[int, tuple[LaunchResult, str | None], int]] = []
        self.telemetry_rounds = 0

    def _add(self, kind: list, value: Any, stamp_ns: int) -> None:
        self.seq += 1
        kind.append((self.seq, value, stamp_ns))

    def state(self, state: str, stamp_ns: int) -> None:
        self._add(self.states, state, stamp_ns)

    def transition(self, t: Transition, sequence: int, launch_number: int, stamp_ns: int) -> None:
        self._add(self.transitions, t, stamp_ns)

    def telemetry(self, twin: Twin, sample, stamp_ns: int) -> None:
        self.telemetry_rounds += 1

    def launch_speed(self, speed: float, stamp_ns: int) -> None:
        self._add(self.launch_speeds, speed, stamp_ns)

    def prediction(self, twin: Twin, result: LaunchResult, reason: str | None, stamp_ns: int) -> None:
        self._add(self.predictions, (result, reason), stamp_ns)

    def report(self, twin: Twin, result: LaunchResult, stamp_ns: int) -> None:
        self._add(self.reports, result, stamp_ns)


class InProcessTwin(CommandMethods):
    """The core in virtual time; the methods and answers of ``TwinClient``."""

    def __init__(
        self,
        values: Mapping[str, Any] | None = None,
        *,
        params_file: str | None = None,
        observers: Iterable[TwinObserver] = (),
        node_name: str = "/catapult",
    ):
        """``values``: key -> value (node parameter names), over ``params_file`` (a ROS 2 parameters
        file, the node's), over the defaults. ConfigError naming key and range on a bad one."""
        from ..standalone.params_file import read_params_file, validate

        given = read_params_file(params_file) if params_file else {}
        given.update(values or {})
        checked = validate(given, {})
        self.node_name = node_name
        self.now_ns = START_NS
        self.out = _Recorder()
        self.twin = Twin(checked, outlet=self.out, observers=observers, time_scale=1.0)
        self.out.state(self.twin.state, self.now_ns)
        self._launch_mark = 0
        self._arm_seq = 0
        self._next_pub = self._next_poll = 0.0

    # --- time ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Virtual seconds since the start."""
        return (self.now_ns - START_NS) * 1e-9

    def _tick(self) -> None:
        """One wake-up of the real-time loop, on the virtual clock."""
        twin = self.twin
        if twin.stepping:
            self.now_ns += round(max(float(twin.value("loop_period")), twin.physics_dt) * 1e9)
            twin.run_due_steps(self.now_ns)
        else:
            self.now_ns += round(CHARGE_TICK * 1e9)
            twin.advance(self.now_ns)
            t = self.time
            if t >= self._next_pub and not twin.stepping:
                twin.telemetry_round(self.now_ns)
                self._next_pub = t + 1.0 / twin.publish_rate
        t = self.time
        if t >= self._next_poll:
            twin.poll(self.now_ns)
            self._next_poll = t + POLL_PERIOD

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` of virtual time pass."""
        end = self.now_ns + round(seconds * 1e9)
        while self.now_ns < end:
            self._tick()

    def _wait(self, predicate: Callable[[], Any], timeout: float, what: str):
        end = self.now_ns + round(timeout * 1e9)
        while True:
            value = predicate()
            if value:
                return value
            if self.now_ns >= end:
                raise TwinTimeoutError(what, timeout, self.state, self.node_name)
            self._tick()

    # --- what the client reads ----------------------------------------------------------
    @property
    def state(self) -> str:
        """The state now (``~/state``)."""
        return self.twin.state

    def _fault_error(self, what: str) -> TwinFaultError:
        text = "; ".join(self.twin.faults) or "no reason given"
        return TwinFaultError(f"{self.node_name} went to FAULT while waiting for {what}: {text}")

    def wait_for_state(self, state: str, timeout: float = 10.0) -> str:
        """Until the twin is in ``state`` or has passed through it since the call began (virtual s);
        TwinFaultError at once on FAULT (unless FAULT is awaited), TwinTimeoutError after ``timeout``."""
        if state not in STATES:
            raise ValueError(f"unknown state {state!r}: one of {', '.join(STATES)}")
        start = self.out.states[-1][0]

        def reached():
            done = state_reached(self.out.states, state, start)
            if done is None:
                raise self._fault_error(f"state {state}")
            return done

        self._wait(reached, timeout, f"state {state}")
        return state

    def _since_launch(self, kind: list, timeout: float, what: str):
        def find():
            if kind and kind[-1][0] > self._launch_mark:
                return kind[-1]
            states = self.out.states
            if states[-1][1] == FAULT and states[-1][0] > self._launch_mark:
                raise self._fault_error(what)
            return None

        return self._wait(find, timeout, what)[1]

    def launch_speed(self, timeout: float = 10.0) -> float:
        """The current launch's launch speed, m/s (the one under way, else the last; ``~/launch_speed``)."""
        return self._since_launch(self.out.launch_speeds, timeout, "the launch speed (~/launch_speed)")

    def report(self, timeout: float = 30.0) -> dict[str, float | str | None]:
        """The current launch's report: every LaunchResult field (None where NaN; ``outcome`` as text)."""
        result = self._since_launch(self.out.reports, timeout, "the launch report (~/launch_report)")
        out: dict[str, float | str | None] = {}
        for name in RESULT_FIELDS:
            value = getattr(result, name)
            out[name] = value if name in TEXT_FIELDS else (None if isinstance(value, float) and math.isnan(value) else float(value))
        return out

    def prediction(self) -> dict[str, Any]:
        """The last arm's prediction: every LaunchResult field, ``accepted`` and ``message``."""
        if not self.out.predictions:
            raise TwinTimeoutError("the arm prediction (~/predicted_launch)", 0.0, self.state, self.node_name)
        result, reason = self.out.predictions[-1][1]
        out: dict[str, Any] = {name: getattr(result, name) for name in RESULT_FIELDS}
        out["accepted"] = reason is None
        out["message"] = "arm accepted" if reason is None else f"arm refused: {reason}"
        return out

    # --- commands -----------------------------------------------------------------------
    def command(self, name: str, timeout: float | None = None) -> CommandResult:
        """A state-machine command (arm, release, abort, reset, clear_fault): the twin's answer."""
        seq = self.out.seq
        result = self.twin.command(name, "test", self.now_ns)
        if name == "arm" and result.accepted:
            self._launch_mark = max(self._launch_mark, seq)
        return CommandResult(result.accepted, result.message)


    # --- parameters ---------------------------------------------------------------------
    def get_params(self, *names: str) -> dict[str, Any]:
        """Current values of the named keys."""
        return {n: self.twin.value(n) for n in names}

    def set_params(self, values: Mapping[str, Any] | None = None, /, **kw: Any) -> None:
        """Set keys atomically; ParameterRefusedError with the node's reason (nothing applied)."""
        items = {**(values or {}), **kw}
        known = known_keys({})
        unknown = [n for n in items if n not in known]
        if unknown:
            raise ParameterRefusedError(
                "; ".join(f"{config.unknown_key(n, None, known)} (not a parameter of this node)" for n in unknown)
            )
        reason = self.twin.refusal(items)
        if reason:
            raise ParameterRefusedError(reason)
        self.twin.apply(items, self.now_ns)


    def close(self) -> None:
        """End a launch still open (``shutdown``) and close the observers."""
        self.twin.close("shutdown", self.now_ns)

    def __enter__(self) -> InProcessTwin:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

