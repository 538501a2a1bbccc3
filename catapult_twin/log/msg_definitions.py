"""ROS 2 message definitions as rosbag2 stores them in an MCAP schema (encoding ``ros2msg``).

The schema of a channel is the type's ``.msg`` text, then for every dependency (depth
first, each once, in sorted order at each level) a line of 80 ``=``, ``MSG: pkg/Name`` and
that type's ``.msg`` text: the layout of rosbag2's ``LocalMessageDefinitionSource``
(rosbag2_cpp, Jazzy), so a file written here carries byte-for-byte the schema that
``ros2 bag record`` writes for the same installed interfaces.

The ``.msg`` files are found the way ament does: ``share/<pkg>/msg/<Name>.msg`` under the
prefixes of ``AMENT_PREFIX_PATH`` (through ament_index_python when it is importable), then
``sys.prefix/share`` (a venv with the PyPI wheels, where AMENT_PREFIX_PATH may be unset).
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

#: The delimiter line before each dependency (rosbag2: 80 '=' characters).
DELIMITER = "=" * 80

#: Field types of a .msg line (rosbag2's MSG_FIELD_TYPE_REGEX): "pkg/Type[] name" -> "pkg/Type".
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")

#: Builtin field types of .msg files (rosbag2's PRIMITIVE_TYPES).
PRIMITIVE_TYPES = frozenset(
    ("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "string")
)

#: Max nesting of dependencies (rosbag2's default recursion limit).
MAX_DEPTH = 50


class DefinitionNotFoundError(LookupError):
    """No ``.msg`` file for a type in any ament prefix."""


def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Name`` or ``pkg/Name`` -> (pkg, "msg", Name); ValueError on anything else."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f"type name {type_name!r}: expected pkg/msg/Name or pkg/Name")


def share_prefixes() -> list[Path]:
    """Install prefixes to search, AMENT_PREFIX_PATH first, then this interpreter's prefix."""
    prefixes: list[Path] = []
    try:
        from ament_index_python.packages import get_packages_with_prefixes

        prefixes.extend(Path(p) for p in dict.fromkeys(get_packages_with_prefixes().values()))
    except Exception:
        pass
    for item in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if item:
            prefixes.append(Path(item))
    prefixes.append(Path(sys.prefix))
    return list(dict.fromkeys(prefixes))


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, sub, name = split_type(type_name)
    for prefix in share_prefixes():
        path = prefix / "share" / pkg / sub / f"{name}{suffix}"
        if path.is_file():
            return path
    raise DefinitionNotFoundError(f"no {sub}/{name}{suffix} of package {pkg!r} under {[str(p) for p in share_prefixes()]}")


@functools.cache
def msg_text(type_name: str) -> str:
    """The ``.msg`` file of ``type_name``, verbatim."""
    return _interface_file(type_name, ".msg").read_text(encoding="utf-8")


def dependencies(text: str, package: str) -> list[str]:
    """Message types a .msg text refers to, as ``pkg/Name``, sorted (rosbag2 keeps a std::set)."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


def full_text_from(root_text: str, root_package: str, lookup=msg_text) -> str:
    """Concatenated definition of a root text whose dependencies ``lookup(pkg/Name)`` provides."""
    seen: set[str] = set()

    def append(text: str, package: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError("message definition nests deeper than the rosbag2 limit")
        out = text
        for dep in dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{DELIMITER}\nMSG: {dep}\n" + append(lookup(dep), dep.split("/")[0], depth - 1)
        return out

    return append(root_text, root_package, MAX_DEPTH)


@functools.cache
def full_text(type_name: str) -> str:
    """The concatenated definition rosbag2 writes as the schema of ``type_name``."""
    pkg, _, _ = split_type(type_name)
    return full_text_from(msg_text(type_name), pkg)


@functools.cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from its ``.json`` type description ("" if none).

    rosbag2 Jazzy stores it as the channel metadata ``topic_type_hash``.
    """
    pkg, sub, name = split_type(type_name)
    full = f"{pkg}/{sub}/{name}"
    try:
        data = json.loads(_interface_file(type_name, ".json").read_text(encoding="utf-8"))
    except (DefinitionNotFoundError, OSError, ValueError):
        return ""
    for item in data.get("type_hashes", []):
        if item.get("type_name") == full:
            return str(item.get("hash_string", ""))
    return ""
