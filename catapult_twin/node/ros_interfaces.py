"""Names, types and QoS of the node's topics and services (documented in msg_docs/).

One table, used by the node to create them and by the tests to check msg_docs/.
Private names (``~/...``) resolve under the node's name, so ``-r __node:=pad2`` gives ``/pad2/...``.
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Latched: a late subscriber gets the last message (state, launch speed, reports).
LATCHED = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: Every state change, none lost: reliable, transient_local, keep last 100 (a late subscriber
#: gets the last 100; a slow one falls 100 behind before it loses one). Issue 13: with depth 1
#: (``~/state``) a subscriber missed short states (3 of 28 arms went SAFE -> ARMED).
TRANSITIONS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: Telemetry streams: reliable, volatile, a short queue.
STREAM = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
#: /clock as the ROS sim-time convention has it (subscribers are best effort, depth 1).
CLOCK = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


@dataclass(frozen=True)
class Topic:
    """A published topic."""

    key: str  #: short name used in the node
    name: str  #: as created (``~/`` = private)
    type_name: str  #: ``pkg/msg/Type``
    qos: QoSProfile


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


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    import importlib

    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
