"""Drive a launch-log observer the way the node does, with a real LaunchStepper and real rclpy messages.

Shared by the launch-log, replay and report tests. Records what was "published" so the
tests can compare the file's contents against it with an independent reader (rosbags).
"""

from __future__ import annotations

import array
import logging
import math
import time
from dataclasses import dataclass, field

import diagnostic_msgs.msg as dm
import sensor_msgs.msg as sm
import std_msgs.msg as sd
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from catapult_twin.log.cdr import serialize_exact
from catapult_twin.model import LaunchStepper
from catapult_twin.model.config import load
from catapult_twin.plugin_api.observers import ObserverContext

#: Node clock at lock release in the tests, ns (a plausible epoch time).
T0_NS = 1_765_000_000_000_000_000

#: The topics the driver publishes: (topic, type name, QoS).
TOPICS = (
    ("/catapult/state", "std_msgs/msg/String", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)),
    ("/catapult/joint_states", "sensor_msgs/msg/JointState", QoSProfile(depth=10)),
    ("/catapult/pressure", "std_msgs/msg/Float64", QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)),
    ("/catapult/attached", "std_msgs/msg/Bool", QoSProfile(depth=10)),
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QoSProfile(depth=10)),
)


def context(node: str = "catapult") -> ObserverContext:
    return ObserverContext(node, "/", T0_NS, time.time_ns, lambda c, s: None, logging.getLogger("test_launch_log"))


@dataclass
class Published:
    """What the driver gave the observer."""

    messages: list = field(default_factory=list)  #: (topic, type_name, msg, stamp_ns)
    samples: list = field(default_factory=list)  #: (Sample, stamp_ns)
    result: object = None
    separation_ns: int | None = None
    separation: object = None  #: the stepper's Separation


def stamp(sample_t: float) -> int:
    return T0_NS + round(sample_t * 1e9)


def joint_state(s, ns: int) -> sm.JointState:
    msg = sm.JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    msg.header.frame_id = "catapult"
    msg.name = ["trolley", "piston"]
    msg.position = [s.d.s, s.d.x_p]
    msg.velocity = [s.d.v, s.d.v_p]
    return msg


def diag(ns: int, level: int) -> dm.DiagnosticArray:
    msg = dm.DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    status = dm.DiagnosticStatus(level=bytes([level]), name="catapult: twin", message="ok é", hardware_id="sim")
    status.values = [dm.KeyValue(key="phase", value="attached"), dm.KeyValue(key="n", value=str(ns))]
    msg.status = [status]
    return msg


def drive(log, params=None, max_steps: int | None = None, publish_every: int = 10, end: bool = True, pre_arm: bool = True) -> Published:
    """One launch through ``log``'s hooks; ``max_steps`` stops early (abort)."""
    params = params or load(None)
    out = Published()

    def publish(topic, type_name, msg, ns):
        log.on_publish(topic, serialize_exact(msg), ns)  # the node hands the observers CDR bytes
        out.messages.append((topic, type_name, msg, ns))

    for topic, type_name, qos in TOPICS:
        log.on_advertise(topic, type_name, qos)
    if pre_arm:  # latched state published long before the launch
        publish("/catapult/state", "std_msgs/msg/String", sd.String(data="idle"), T0_NS - 60_000_000_000)
    stepper = LaunchStepper(params)
    arm_ns = T0_NS - 2_000_000_000
    log.on_arm(params, None, 1, arm_ns)
    publish("/catapult/state", "std_msgs/msg/String", sd.String(data="armed"), arm_ns + 1000)
    log.on_release(T0_NS)
    n = 0
    limit = max_steps if max_steps is not None else round(params.solver.t_max / stepper.dt)
    ns = T0_NS
    while not stepper.settled and n < limit:
        was_attached = stepper.separation is None
        sample = stepper.step()
        n += 1
        ns = stamp(sample.t)
        log.on_sample(sample, ns)
        out.samples.append((sample, ns))
        if was_attached and stepper.separation is not None:
            sep_ns = stamp(stepper.separation.t)
            out.separation_ns = sep_ns
            out.separation = stepper.separation
            log.on_separation(stepper.separation, 5.0, sep_ns)
            publish("/catapult/attached", "std_msgs/msg/Bool", sd.Bool(data=False), ns)
        if n % publish_every == 0:
            publish("/catapult/joint_states", "sensor_msgs/msg/JointState", joint_state(sample, ns), ns)
            publish("/catapult/pressure", "std_msgs/msg/Float64", sd.Float64(data=sample.d.p), ns)
        if n % 250 == 0:
            publish("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", diag(ns, n // 250 % 3), ns)
    if end:
        if stepper.settled:
            out.result = stepper.result()
            log.on_settled(out.result, ns)
            publish("/catapult/state", "std_msgs/msg/String", sd.String(data="settled"), ns)
            log.on_launch_end("settled", out.result, ns)
        else:
            publish("/catapult/state", "std_msgs/msg/String", sd.String(data="aborted"), ns)
            log.on_launch_end("aborted", None, ns)
    return out


def plain(value):
    """rclpy or rosbags message -> nested dicts/lists of Python values, for exact comparison."""
    if hasattr(value, "get_fields_and_field_types"):
        return {k: plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__ if k not in ("__msgtype__", "structure_needs_at_least_one_member") and not k.isupper()}
    if isinstance(value, bytes) and len(value) == 1:
        return value[0]
    if isinstance(value, (list, tuple, array.array)) or type(value).__name__ == "ndarray":
        return [plain(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        return value.item()
    return value


def same_float(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b
