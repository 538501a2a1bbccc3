"""Run scenario files against a twin: started for each scenario (``--start``) or a running one (``--attach``).

``run_scenario`` executes the steps in order through a ``TwinClient`` (and a ``GroundStation``
for ``mavlink`` steps) and returns a ``ScenarioOutcome``: ``passed``, ``failed`` (an expectation
did not hold: the message names the step, what was expected and what came) or ``error`` (the
twin did not start, crashed, or printed a traceback). ``catapult-twin scenario`` is the CLI.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .domains import free_udp_port
from .scenario_file import DIAGNOSTIC_LEVELS, Scenario, Step


class StepFailedError(Exception):
    """An expectation did not hold (the message: what was expected, what came)."""


@dataclass
class ScenarioOutcome:
    """What came of one scenario."""

    scenario: Scenario
    status: str = "passed"  #: passed | failed | error
    message: str = ""  #: one line, for failed and error
    detail: str = ""  #: more text (the twin's stderr tail)
    log: list[str] = field(default_factory=list)  #: a line per step run
    duration: float = 0.0  #: wall s

    @property
    def passed(self) -> bool:
        return self.status == "passed"


def _within(expected: tuple[float, float], got: float) -> bool:
    value, tol = expected
    return got is not None and not math.isnan(got) and abs(got - value) <= tol


def _pm(expected: tuple[float, float], unit: str = "") -> str:
    return f"{expected[0]:g} ± {expected[1]:g}{' ' + unit if unit else ''}"


class _Runner:
    def __init__(self, twin, gcs_url: str | None, say: Callable[[str], None]):
        from .twin_client import TwinFaultError, TwinTimeoutError

        self.twin, self.gcs_url, self.say = twin, gcs_url, say
        self.gcs = None
        self.waits = (TwinFaultError, TwinTimeoutError)

    def close(self) -> None:
        if self.gcs is not None:
            self.gcs.close()

    def run(self, step: Step) -> str:
        """Run one step; a short text of what came. StepFailedError when an expectation did not hold."""
        return getattr(self, f"_{step.kind}")(step.args)

    def _call(self, a: dict) -> str:
        result = self.twin.command(a["command"])
        got = "accepted" if result.success else "refused"
        if got != a["expect"]:
            raise StepFailedError(f"expected {a['command']} to be {a['expect']}, got {got}: {result.message}")
        if a["message"] is not None and a["message"] not in result.message:
            raise StepFailedError(f"expected the answer to contain {a['message']!r}, got {result.message!r}")
        return result.message

    def _set(self, a: dict) -> str:
        from .twin_client import ParameterRefusedError

        try:
            self.twin.set_params(a["values"])
        except ParameterRefusedError as exc:
            raise StepFailedError(f"expected the node to take {a['values']}, got refused: {exc}") from None
        return "set"

    _fault = _set

    def _sleep(self, a: dict) -> str:
        time.sleep(a["seconds"])
        return "slept"

    def _wait(self, a: dict) -> str:
        return self._state(a)

    def _state(self, a: dict) -> str:
        try:
            self.twin.wait_for_state(a["state"], a["within"])
        except self.waits as exc:
            raise StepFailedError(f"expected state {a['state']} within {a['within']:g} s, got {self.twin.state}: {exc}") from None
        return a["state"]

    def _expect(self, a: dict) -> str:
        return getattr(self, f"_{a['what']}")(a)

    def _launch_speed(self, a: dict) -> str:
        expected = a["expected"]
        try:
            got = self.twin.launch_speed(a["within"])
        except self.waits as exc:
            if expected is None:
                return "no launch speed"
            raise StepFailedError(
                f"expected a launch speed of {_pm(expected, 'm/s')} within {a['within']:g} s, got none: {exc}"
            ) from None
        if expected is None:
            raise StepFailedError(f"expected no launch speed, got {got:.4f} m/s")
        if not _within(expected, got):
            raise StepFailedError(f"expected a launch speed of {_pm(expected, 'm/s')}, got {got:.4f} m/s")
        return f"{got:.4f} m/s"

    def _check_values(self, kind: str, values: dict, checks: dict) -> None:
        from ..model.results import UNITS

        for key, want in checks.items():
            if key not in values:
                raise StepFailedError(f"expected {kind} value {key}, got none (values: {', '.join(values)})")
            got = values[key]
            if isinstance(want, tuple):
                if not isinstance(got, float) or not _within(want, got):
                    raise StepFailedError(f"expected {kind} {key} = {_pm(want, UNITS.get(key, ''))}, got {got!r}")
            elif isinstance(want, bool):
                if got is not want:
                    raise StepFailedError(f"expected {kind} {key} = {want}, got {got!r}")
            elif key == "message":
                if want not in str(got):
                    raise StepFailedError(f"expected the {kind} message to contain {want!r}, got {got!r}")
            elif str(got) != str(want):
                raise StepFailedError(f"expected {kind} {key} = {want!r}, got {got!r}")

    def _checked(self, kind: str, what: str, fetch, a: dict) -> dict:
        """``fetch(within)``'s values (None as NaN) checked against ``a["checks"]``; ``what`` names it in a failure."""
        try:
            got = fetch(a["within"])
        except self.waits as exc:
            raise StepFailedError(f"expected {what} within {a['within']:g} s, got none: {exc}") from None
        self._check_values(kind, {k: (math.nan if v is None else v) for k, v in got.items()}, a["checks"])
        return got

    def _report(self, a: dict) -> str:
        self._checked("report", "a launch report", self.twin.report, a)
        return "report as expected"

    def _prediction(self, a: dict) -> str:
        return self._checked("prediction", "a prediction", self.twin.prediction, a)["message"]

    def _diagnostics(self, a: dict) -> str:
        end = time.monotonic() + a["within"]
        fresh = False
        while True:
            left = end - time.monotonic()
            try:
                diag = self.twin.diagnostics(max(left, 0.1), fresh=fresh)
            except self.waits as exc:
                raise StepFailedError(f"expected /diagnostics within {a['within']:g} s, got none: {exc}") from None
            mismatch = self._diagnostics_mismatch(diag, a["checks"])
            if mismatch is None:
                return "diagnostics as expected"
            if time.monotonic() >= end:
                raise StepFailedError(f"expected {mismatch[0]} within {a['within']:g} s, got {mismatch[1]}")
            fresh = True

    @staticmethod
    def _diagnostics_mismatch(diag: dict, checks: dict) -> tuple[str, str] | None:
        levels = {v: k for k, v in DIAGNOSTIC_LEVELS.items()}
        for key, want in checks.items():
            status, _, value = key.partition(".")
            st = diag.get(status)
            if st is None:
                return f"diagnostics status {status!r}", f"no such status (statuses: {', '.join(diag)})"
            if value == "message":
                if want not in st.message:
                    return f"{status} message containing {want!r}", repr(st.message)
            elif value == "level":
                if st.level != want:
                    return f"{status} level {levels.get(want, want)}", f"{levels.get(st.level, st.level)} ({st.message!r})"
            elif st.values.get(value) != want:
                return f"{key} = {want!r}", repr(st.values.get(value, "no such value"))
        return None

    def _pressure(self, a: dict) -> str:
        if "silent_for" in a:
            readings = self.twin.pressure_readings(a["silent_for"])
            if readings:
                raise StepFailedError(
                    f"expected no ~/pressure for {a['silent_for']:g} s, got {len(readings)} readings (first {readings[0]:.0f} Pa)"
                )
            return "silent"
        end = time.monotonic() + a["within"]
        last = None
        while time.monotonic() < end:
            readings = self.twin.pressure_readings(min(0.2, max(0.0, end - time.monotonic())))
            for p in readings:
                last = p
                if _within(a["expected"], p):
                    return f"{p:.0f} Pa"
        got = "no reading" if last is None else f"{last:.0f} Pa"
        raise StepFailedError(f"expected ~/pressure {_pm(a['expected'], 'Pa')} within {a['within']:g} s, got {got}")

    def _mavlink(self, a: dict) -> str:
        from .gcs import GroundStation, MavlinkError, result_name

        if self.gcs_url is None:
            raise StepFailedError("a mavlink step needs the twin's MAVLink link (--mavlink URL with --attach)")
        if self.gcs is None:
            self.gcs = GroundStation(self.gcs_url)
        try:
            result = result_name(self.gcs.command(a["command"], a["params"], a["within"]))
        except MavlinkError as exc:
            raise StepFailedError(f"expected COMMAND_ACK {a['result']}, got none: {exc}") from None
        if result != a["result"]:
            raise StepFailedError(f"expected COMMAND_ACK {a['result']}, got {result}")
        return result


