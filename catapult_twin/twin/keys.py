"""The twin's keys besides the physics (ROS-free): node keys, plug-in values, one check of a value.

The physics keys are ``model.config.SCHEMA``'s; the fault keys ``faults.FAULT_KEYS``; the
plug-ins' keys their ``PARAMETERS`` (``plugin_api.observers.ParamSpec``). Here the twin's own
keys (``NODE_KEYS``: the compressor, rates, the arm limits, ...), ``check_value`` — the one check
of a single value by any of these names, used at start and on every set by the ROS node and the
MAVLink-only twin alike — and the tables of msg_docs/parameters.md (``markdown_tables``).
The ROS descriptors of these keys are ``node/ros_params.py``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..model import config
from ..model.arm import DEFAULT_MAX_ACCEL_G, DEFAULT_MIN_LAUNCH_SPEED, DEFAULT_MIN_SPEED_MARGIN
from ..model.config import ConfigError
from .charging import PAPER_FREE_AIR_FLOW
from .cpu_latency import MAX_LIMIT_US
from .faults import FAULT_KEYS, check_fault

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
# uav.min_speed_margin 1.1 (launch speed / lift-off speed, docs/model.md: the lift-off speed), uav.max_accel_g 10 g,
# uav.min_launch_speed 0 m/s = off (the speed margin decides, as it scales with the UAV;
# an absolute floor stays as an option). See msg_docs/parameters.md.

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
        "uav.check_flyout", False, "-",
        "arm flies the predicted launch out (docs/model.md §15) and refuses it when it sinks below uav.min_flyout_height",
        0, 1,
    ),
    NodeKey(
        "uav.min_flyout_height", 0.0, "m",
        "with uav.check_flyout: the least height of the predicted climb-out above the point of separation "
        "(0: no sink below it; negative: that much sink allowed)", -100.0, 1000.0,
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


def check_value(name: str, value: Any, plugin_specs: dict) -> Any:
    """``value`` in the type of key ``name``, or ConfigError/FaultError naming value and range.

    The one check of a single value, at start and on every set; the physics cross-checks on
    the whole set are ``config.build``'s. A name of none of the tables is returned unchecked
    (the caller refuses unknown names with ``config.unknown_key``).
    """
    if name in config.SCHEMA:
        return config.SCHEMA[name].check(value)
    if name in NODE_KEY:
        return NODE_KEY[name].check(value)
    if name in plugin_specs:
        return check_plugin_value(plugin_specs[name], value)
    if name.startswith("fault."):
        return check_fault(name, value)
    return value


def default_values() -> dict[str, Any]:
    """Every key's default: the preset's physics, the node keys' and the fault keys' defaults."""
    return {**preset_values(), **{k.name: k.default for k in NODE_KEYS}, **{fk.name: fk.default for fk in FAULT_KEYS}}


def known_keys(plugin_specs: dict) -> list[str]:
    """Every key the twin takes: physics, node, plug-in and fault keys."""
    return [*config.SCHEMA, *NODE_KEY, *plugin_specs, *(fk.name for fk in FAULT_KEYS)]
