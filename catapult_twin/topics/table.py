"""Names, types and QoS of the twin's topics and services (documented in msg_docs/), ROS-free.

One table, used by the node to create them (``node/ros_interfaces.py`` makes rclpy profiles of
the QoS here), by the MAVLink-only twin to log them under the same names and QoS, and by the
tests to check msg_docs/. Private names (``~/...``) resolve under the node's name, so
``-r __node:=pad2`` gives ``/pad2/...``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Duration:
    """A QoS duration (0 = infinite, as rmw has it), ns."""

    nanoseconds: int = 0


#: rmw's policy values (``rmw_qos_*_policy_e``; rclpy's enums have the same numbers).
SYSTEM_DEFAULT, KEEP_LAST = 0, 1
RELIABLE = 1
TRANSIENT_LOCAL, VOLATILE = 1, 2


@dataclass(frozen=True)
class Qos:
    """A QoS profile as rmw has it, with the attribute names of rclpy's ``QoSProfile``."""

    depth: int
    history: int = KEEP_LAST
    reliability: int = RELIABLE
    durability: int = VOLATILE  #: rclpy QoSProfile's default
    deadline: Duration = Duration()
    lifespan: Duration = Duration()
    liveliness: int = SYSTEM_DEFAULT  #: automatic on Fast DDS
    liveliness_lease_duration: Duration = Duration()
    avoid_ros_namespace_conventions: bool = False


#: Latched: a late subscriber gets the last message (state, launch speed, reports).
LATCHED = Qos(depth=1, durability=TRANSIENT_LOCAL)
#: Every state change, none lost: reliable, transient_local, keep last 100 (a late subscriber
#: gets the last 100; a slow one falls 100 behind before it loses one). With depth 1, as
#: ``~/state`` has, a subscriber missed short states (3 of 28 arms were seen SAFE -> ARMED).
TRANSITIONS = Qos(depth=100, durability=TRANSIENT_LOCAL)
#: Telemetry streams: reliable, volatile, a short queue.
STREAM = Qos(depth=10)
#: /clock as the ROS sim-time convention has it (subscribers are best effort, depth 1).
CLOCK = Qos(depth=1)


@dataclass(frozen=True)
class Topic:
    """A published topic."""

    key: str  #: short name used in the twin
    name: str  #: as created (``~/`` = private)
    type_name: str  #: ``pkg/msg/Type``
    qos: Qos


TOPICS: tuple[Topic, ...] = (
    Topic("state", "~/state", "std_msgs/msg/String", LATCHED),
    Topic("transitions", "~/transitions", "diagnostic_msgs/msg/DiagnosticArray", TRANSITIONS),
    Topic("joint_states", "~/joint_states", "sensor_msgs/msg/JointState", STREAM),
    Topic("pressure", "~/pressure", "sensor_msgs/msg/FluidPressure", STREAM),
    Topic("temperature", "~/temperature", "sensor_msgs/msg/Temperature", STREAM),
    Topic("trolley_accel", "~/trolley_accel", "geometry_msgs/msg/AccelStamped", STREAM),
    Topic("piston_accel", "~/piston_accel", "geometry_msgs/msg/AccelStamped", STREAM),
    Topic("cable_angle", "~/cable_angle", "geometry_msgs/msg/Vector3Stamped", STREAM),
    Topic("uav_aero", "~/uav_aero", "geometry_msgs/msg/WrenchStamped", STREAM),
    Topic("launch_speed", "~/launch_speed", "std_msgs/msg/Float64", LATCHED),
    Topic("launch_report", "~/launch_report", "diagnostic_msgs/msg/DiagnosticArray", LATCHED),
    Topic("predicted_launch", "~/predicted_launch", "diagnostic_msgs/msg/DiagnosticArray", LATCHED),
    Topic("markers", "~/markers", "visualization_msgs/msg/MarkerArray", STREAM),
    Topic("uav_odometry", "~/uav/odometry", "nav_msgs/msg/Odometry", STREAM),
    Topic("uav_fix", "~/uav/fix", "sensor_msgs/msg/NavSatFix", STREAM),
    Topic("diagnostics", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", STREAM),
)
#: Only while time_scale != 1 (the node is then the clock source).
CLOCK_TOPIC = Topic("clock", "/clock", "rosgraph_msgs/msg/Clock", CLOCK)

#: Services (std_srvs/srv/Trigger) -> the state-machine command they send.
SERVICES: dict[str, str] = {
    "~/arm": "arm",
    "~/release": "release",
    "~/abort": "abort",
    "~/reset": "reset",
    "~/clear_fault": "clear_fault",
}
SERVICE_TYPE = "std_srvs/srv/Trigger"


def resolve(name: str, node_name: str = "catapult", namespace: str = "/") -> str:
    """A topic's full name: ``~/x`` under the node's name, a relative one under its namespace."""
    ns = (namespace or "/").rstrip("/")
    if name.startswith("~/"):
        return f"{ns}/{node_name}/{name[2:]}"
    if name.startswith("/"):
        return name
    return f"{ns}/{name}"


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (a generated class: no middleware needed)."""
    import importlib

    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