def run_steps(scenario: Scenario, twin, gcs_url: str | None = None, say: Callable[[str], None] = lambda _: None) -> list[str]:
    """Run every step on ``twin`` (a TwinClient); the log lines. StepFailedError names the failing step."""
    runner = _Runner(twin, gcs_url, say)
    log = []
    try:
        for step in scenario.steps:
            try:
                got = runner.run(step)
            except StepFailedError as exc:
                line = f"{step.label()}: {exc}"
                log.append(f"FAIL {line}")
                say(f"  FAIL {line}")
                raise StepFailedError(line) from None
            log.append(f"ok   {step.label()}: {got}")
            say(f"  ok   {step.label()}: {got}")
    finally:
        runner.close()
    return log


def run_scenario(
    scenario: Scenario,
    *,
    attach: str | None = None,
    client=None,
    gcs_url: str | None = None,
    time_scale: float | None = None,
    log_dir: str | Path | None = None,
    start_timeout: float = 30.0,
    say: Callable[[str], None] = lambda _: None,
) -> ScenarioOutcome:
    """Run one scenario: on a twin of its own, started from its ``start`` block (``time_scale``
    overriding), or on a running twin: the node ``attach`` (a TwinClient of this process's
    ROS_DOMAIN_ID) or ``client`` (a TwinClient, e.g. the pytest fixture's, left open), with the
    scenario's ``start.params`` and ``charge`` set first. ``gcs_url``: the ground station's MAVLink
    URL for ``mavlink`` steps of a running twin (a started one gets its own link)."""
    from .process import TwinProcess, TwinStartError
    from .twin_client import TwinClient, TwinError

    outcome = ScenarioOutcome(scenario)
    began = time.monotonic()
    proc = None
    own_client = client is None
    try:
        if client is None and attach is None:
            if scenario.uses_mavlink:
                twin_url = f"udpout:127.0.0.1:{free_udp_port()}"
                from .gcs import gcs_url_for

                gcs_url = gcs_url_for(twin_url)
            else:
                twin_url = None
            start = scenario.start
            proc = TwinProcess(
                start.params,
                mavlink_url=twin_url,
                time_scale=start.time_scale if time_scale is None else time_scale,
                charge=start.charge,
                log_dir=log_dir,
            )
            proc.start()
            client = proc.connect(start_timeout)
        else:
            if client is None:
                client = TwinClient(attach, connect_timeout=start_timeout)
            client.set_params({**scenario.start.params, "charge.instant": scenario.start.charge == "instant"})
        outcome.log = run_steps(scenario, client, gcs_url, say)
    except StepFailedError as exc:
        outcome.status, outcome.message = "failed", str(exc)
    except (TwinError, TwinStartError, OSError, ValueError) as exc:
        outcome.status, outcome.message = "error", f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
        outcome.detail = str(exc)
    finally:
        if client is not None and own_client:
            client.close()
        if proc is not None:
            proc.stop()
            problems = proc.problems()
            if problems:
                if outcome.passed:
                    outcome.status, outcome.message = "error", problems[0].splitlines()[0]
                outcome.detail = "\n".join([outcome.detail, *problems]).strip()
            if outcome.status != "passed":
                outcome.detail = f"{outcome.detail}\n--- twin stderr ---\n{proc.stderr_tail()}".strip()
    outcome.duration = time.monotonic() - began
    return outcome
