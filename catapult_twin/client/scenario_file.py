"""Scenario files (YAML): parsed and validated once, every error naming its file and line.

A scenario is a list of steps, optionally under a mapping with ``name``, ``description`` and
``start`` (how ``--start`` runs the twin: ``time_scale``, ``charge``, ``params``)::

    name: nominal launch
    start: {time_scale: 10.0, charge: instant}
    steps:
      - call: arm
      - wait: {state: ARMED, within: 5}
      - call: release
      - expect: {launch_speed: [17.52, 0.05]}

Steps (docs/testing.md has the full table): ``call``, ``set``, ``fault``, ``wait``, ``expect``,
``sleep``, ``mavlink``. Times are wall seconds. A malformed file raises ``ScenarioFileError``
whose text is one line, ``FILE:LINE: what is wrong`` (line numbers from yaml's node marks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .twin_client import COMMANDS, STATES

STEP_KINDS = ("call", "set", "fault", "wait", "expect", "sleep", "mavlink")
EXPECT_KINDS = ("state", "launch_speed", "report", "prediction", "diagnostics", "pressure")
#: Default ``within`` of a wait or an expectation, wall s.
DEFAULT_WITHIN = {"state": 1.0, "launch_speed": 15.0, "report": 30.0, "prediction": 5.0, "diagnostics": 3.0, "pressure": 3.0}
DEFAULT_WAIT = 10.0
#: Default wait for a COMMAND_ACK, wall s.
DEFAULT_MAVLINK_WITHIN = 5.0
MAVLINK_PARAMS = tuple(f"param{i}" for i in range(1, 8))
DIAGNOSTIC_LEVELS = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}


class ScenarioFileError(ValueError):
    """A malformed scenario file: ``str()`` is ``FILE:LINE: message``, one line."""

    def __init__(self, path: str | Path, line: int | None, message: str):
        self.path, self.line, self.message = str(path), line, message
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {message}")


class _Map(dict):
    """A YAML mapping that remembers its line and each key's line (1-based)."""

    line = 0
    key_lines: dict


class _List(list):
    """A YAML sequence that remembers its line and each item's line (1-based)."""

    line = 0
    item_lines: list


class _Loader(yaml.SafeLoader):
    pass


def _mapping(loader: _Loader, node: yaml.MappingNode) -> _Map:
    loader.flatten_mapping(node)
    out = _Map()
    out.line, out.key_lines = node.start_mark.line + 1, {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, (str, int, float, bool)):
            raise yaml.MarkedYAMLError(problem="a key must be a plain name", problem_mark=key_node.start_mark)
        if key in out:
            raise yaml.MarkedYAMLError(problem=f"duplicate key {key!r}", problem_mark=key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=True)
        out.key_lines[key] = key_node.start_mark.line + 1
    return out


def _sequence(loader: _Loader, node: yaml.SequenceNode) -> _List:
    out = _List(loader.construct_object(child, deep=True) for child in node.value)
    out.line, out.item_lines = node.start_mark.line + 1, [child.start_mark.line + 1 for child in node.value]
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _sequence)


@dataclass(frozen=True)
class Step:
    """One step: its kind, normalised arguments, and where it is (number from 1, file line)."""

    number: int
    line: int
    kind: str
    args: dict[str, Any]
    text: str  #: the step as written, short (for messages)

    def label(self) -> str:
        return f"step {self.number} (line {self.line}, {self.text})"


@dataclass(frozen=True)
class StartSpec:
    """How ``--start`` runs the twin for this scenario."""

    time_scale: float = 1.0
    charge: str = "real"
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    path: str
    name: str
    description: str
    start: StartSpec
    steps: tuple[Step, ...]

    @property
    def uses_mavlink(self) -> bool:
        return any(s.kind == "mavlink" for s in self.steps)


