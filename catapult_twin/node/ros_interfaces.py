"""The twin's topics and services on rclpy: ``topics/table.py``'s table with rclpy QoS profiles.

``TOPICS`` / ``CLOCK_TOPIC`` here carry ``rclpy.qos.QoSProfile`` objects made from the table's
ROS-free ``Qos`` (same numbers), so ``node.create_publisher`` takes them as they are.
"""

from __future__ import annotations

from dataclasses import replace

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from ..topics import table
from ..topics.table import SERVICE_TYPE, SERVICES, Topic, message_class

__all__ = ["CLOCK", "CLOCK_TOPIC", "LATCHED", "SERVICES", "SERVICE_TYPE", "STREAM", "TOPICS", "TRANSITIONS", "Topic", "message_class"]


def profile(q: table.Qos) -> QoSProfile:
    """The rclpy profile of a table QoS."""
    return QoSProfile(
        depth=q.depth,
        history=HistoryPolicy(q.history),
        reliability=ReliabilityPolicy(q.reliability),
        durability=DurabilityPolicy(q.durability),
        deadline=Duration(nanoseconds=q.deadline.nanoseconds),
        lifespan=Duration(nanoseconds=q.lifespan.nanoseconds),
        liveliness=LivelinessPolicy(q.liveliness),
        liveliness_lease_duration=Duration(nanoseconds=q.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions,
    )


LATCHED, TRANSITIONS, STREAM, CLOCK = (profile(q) for q in (table.LATCHED, table.TRANSITIONS, table.STREAM, table.CLOCK))
_PROFILES = {table.LATCHED: LATCHED, table.TRANSITIONS: TRANSITIONS, table.STREAM: STREAM, table.CLOCK: CLOCK}
#: The published topics, with rclpy profiles (the same objects for the same QoS: ``qos is STREAM`` works).
TOPICS: tuple[Topic, ...] = tuple(replace(t, qos=_PROFILES[t.qos]) for t in table.TOPICS)
CLOCK_TOPIC = replace(table.CLOCK_TOPIC, qos=CLOCK)
