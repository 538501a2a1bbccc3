"""ROS parameter descriptors of the twin's keys (the keys themselves: ``twin/keys.py``, ``model.config``).

Every physics key is declared under its dotted name with a ParameterDescriptor built from
the schema (description with unit and range, floating_point_range / integer_range). ROS
ranges are inclusive, so an open bound ("(0, 100] m") is declared as the closed range
and the open end is refused by ``config.build`` in the node's validation callback,
with the key, the value and the allowed range in the reason.
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..model.config import Key
from ..twin.keys import ANY_STATE, AT_START, NodeKey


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
