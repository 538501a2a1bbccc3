"""Exact CDR bytes of an rclpy message.

``rclpy.serialization.serialize_message`` returns the middleware's *estimated* size
(Fast DDS rounds each sequence up for alignment), so the buffer can end in a few
uninitialised bytes (a ``std_msgs/Bool`` comes back as 8 bytes, its CDR is 5). Strict
readers reject that trailing garbage. ``serialize_exact`` writes the CDR itself with a
packer generated once per type from its ``SLOT_TYPES`` (runs of primitives as one
``struct`` call per alignment phase, zero padding, no trailing bytes). For the few types it
does not cover it serializes with rclpy and cuts the buffer at the true end of the CDR
data, which ``cdr_length`` computes by
walking the message with the type's ``SLOT_TYPES`` (a size function generated once per
type, small nested structures inlined) and the classic CDR (XCDR1) rules:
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
        return _NESTED, slot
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


def _nested_class(slot: NamespacedType):
    import importlib

    return getattr(importlib.import_module(".".join(slot.namespaces)), slot.name)


_size_fns: dict[type, Any] = {}


def _size_fn(cls):
    """A generated ``f(msg, pos) -> end`` for ``cls``: the walk of ``_struct_end`` unrolled (cached)."""
    fn = _size_fns.get(cls)
    if fn is not None:
        return fn
    lines = ["def size(m, pos):"]
    env: dict[str, Any] = {}
    counter = [0]

    def var() -> str:
        counter[0] += 1
        return f"v{counter[0]}"

    def item(kind: int, arg: Any, v: str, ind: str) -> None:
        if kind == _BASIC:
            lines.append(f"{ind}pos = ((pos + {arg - 1}) & {-arg}) + {arg}" if arg > 1 else f"{ind}pos += 1")
        elif kind == _STRING:
            lines.append(f"{ind}pos = ((pos + 3) & -4) + 5 + len({v}.encode())")
        elif kind == _WSTRING:
            lines.append(f"{ind}pos = ((pos + 3) & -4) + 4 + 4 * len({v})")
        elif kind == _NESTED:
            nested = _nested_class(arg)
            if len(_plan(nested)) <= 8:  # inline small structures (Header, Time, Vector3, ...)
                name = var()
                lines.append(f"{ind}{name} = {v}")
                struct(nested, name, ind)
            else:
                key = f"f_{len(env)}"
                env[key] = _size_fn(nested)
                lines.append(f"{ind}pos = {key}({v}, pos)")
        elif kind in (_SEQ_BASIC, _ARR_BASIC):
            n = var()
            lines.append(f"{ind}{n} = len({v})")
            if kind == _SEQ_BASIC:
                lines.append(f"{ind}pos = ((pos + 3) & -4) + 4")
            lines.append(f"{ind}if {n}:")
            lines.append(f"{ind}    pos = ((pos + {arg - 1}) & {-arg}) + {arg} * {n}")
        else:  # sequence / array of strings or structures
            if kind == _SEQ_OTHER:
                lines.append(f"{ind}pos = ((pos + 3) & -4) + 4")
            it = var()
            lines.append(f"{ind}for {it} in {v}:")
            item(arg[0], arg[1], it, ind + "    ")

    def struct(c, expr: str, ind: str) -> None:
        plan = _plan(c)
        if not plan:  # IDL forbids empty structures: rosidl adds a uint8 member
            lines.append(f"{ind}pos += 1")
        for name, kind, arg in plan:
            item(kind, arg, f"{expr}.{name}", ind)

    struct(cls, "m", "    ")
    lines.append("    return pos")
    exec("\n".join(lines), env)  # source generated above from the type's own description
    fn = _size_fns[cls] = env["size"]
    return fn


def cdr_length(msg: Any) -> int:
    """Exact length in bytes of ``msg`` as CDR, encapsulation header included."""
    fn = _size_fns.get(type(msg)) or _size_fn(type(msg))
    return ENCAPSULATION + fn(msg, 0)


_serialize = None  # rclpy.serialization.serialize_message, imported on first use


def serialize_exact(msg: Any) -> bytes:
    """CDR of ``msg`` with exactly its length (no trailing bytes), as a subscriber receives it.

    The type's generated packer writes it (zero padding, about 3x faster than rclpy); types
    it does not cover (wchar, wstring, long double) go through rclpy, cut at ``cdr_length``.
    """
    fn = _packers.get(type(msg), 0)
    if fn == 0:
        fn = _packer(type(msg))
    if fn is not None:
        return bytes(fn(msg, bytearray(b"\x00\x01\x00\x00")))
    return rclpy_exact(msg)


def rclpy_exact(msg: Any) -> bytes:
    """rclpy's CDR of ``msg`` cut to its exact length (padding bytes as the middleware left them)."""
    global _serialize
    if _serialize is None:
        from rclpy.serialization import serialize_message as _serialize
    data = _serialize(msg)
    n = cdr_length(msg)
    if n > len(data):  # cannot happen for a consistent middleware; never drop data
        raise ValueError(f"CDR length {n} of {type(msg).__name__} exceeds the serialized {len(data)} bytes")
    return data[:n]


# --- generated packers: CDR written directly from the message, no rclpy round trip ----------