def _number(value: Any, err, what: str, lo: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < lo:
        err(f"{what} must be a number >= {lo:g}, got {value!r}")
    return float(value)


def _tolerance(value: Any, err, what: str) -> tuple[float, float]:
    """``[expected, tolerance]`` -> (expected, tolerance)."""
    if not isinstance(value, list) or len(value) != 2:
        err(f"{what} must be [expected, tolerance], got {value!r}")
    expected = _number(value[0], err, f"{what} expected value", lo=-math.inf)
    return expected, _number(value[1], err, f"{what} tolerance")


def _mapping_of(value: Any, err, what: str) -> _Map:
    if not isinstance(value, dict) or not value:
        err(f"{what} must be a non-empty mapping, got {value!r}")
    return value


def _only(mapping: dict, allowed: tuple[str, ...], err, what: str) -> None:
    extra = [k for k in mapping if k not in allowed]
    if extra:
        line = getattr(mapping, "key_lines", {}).get(extra[0])
        message = f"{what}: unknown key {extra[0]!r} (allowed: {', '.join(allowed)})"
        err(message, line) if line else err(message)


def _state(value: Any, err) -> str:
    if value not in STATES:
        err(f"unknown state {value!r} (one of {', '.join(STATES)})")
    return value


def _params(value: Any, err, what: str, prefix: str = "") -> dict[str, Any]:
    mapping = _mapping_of(value, err, what)
    out = {}
    for key, v in mapping.items():
        if not isinstance(key, str) or not key:
            err(f"{what}: a parameter name must be a string, got {key!r}")
        if not isinstance(v, (str, int, float, bool)):
            err(f"{what}: {key} must be a single value, got {v!r}")
        out[key if not prefix or key.startswith(prefix) else prefix + key] = v
    return out


def _expect(value: Any, err) -> tuple[dict[str, Any], str]:
    spec = _mapping_of(value, err, "expect")
    kinds = [k for k in spec if k in EXPECT_KINDS]
    if len(kinds) != 1:
        err(f"expect needs exactly one of {', '.join(EXPECT_KINDS)}, got {', '.join(map(str, spec)) or 'none'}")
    kind = kinds[0]
    _only(spec, (kind, "within", "for"), err, f"expect {kind}")
    within = _number(spec.get("within", DEFAULT_WITHIN[kind]), err, "within")
    target = spec[kind]
    args: dict[str, Any] = {"what": kind, "within": within}
    if kind == "state":
        args["state"] = _state(target, err)
        return args, f"expect state {target}"
    if kind == "launch_speed":
        args["expected"] = None if target in (None, "none") else _tolerance(target, err, "launch_speed")
        return args, f"expect launch_speed {target}"
    if kind == "pressure":
        if target == "silent":
            args["silent_for"] = _number(spec.get("for", 1.0), err, "for")
        else:
            args["expected"] = _tolerance(target, err, "pressure")
        return args, f"expect pressure {target}"
    checks = {}
    from ..model.results import RESULT_FIELDS

    for key, v in _mapping_of(target, err, f"expect {kind}").items():
        if kind == "report" and key not in RESULT_FIELDS:
            err(f"expect report: {key!r} is not a LaunchResult field (one of {', '.join(RESULT_FIELDS)})")
        if kind == "diagnostics":
            if not isinstance(key, str) or "." not in key:
                err(f"expect diagnostics: {key!r} must be STATUS.KEY, STATUS.message or STATUS.level (e.g. faults.cause)")
            if key.endswith(".level") and v not in DIAGNOSTIC_LEVELS and v not in DIAGNOSTIC_LEVELS.values():
                err(f"expect diagnostics: {key} must be one of {', '.join(DIAGNOSTIC_LEVELS)}, got {v!r}")
            checks[key] = DIAGNOSTIC_LEVELS.get(v, v) if key.endswith(".level") else str(v)
        elif isinstance(v, (bool, str)):
            checks[key] = v
        else:
            checks[key] = _tolerance(v, err, f"{kind} {key}")
    args["checks"] = checks
    return args, f"expect {kind}"


def _mavlink(value: Any, err) -> tuple[dict[str, Any], str]:
    spec = _mapping_of(value, err, "mavlink")
    _only(spec, ("command", "result", "within", *MAVLINK_PARAMS), err, "mavlink")
    from pymavlink.dialects.v20 import common

    command = spec.get("command")
    commands = {e.name: n for n, e in common.enums["MAV_CMD"].items()}
    if isinstance(command, str):
        if command not in commands:
            err(f"mavlink: unknown command {command!r} (a MAV_CMD_* name of the common dialect)")
        number = commands[command]
    elif isinstance(command, int) and not isinstance(command, bool) and command >= 0:
        number = command
    else:
        err(f"mavlink: command must be a MAV_CMD_* name or number, got {command!r}")
    results = {e.name: n for n, e in common.enums["MAV_RESULT"].items()}
    result = spec.get("result", "MAV_RESULT_ACCEPTED")
    if result not in results:
        err(f"mavlink: unknown result {result!r} (one of {', '.join(results)})")
    params = [_number(spec.get(p, 0.0), err, p, lo=-math.inf) for p in MAVLINK_PARAMS]
    within = _number(spec.get("within", DEFAULT_MAVLINK_WITHIN), err, "within")
    text = f"mavlink {command}" + "".join(f" {p}={spec[p]}" for p in MAVLINK_PARAMS if p in spec)
    return {"command": number, "command_name": str(command), "params": params, "result": result, "within": within}, text


def _step(raw: Any, number: int, line: int, err) -> Step:
    if not isinstance(raw, dict) or len(raw) != 1:
        err(f"a step must be a mapping with one of {', '.join(STEP_KINDS)}, got {raw!r}")
    ((kind, value),) = raw.items()
    if kind not in STEP_KINDS:
        err(f"unknown step {kind!r} (one of {', '.join(STEP_KINDS)})")
    if kind == "call":
        spec = {"command": value} if isinstance(value, str) else _mapping_of(value, err, "call")
        _only(spec, ("command", "expect", "message"), err, "call")
        if spec.get("command") not in COMMANDS:
            err(f"call: unknown command {spec.get('command')!r} (one of {', '.join(COMMANDS)})")
        expect = spec.get("expect", "accepted")
        if expect not in ("accepted", "refused"):
            err(f"call: expect must be accepted or refused, got {expect!r}")
        message = spec.get("message")
        if message is not None and not isinstance(message, str):
            err(f"call: message must be a text, got {message!r}")
        args = {"command": spec["command"], "expect": expect, "message": message}
        text = f"call {spec['command']}" + ("" if expect == "accepted" else " (refused)")
    elif kind in ("set", "fault"):
        args = {"values": _params(value, err, kind, prefix="fault." if kind == "fault" else "")}
        text = f"{kind} " + ", ".join(f"{k}={v!r}" for k, v in args["values"].items())
    elif kind == "wait":
        spec = _mapping_of(value, err, "wait")
        _only(spec, ("state", "within"), err, "wait")
        args = {
            "what": "state",
            "state": _state(spec.get("state"), err),
            "within": _number(spec.get("within", DEFAULT_WAIT), err, "within"),
        }
        text = f"wait state {args['state']}"
    elif kind == "expect":
        args, text = _expect(value, err)
    elif kind == "sleep":
        args = {"seconds": _number(value, err, "sleep")}
        text = f"sleep {args['seconds']:g}"
    else:
        args, text = _mavlink(value, err)
    return Step(number, line, kind, args, text)


def parse(text: str, path: str | Path = "<scenario>") -> Scenario:
    """A validated Scenario from YAML ``text``; ScenarioFileError naming the line otherwise."""
    try:
        doc = yaml.load(text, Loader=_Loader)  # _Loader is a SafeLoader (line marks added)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise ScenarioFileError(path, mark.line + 1 if mark else None, f"not valid YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:
        raise ScenarioFileError(path, None, f"not valid YAML: {exc}") from None
    header: dict = {}
    if isinstance(doc, dict):
        header = doc
        line = doc.line

        def err(msg: str, line: int = line):
            raise ScenarioFileError(path, line, msg)

        _only(doc, ("name", "description", "start", "steps"), err, "scenario")
        steps = doc.get("steps")
        if steps is None:
            err("no steps: the scenario needs a 'steps' list")
    else:
        steps = doc
    if not isinstance(steps, list) or not steps:
        raise ScenarioFileError(path, getattr(steps, "line", 1), "the steps must be a non-empty list")
    start = StartSpec()
    if "start" in header:
        line = header.key_lines["start"]

        def err(msg: str, line: int = line):
            raise ScenarioFileError(path, line, f"start: {msg}")

        spec = _mapping_of(header["start"], err, "start")
        _only(spec, ("time_scale", "charge", "params"), err, "start")
        charge = spec.get("charge", "real")
        if charge not in ("real", "instant"):
            err(f"charge must be real or instant, got {charge!r}")
        start = StartSpec(
            time_scale=_number(spec.get("time_scale", 1.0), err, "time_scale"),
            charge=charge,
            params=_params(spec["params"], err, "params") if "params" in spec else {},
        )
    parsed = []
    for i, raw in enumerate(steps):
        line = steps.item_lines[i]

        def err(msg: str, line: int = line):
            raise ScenarioFileError(path, line, msg)

        parsed.append(_step(raw, i + 1, line, err))
    name = header.get("name", Path(str(path)).stem)
    return Scenario(str(path), str(name), str(header.get("description", "")), start, tuple(parsed))


def load(path: str | Path) -> Scenario:
    """Parse the file at ``path`` (ScenarioFileError if it cannot be read or is malformed)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioFileError(path, None, f"cannot read: {exc}") from None
    return parse(text, path)
