"""Exact CDR bytes of an rclpy message.

``rclpy.serialization.serialize_message`` returns the middleware's *estimated* size
(Fast DDS rounds each sequence up for alignment), so the buffer can end in a few
uninitialised bytes (a ``std_msgs/Bool`` comes back as 8 bytes, its CDR is 5). Strict
readers reject that trailing garbage. ``serialize_exact`` serializes with rclpy (fast, C)
and cuts the buffer at the true end of the CDR data, which ``cdr_length`` computes by
walking the message with the type's ``SLOT_TYPES`` and the classic CDR (XCDR1) rules:
a primitive is aligned to its size (8 at most), counted from the byte after the 4-byte
encapsulation header; strings are a uint32 length (including the NUL) and the bytes;
sequences a uint32 count and the elements; nested structures add no padding of their own.
"""

from __future__ import annotations

from typing import Any

from rosidl_parser.definition import (
    AbstractNestedType,
    AbstractSequence,
    AbstractString,
    AbstractWString,
    Array,
    BasicType,
    NamespacedType,
)

#: CDR encapsulation header (representation id + options), bytes.
ENCAPSULATION = 4

#: Size in bytes of each IDL basic type (rosidl_parser typenames).
BASIC_SIZES = {
    "boolean": 1,
    "octet": 1,
    "char": 1,
    "uint8": 1,
    "int8": 1,
    "wchar": 2,
    "int16": 2,
    "uint16": 2,
    "float": 4,
    "int32": 4,
    "uint32": 4,
    "double": 8,
    "int64": 8,
    "uint64": 8,
    "long double": 8,
}


def _align(pos: int, size: int) -> int:
    return (pos + size - 1) & ~(size - 1)


# Field kinds of a compiled plan.
_BASIC, _STRING, _WSTRING, _NESTED, _SEQ_BASIC, _ARR_BASIC, _SEQ_OTHER, _ARR_OTHER = range(8)


def _kind(slot) -> tuple[int, Any]:
    """(kind, argument) of one IDL member type."""
    if isinstance(slot, BasicType):
        return _BASIC, BASIC_SIZES[slot.typename]
    if isinstance(slot, AbstractWString):
        return _WSTRING, None
    if isinstance(slot, AbstractString):
        return _STRING, None
    if isinstance(slot, NamespacedType):
        return _NESTED, None
    if isinstance(slot, AbstractNestedType) and isinstance(slot, (AbstractSequence, Array)):
        inner = slot.value_type
        seq = isinstance(slot, AbstractSequence)
        if isinstance(inner, BasicType):
            return (_SEQ_BASIC if seq else _ARR_BASIC), BASIC_SIZES[inner.typename]
        return (_SEQ_OTHER if seq else _ARR_OTHER), _kind(inner)
    raise TypeError(f"unsupported IDL type {slot!r}")


_plans: dict[type, tuple] = {}


def _plan(cls) -> tuple:
    """((field name, kind, argument), ...) of a message class, in declaration order (cached)."""
    plan = _plans.get(cls)
    if plan is None:
        plan = _plans[cls] = tuple(
            (name, *_kind(slot)) for name, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True)
        )
    return plan


def _value_end(kind: int, arg: Any, value: Any, pos: int) -> int:
    """Position after ``value`` of this kind written at ``pos`` (relative to the CDR body)."""
    if kind == _BASIC:
        return ((pos + arg - 1) & ~(arg - 1)) + arg
    if kind == _STRING:
        return ((pos + 3) & ~3) + 5 + len(value.encode("utf-8"))  # length, bytes, NUL
    if kind == _NESTED:
        return _struct_end(value, pos)
    if kind == _SEQ_BASIC or kind == _ARR_BASIC:
        if kind == _SEQ_BASIC:
            pos = ((pos + 3) & ~3) + 4
        n = len(value)
        return ((pos + arg - 1) & ~(arg - 1)) + arg * n if n else pos
    if kind == _WSTRING:
        # Fast DDS: uint32 length in characters, then 4-byte code units (no terminator).
        return ((pos + 3) & ~3) + 4 + 4 * len(value)
    if kind == _SEQ_OTHER:
        pos = ((pos + 3) & ~3) + 4
    inner_kind, inner_arg = arg
    for item in value:
        pos = _value_end(inner_kind, inner_arg, item, pos)
    return pos


def _struct_end(msg: Any, pos: int) -> int:
    plan = _plans.get(type(msg)) or _plan(type(msg))
    if not plan:  # IDL forbids empty structures: rosidl adds a uint8 member
        return pos + 1
    for name, kind, arg in plan:
        if kind == _BASIC:
            pos = ((pos + arg - 1) & ~(arg - 1)) + arg
        else:
            pos = _value_end(kind, arg, getattr(msg, name), pos)
    return pos


def cdr_length(msg: Any) -> int:
    """Exact length in bytes of ``msg`` as CDR, encapsulation header included."""
    return ENCAPSULATION + _struct_end(msg, 0)


def serialize_exact(msg: Any) -> bytes:
    """CDR of ``msg`` with exactly its length (no trailing bytes), as a subscriber receives it."""
    from rclpy.serialization import serialize_message

    data = serialize_message(msg)
    n = cdr_length(msg)
    if n > len(data):  # cannot happen for a consistent middleware; never drop data
        raise ValueError(f"CDR length {n} of {type(msg).__name__} exceeds the serialized {len(data)} bytes")
    return data[:n]
