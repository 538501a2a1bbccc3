"""ROS parameters of the node: the physics keys of ``config.SCHEMA`` plus the node's own keys.

Every physics key is declared under its dotted name with a ParameterDescriptor built from
the schema (description with unit and range, floating_point_range / integer_range). ROS
ranges are inclusive, so an open bound ("(0, 100] m") is declared as the closed range
and the open end is refused by ``config.build`` in the node's validation callback,
with the key, the value and the allowed range in the reason.

``python -m catapult_twin.node.ros_params`` prints the parameter tables of msg_docs/parameters.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..model import config
from ..model.arm import DEFAULT_MAX_ACCEL_G, DEFAULT_MIN_LAUNCH_SPEED, DEFAULT_MIN_SPEED_MARGIN
from ..model.config import ConfigError, Key
from .charging import PAPER_FREE_AIR_FLOW
from .cpu_latency import MAX_LIMIT_US

#: When a parameter may be set.
SAFE_ONLY = "SAFE only"
ANY_STATE = "any state"
AT_START = "at start only (read-only)"


@dataclass(frozen=True)
class NodeKey:
    """A parameter of the node itself (not of the physics)."""

    name: str
    default: float | int | bool  #: its type is the parameter's type
    unit: str
    doc: str
    lo: float
    hi: float
    lo_open: bool = False
    settable: str = SAFE_ONLY

    @property
    def type(self) -> type:
        """float, int or bool, from the default (ROS parameters are typed)."""
        return type(self.default)

    def range_text(self) -> str:
        """The allowed values, as a person reads them."""
        if self.type is bool:
            return "true | false"
        unit = "" if self.unit == "-" else f" {self.unit}"
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]{unit}"

    def check(self, value: Any) -> float | int:
        """The value in the key's type, or ConfigError naming the value and the range."""
        if self.type is bool:
            if not isinstance(value, bool):
                raise ConfigError(self.name, value, "must be true or false")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(self.name, value, f"must be a finite number in {self.range_text()}")
        if self.type is int and not float(value).is_integer():
            raise ConfigError(self.name, value, f"must be a whole number in {self.range_text()}")
        below = value <= self.lo if self.lo_open else value < self.lo
        if below or value > self.hi:
            raise ConfigError(self.name, value, f"out of range, allowed {self.range_text()}")
        return self.type(value)


# The arm limits' defaults are model.arm's (the one source for the node and the studies):
# uav.min_speed_margin 1.1 (launch speed / lift-off speed, spec §12), uav.max_accel_g 10 g,
# uav.min_launch_speed 0 m/s = off (issue 14 item 20: the margin decides; the absolute floor
# stays as an option). See msg_docs/parameters.md.

NODE_KEYS: tuple[NodeKey, ...] = (
    NodeKey(
        "compressor.free_air_flow", PAPER_FREE_AIR_FLOW, "m^3/s",
        "compressor delivery of free air (150 L/min in the paper); sets how long CHARGING lasts", 0.0, 10.0, lo_open=True,
    ),
    NodeKey("publish_rate", 200.0, "Hz", "rate of the telemetry topics (wall clock)", 1.0, 1000.0, settable=ANY_STATE),
    NodeKey("physics_dt", 0.001, "s", "fixed physics step of the real-time loop (replaces solver.dt in the node)", 1.0e-4, 0.01),
    NodeKey(
        "loop_period", 0.002, "s",
        "wall period of the twin thread while launching: each wake-up runs the steps due (never early); "
        "shorter lowers step lateness, costs CPU", 1.0e-4, 0.02, settable=ANY_STATE,
    ),
    NodeKey(
        "time_scale", 1.0, "-",
        "node-clock seconds per wall second; != 1 makes the node the /clock source", 0.01, 100.0, settable=AT_START,
    ),
    NodeKey("uav.max_accel_g", DEFAULT_MAX_ACCEL_G, "g", "arm refuses a predicted peak launch acceleration above this", 0.0, 100.0, lo_open=True),
    NodeKey(
        "uav.min_speed_margin", DEFAULT_MIN_SPEED_MARGIN, "-",
        "arm refuses a predicted speed margin (launch speed / lift-off speed sqrt(2 M g cos(elevation) / (rho S Cy))) "
        "below this", 0.0, 10.0,
    ),
    NodeKey(
        "uav.min_launch_speed", DEFAULT_MIN_LAUNCH_SPEED, "m/s",
        "arm refuses a predicted launch speed below this (0 = off: uav.min_speed_margin decides)", 0.0, 200.0,
    ),
    NodeKey(
        "charge.instant", False, "-",
        "skip the compressor's time: arm reaches ARMED at once (tests, scenario runs; the charge timeout is then "
        "its 2 s margin)", 0, 1,
    ),
    NodeKey(
        "realtime_priority", 0, "-",
        "SCHED_FIFO priority of the twin thread (1-99, needs CAP_SYS_NICE; 0 = normal scheduling)", 0, 99, settable=AT_START,
    ),
    NodeKey(
        "cpu_latency_limit_us", 0, "µs",
        "CPU wake-up latency asked of the kernel (PM QoS, /dev/cpu_dma_latency) while the physics runs; "
        "0 keeps CPUs out of idle states so wake-ups are cheap (costs power), -1 = never ask",
        -1, MAX_LIMIT_US, settable=AT_START,
    ),
)
NODE_KEY = {k.name: k for k in NODE_KEYS}


def _with_range(desc: ParameterDescriptor, kind: type, lo, hi) -> ParameterDescriptor:
    """``desc`` with the ROS integer/floating-point range [lo, hi] for a number of type ``kind``.

    bool is no number here (it is an int subclass); no range when a bound is missing.
    """
    if lo is None or hi is None or kind is bool:
        return desc
    if kind is int:
        desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    elif kind is float:
        desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return desc