#: struct codes of the IDL basic types the packers write (wchar / long double: rclpy path).
_CODES = {
    "boolean": "?",
    "octet": "c",
    "char": "B",
    "uint8": "B",
    "int8": "b",
    "int16": "h",
    "uint16": "H",
    "int32": "i",
    "uint32": "I",
    "int64": "q",
    "uint64": "Q",
    "float": "f",
    "double": "d",
}
#: PAD[a][r]: zero bytes that align a body offset r (mod a) to a.
_PAD = {a: [b"\0" * ((-r) % a) for r in range(a)] for a in (1, 2, 4, 8)}


class _UnsupportedError(Exception):
    pass


def _basic_code(slot) -> tuple[str, int]:
    code = _CODES.get(slot.typename)
    if code is None:
        raise _UnsupportedError(slot.typename)
    return code, BASIC_SIZES[slot.typename]


_packers: dict[type, Any] = {}


def _packer(cls):
    """A generated ``f(msg, buf)`` appending the CDR body of ``msg`` to bytearray ``buf``, or None."""
    if cls in _packers:
        return _packers[cls]
    import struct

    lines = ["def packinto(m, buf):"]
    env: dict[str, Any] = {"PAD": _PAD, "U32": struct.Struct("<I").pack, "pack": struct.pack}
    run: list[tuple[str, str, int]] = []  # pending basic fields: (expression, code, size)
    counter = [0]

    def name(prefix: str) -> str:
        counter[0] += 1
        return f"{prefix}{counter[0]}"

    def flush(ind: str) -> None:
        if not run:
            return
        variants = []
        for start in range(8):  # the run's struct for each body offset mod 8
            fmt, pos = "<", start
            for _expr, code, size in run:
                pad = (-pos) % size
                fmt += "x" * pad + code
                pos += pad + size
            variants.append(struct.Struct(fmt).pack)
        key = name("R")
        env[key] = variants
        lines.append(f"{ind}buf += {key}[(len(buf) - 4) & 7]({', '.join(e for e, _c, _s in run)})")
        run.clear()

    def seq_basic(v: str, code: str, size: int, count: bool, ind: str) -> None:
        n = name("n")
        lines.append(f"{ind}{n} = len({v})")
        if count:
            lines.append(f"{ind}buf += PAD[4][(len(buf) - 4) & 3]")
            lines.append(f"{ind}buf += U32({n})")
        lines.append(f"{ind}if {n}:")
        if size > 1:
            lines.append(f"{ind}    buf += PAD[{size}][(len(buf) - 4) & {size - 1}]")
        if code == "c":  # octets: bytes, or a list of 1-byte bytes
            lines.append(f"{ind}    buf += {v} if isinstance({v}, (bytes, bytearray)) else b''.join({v})")
        else:
            lines.append(f"{ind}    buf += {v}.tobytes() if hasattr({v}, 'tobytes') else pack('<%d{code}' % {n}, *{v})")

    def member(slot, v: str, ind: str) -> None:
        if isinstance(slot, BasicType):
            code, size = _basic_code(slot)
            run.append((v, code, size))
            return
        if isinstance(slot, NamespacedType):
            nested = _nested_class(slot)
            struct_body(nested, v, ind)
            return
        flush(ind)
        if isinstance(slot, AbstractWString):
            raise _UnsupportedError("wstring")
        if isinstance(slot, AbstractString):
            s = name("s")
            lines.append(f"{ind}{s} = {v}.encode()")
            lines.append(f"{ind}buf += PAD[4][(len(buf) - 4) & 3]")
            lines.append(f"{ind}buf += U32(len({s}) + 1)")
            lines.append(f"{ind}buf += {s}")
            lines.append(f"{ind}buf += b'\\0'")
            return
        if isinstance(slot, AbstractNestedType) and isinstance(slot, (AbstractSequence, Array)):
            inner, is_seq = slot.value_type, isinstance(slot, AbstractSequence)
            if isinstance(inner, BasicType):
                code, size = _basic_code(inner)
                seq_basic(v, code, size, is_seq, ind)
                return
            if is_seq:
                lines.append(f"{ind}buf += PAD[4][(len(buf) - 4) & 3]")
                lines.append(f"{ind}buf += U32(len({v}))")
            it = name("it")
            lines.append(f"{ind}for {it} in {v}:")
            if isinstance(inner, NamespacedType):
                fn = _packer(_nested_class(inner))
                if fn is None:
                    raise _UnsupportedError(inner.name)
                key = name("F")
                env[key] = fn
                lines.append(f"{ind}    {key}({it}, buf)")
            else:
                member(inner, it, ind + "    ")
                flush(ind + "    ")
            return
        raise _UnsupportedError(repr(slot))

    def struct_body(c, expr: str, ind: str) -> None:
        fields = list(zip(c.get_fields_and_field_types(), c.SLOT_TYPES, strict=True))
        if not fields:  # IDL forbids empty structures: rosidl adds a uint8 member
            run.append(("0", "B", 1))
        for fname, slot in fields:
            member(slot, f"{expr}.{fname}", ind)

    try:
        struct_body(cls, "m", "    ")
        flush("    ")
    except _UnsupportedError:
        _packers[cls] = None
        return None
    lines.append("    return buf")
    exec("\n".join(lines), env)  # source generated above from the type's own description
    fn = _packers[cls] = env["packinto"]
    return fn


def pack(msg: Any) -> bytes | None:
    """CDR of ``msg`` from its generated packer (zero padding), None if the type has no packer."""
    fn = _packers.get(type(msg), 0)
    if fn == 0:
        fn = _packer(type(msg))
    if fn is None:
        return None
    return bytes(fn(msg, bytearray(b"\x00\x01\x00\x00")))
