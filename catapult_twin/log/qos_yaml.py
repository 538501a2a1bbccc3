"""``offered_qos_profiles``: the QoS of a recorded publisher, in rosbag2's YAML.

rosbag2 Jazzy (bag metadata version 9) stores, in the MCAP channel metadata key
``offered_qos_profiles``, a YAML sequence with one map per publisher, keys in this order:
``history, depth, reliability, durability, deadline, lifespan, liveliness,
liveliness_lease_duration, avoid_ros_namespace_conventions``; policies as the rmw strings
(``keep_last``, ``reliable``, ``transient_local``, ``automatic`` ...), durations as
``{sec, nsec}`` maps (rosbag2_storage ``qos.cpp``). Versions up to 8 wrote the policies as
integers; ``parse`` reads both.

What is written is what the middleware reports for the publisher: unset ("system
default") policies resolved to the Fast DDS defaults and unset durations as
``RMW_DURATION_INFINITE`` (sec 9223372036, nsec 854775807).
"""

from __future__ import annotations

from typing import Any

import yaml

#: RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}

#: rmw policy strings by rclpy enum value (rmw/qos_string_conversions.c).
HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
LIVELINESS = {0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}

#: What "system default" means on Fast DDS (and so what it reports for the endpoint).
_RESOLVED = {"history": "keep_last", "reliability": "reliable", "durability": "volatile", "liveliness": "automatic"}

#: Depth rosbag2 plays a keep_last topic with when the recording has none (rclcpp default).
DEFAULT_DEPTH = 10


def _duration(nanoseconds: int) -> dict[str, int]:
    if nanoseconds <= 0:
        return dict(INFINITE)
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def profile_dict(qos: Any) -> dict[str, Any]:
    """One rclpy ``QoSProfile`` as rosbag2's map (policies as strings, defaults resolved)."""

    def policy(table: dict[int, str], value: Any, key: str) -> str:
        name = table.get(int(value), "unknown")
        return _RESOLVED[key] if name == "system_default" else name

    return {
        "history": policy(HISTORY, qos.history, "history"),
        "depth": int(qos.depth),
        "reliability": policy(RELIABILITY, qos.reliability, "reliability"),
        "durability": policy(DURABILITY, qos.durability, "durability"),
        "deadline": _duration(qos.deadline.nanoseconds),
        "lifespan": _duration(qos.lifespan.nanoseconds),
        "liveliness": policy(LIVELINESS, qos.liveliness, "liveliness"),
        "liveliness_lease_duration": _duration(qos.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def dump(profiles: list[dict[str, Any]]) -> str:
    """The YAML text rosbag2 (yaml-cpp, block style) writes for these profile maps."""
    lines: list[str] = []
    for p in profiles:
        first = True
        for key in (
            "history",
            "depth",
            "reliability",
            "durability",
            "deadline",
            "lifespan",
            "liveliness",
            "liveliness_lease_duration",
            "avoid_ros_namespace_conventions",
        ):
            lead = "- " if first else "  "
            first = False
            value = p[key]
            if isinstance(value, dict):
                lines.append(f"{lead}{key}:")
                lines.append(f"    sec: {int(value['sec'])}")
                lines.append(f"    nsec: {int(value['nsec'])}")
            elif isinstance(value, bool):
                lines.append(f"{lead}{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines)


def dump_qos(qos: Any) -> str:
    """``offered_qos_profiles`` for one publisher with rclpy QoSProfile ``qos``."""
    return dump([profile_dict(qos)])


def parse(text: str) -> list[dict[str, Any]]:
    """Profiles from ``offered_qos_profiles`` (version 9 strings or version <= 8 integers).

    Policies come back as strings; ValueError on text that is not such a YAML list.
    """
    if not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"offered_qos_profiles is not YAML: {exc}".splitlines()[0]) from None
    if not isinstance(items, list):
        raise ValueError("offered_qos_profiles is not a YAML list")
    out = []
    tables = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY, "liveliness": LIVELINESS}
    for item in items:
        if not isinstance(item, dict):
            raise ValueError("offered_qos_profiles entry is not a map")
        p = dict(item)
        for key, table in tables.items():
            value = p.get(key, "system_default")
            p[key] = table.get(value, "unknown") if isinstance(value, int) else str(value).lower()
        p["depth"] = int(p.get("depth", 0) or 0)
        out.append(p)
    return out


def to_rclpy(profiles: list[dict[str, Any]]):
    """An rclpy ``QoSProfile`` to replay a topic recorded with these offers.

    As rosbag2's player: reliability and durability of the recording (the policies that
    decide compatibility and latching), history keep_last with the recorded depth
    (``DEFAULT_DEPTH`` when unknown), deadline and liveliness left to the default.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if not profiles:
        return QoSProfile(depth=DEFAULT_DEPTH)
    p = profiles[0]
    reliability = ReliabilityPolicy.BEST_EFFORT if p["reliability"] == "best_effort" else ReliabilityPolicy.RELIABLE
    durability = DurabilityPolicy.TRANSIENT_LOCAL if p["durability"] == "transient_local" else DurabilityPolicy.VOLATILE
    if p["history"] == "keep_all":
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=reliability, durability=durability)
    depth = p["depth"] if p["depth"] > 0 else DEFAULT_DEPTH
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability)