def physics_descriptor(key: Key) -> ParameterDescriptor:
    """Descriptor of a physics key: description with unit and range, and the ROS range."""
    unit = "" if key.unit == "-" else f" [{key.unit}]"
    desc = ParameterDescriptor(
        name=key.name,
        description=f"{key.doc}{unit}; allowed {key.range_text()}; settable in SAFE only",
    )
    return _with_range(desc, key.type, key.lo, key.hi)


def node_descriptor(key: NodeKey) -> ParameterDescriptor:
    """Descriptor of a node key."""
    desc = ParameterDescriptor(
        name=key.name,
        description=f"{key.doc} [{key.unit}]; allowed {key.range_text()}; settable {key.settable}",
        read_only=key.settable == AT_START,
    )
    return _with_range(desc, key.type, key.lo, key.hi)


def fault_descriptor(key) -> ParameterDescriptor:
    """Descriptor of a ``fault.*`` key (faults.FAULT_KEYS): settable in any state."""
    text = key.description
    if key.choices:
        text += f"; one of {' | '.join(key.choices)}"
    desc = ParameterDescriptor(name=key.name, description=f"{text}; settable {ANY_STATE}")
    return _with_range(desc, type(key.default), key.lo, key.hi)


def plugin_descriptor(spec) -> ParameterDescriptor:
    """Descriptor of a plug-in's ParamSpec (observers.ParamSpec)."""
    text = spec.description
    if spec.choices:
        text += f"; one of {' | '.join(spec.choices)}"
    desc = ParameterDescriptor(
        name=spec.name,
        description=f"{text}; settable {AT_START if spec.read_only else ANY_STATE}",
        read_only=spec.read_only,
    )
    return _with_range(desc, type(spec.default), spec.lo, spec.hi)


def check_plugin_value(spec, value: Any) -> Any:
    """The value in the type of ``spec.default``, or ConfigError naming the value and what is allowed.

    The type is the default's (bool, int, float or str; an int is taken for a float, a whole
    float for an int), numbers within [lo, hi] (the descriptor's range), strings among the choices.
    """
    kind = type(spec.default)
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(spec.name, value, "must be true or false")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(spec.name, value, "must be a string")
        if spec.choices and value not in spec.choices:
            raise ConfigError(spec.name, value, f"must be one of {' | '.join(spec.choices)}")
        return value
    lo = -math.inf if spec.lo is None else spec.lo
    hi = math.inf if spec.hi is None else spec.hi
    allowed = f"[{lo:g}, {hi:g}]"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(spec.name, value, f"must be a finite number in {allowed}")
    if kind is int and not float(value).is_integer():
        raise ConfigError(spec.name, value, f"must be a whole number in {allowed}")
    if not lo <= value <= hi:
        raise ConfigError(spec.name, value, f"out of range, allowed {allowed}")
    return kind(value)


def preset_values() -> dict[str, Any]:
    """The default preset's physics values (the paper's 50 kg case), dotted key -> value."""
    return config.to_flat(config.load())


def markdown_tables() -> str:
    """The parameter tables of msg_docs/parameters.md (physics from SCHEMA, node keys)."""
    preset = preset_values()

    def cell(text) -> str:
        return str(text).replace("|", "\\|")

    lines = [
        "| name | unit | default (preset) | range | when settable | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for key in config.SCHEMA.values():
        lines.append(f"| `{key.name}` | {key.unit} | {preset[key.name]!r} | {cell(key.range_text())} | {SAFE_ONLY} | {cell(key.doc)} |")
    lines += [
        "",
        "| name | unit | default | range | when settable | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for k in NODE_KEYS:
        lines.append(f"| `{k.name}` | {k.unit} | {k.default!r} | {cell(k.range_text())} | {k.settable} | {cell(k.doc)} |")
    from ..plugin_api.observers import PLUGINS, load_plugins
    from .faults import FAULT_KEYS

    lines += [
        "",
        "Fault injection (`fault.*`; msg_docs/faults.md tells what each does):",
        "",
        "| name | default | range | when settable | meaning (unit) |",
        "|---|---|---|---|---|",
    ]
    for fk in FAULT_KEYS:
        if fk.choices:
            allowed = "one of " + " \\| ".join(fk.choices)
        elif isinstance(fk.default, bool):
            allowed = "true \\| false"
        else:
            allowed = f"[{fk.lo:g}, {fk.hi:g}]"
        default = str(fk.default).lower() if isinstance(fk.default, bool) else f"`{fk.default!r}`"
        lines.append(f"| `{fk.name}` | {default} | {allowed} | {ANY_STATE} | {cell(fk.description)} |")

    lines += [
        "",
        f"Plug-in parameters ({', '.join(f'`{name}`' for name in PLUGINS)}; their pages in msg_docs/ tell more):",
        "",
        "| name | default | range | when settable | meaning (unit) |",
        "|---|---|---|---|---|",
    ]
    for module in load_plugins():
        for spec in module.PARAMETERS:
            if spec.choices:
                allowed = "one of " + " \\| ".join(spec.choices)
            elif spec.lo is not None or spec.hi is not None:
                allowed = f"[{spec.lo:g}, {spec.hi:g}]" if spec.lo is not None and spec.hi is not None else f"lo {spec.lo}, hi {spec.hi}"
            else:
                allowed = "-"
            when = AT_START if spec.read_only else ANY_STATE
            default = str(spec.default).lower() if isinstance(spec.default, bool) else f"`{spec.default!r}`"
            lines.append(f"| `{spec.name}` | {default} | {allowed} | {when} | {cell(spec.description)} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown_tables(), end="")
