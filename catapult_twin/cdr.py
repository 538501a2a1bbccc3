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


class _Plan:
    """Per message class: (field name, kind, detail) in declaration order."""

    __slots__ = ("fields",)

    def __init__(self, cls):
        self.fields = []
        for name, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
            self.fields.append((name, slot))


_plans: dict[type, _Plan] = {}


def _plan(cls) -> _Plan:
    plan = _plans.get(cls)
    if plan is None:
        plan = _plans[cls] = _Plan(cls)
    return plan


def _size_of(slot, value: Any, pos: int) -> int:
    """Position after ``value`` of IDL type ``slot`` written at ``pos`` (relative to the CDR body)."""
    if isinstance(slot, BasicType):
        size = BASIC_SIZES[slot.typename]
        return _align(pos, size) + size
    if isinstance(slot, AbstractWString):
        # Fast DDS: uint32 length in characters, then 4-byte code units (no terminator).
        return _align(pos, 4) + 4 + 4 * len(value)
    if isinstance(slot, AbstractString):
        return _align(pos, 4) + 4 + len(value.encode("utf-8")) + 1
    if isinstance(slot, NamespacedType):
        return _struct_end(value, pos)
    if isinstance(slot, AbstractNestedType):
        inner = slot.value_type
        if isinstance(slot, AbstractSequence):
            pos = _align(pos, 4) + 4
        elif not isinstance(slot, Array):
            raise TypeError(f"unsupported IDL type {slot!r}")
        count = len(value)
        if count == 0:
            return pos
        if isinstance(inner, BasicType):
            size = BASIC_SIZES[inner.typename]
            return _align(pos, size) + size * count
        for item in value:
            pos = _size_of(inner, item, pos)
        return pos
    raise TypeError(f"unsupported IDL type {slot!r}")


def _struct_end(msg: Any, pos: int) -> int:
    fields = _plan(type(msg)).fields
    if not fields:  # IDL forbids empty structures: rosidl adds a uint8 member
        return pos + 1
    for name, slot in fields:
        pos = _size_of(slot, getattr(msg, name), pos)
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
