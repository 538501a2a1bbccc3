"""``RosPublisher``: the node's publishers, and every message to the observers as CDR bytes.

The core's outputs become messages in ``topics/`` (ROS-free); here they go out on rclpy
publishers (bytes straight to ``Publisher.publish(bytes)``) and, unchanged, to the observers'
``on_publish`` (the MCAP log). Also the streams' subscriber counts (refreshed on matched events
and every ``LISTENER_REFRESH``) and ``/clock`` when the node is the clock source.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rosgraph_msgs.msg import Clock as ClockMsg

from ..topics.outlet import Publisher
from ..twin.core import Twin
from .ros_interfaces import CLOCK_TOPIC, STREAM, TOPICS, message_class

#: Wall period of the telemetry topics' subscriber counts, s: each count is a call into the
#: middleware that costs 5-10 µs of CPU here, seven of them 200 times a second otherwise.
#: A subscriber matching or leaving (the publishers' matched event) forces a recount at the
#: next telemetry round, so a new subscriber gets its first message one round after it
#: matched; this period is the fallback.
LISTENER_REFRESH = 0.1

RCLError = _rclpy.RCLError


class RosPublisher(Publisher):
    """One rclpy publisher per topic of ``ros_interfaces.TOPICS`` (and ``/clock`` when asked)."""

    def __init__(self, node, twin: Twin, clock_source: bool, on_stopped: Callable[[], None]):
        """``on_stopped()``: the context was shut down under a publish (SIGINT/SIGTERM): stop quietly."""
        self.twin = twin
        self._context = node.context
        self._on_stopped = on_stopped
        self.pubs: dict[str, Any] = {}
        for topic in TOPICS:
            # a stream learns of a subscriber joining or leaving at once, not at the next LISTENER_REFRESH
            events = PublisherEventCallbacks(matched=self._on_matched) if topic.qos is STREAM else None
            self.pubs[topic.key] = node.create_publisher(message_class(topic.type_name), topic.name, topic.qos, event_callbacks=events)
        if clock_source:
            self.pubs["clock"] = node.create_publisher(ClockMsg, CLOCK_TOPIC.name, CLOCK_TOPIC.qos)
        self.clock_source = clock_source
        self.topic_names = {key: pub.topic_name for key, pub in self.pubs.items()}
        self.type_names = {t.key: t.type_name for t in TOPICS} | {"clock": CLOCK_TOPIC.type_name}
        self._matched_events = 0  # matched events seen (executor thread), and counted (twin thread)
        self._matched_counted = 0
        self._listeners_due = -float("inf")  # monotonic s
        self.outlet = None  # set by the node: its TopicOutlet, whose stream counts this refreshes

    def advertise(self) -> None:
        """Tell the observers of every publisher (``on_advertise``: the log creates its channels)."""
        for key, pub in self.pubs.items():
            self.twin.notify("on_advertise", pub.topic_name, self.type_names[key], pub.qos_profile)

    def _on_matched(self, info) -> None:
        """A subscriber matched or left a stream topic (executor thread): recount at the next round.
        A counter, not a reset of the due time: a recount under way in the twin thread would
        overwrite that, and one event during it must still bring another recount."""
        self._matched_events += 1

    def refresh_if_due(self) -> None:
        """The streams' subscriber counts, when they may have changed (before a telemetry round)."""
        now = time.monotonic()
        if now >= self._listeners_due or self._matched_events != self._matched_counted:
            self._matched_counted = self._matched_events  # read before counting
            # (at shutdown this raises RCLError: the twin thread's loop then stops quietly)
            self.outlet.refresh_listeners()
            self._listeners_due = now + LISTENER_REFRESH

    def subscribers(self, key: str) -> int:
        return self.pubs[key].get_subscription_count()

    def publish(self, key: str, msg: Any, stamp_ns: int, to_dds: bool = True) -> None:
        """Publish an rclpy message or its CDR bytes; the observers get the bytes."""
        try:
            if to_dds:
                self.pubs[key].publish(msg)
        except RCLError:
            if not self._context.ok():  # SIGINT/SIGTERM shut the context down under us: stopping
                self._on_stopped()
                return
            raise
        self.to_observers(key, msg, stamp_ns)
