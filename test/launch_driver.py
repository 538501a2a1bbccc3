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

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The topics the driver publishes: (topic, type name, QoS).
TOPICS = (
    ("/catapult/state", "std_msgs/msg/String", LATCHED),
    ("/catapult/joint_states", "sensor_msgs/msg/JointState", QoSProfile(depth=10)),
    ("/catapult/pressure", "std_msgs/msg/Float64", QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)),
    ("/catapult/attached", "std_msgs/msg/Bool", QoSProfile(depth=10)),
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QoSProfile(depth=10)),
    ("/catapult/launch_speed", "std_msgs/msg/Float64", LATCHED),
    ("/catapult/launch_report", "diagnostic_msgs/msg/DiagnosticArray", LATCHED),
)


def context(node: str = "catapult") -> ObserverContext:
    return ObserverContext(node, "/", T0_NS, time.time_ns, lambda c, s: None, logging.getLogger("test_launch_log"))


@dataclass
class Published:
    """What the driver gave the observer."""

    messages: list = field(default_factory=list)  #: (topic, type_name, msg, stamp_ns)
    #: per message, when it was published on the twin's clock: its stamp, or the physics step
    #: reached when it is stamped earlier (launch_speed, launch_report): the expected log time, ns
    log_times: list = field(default_factory=list)
    samples: list = field(default_factory=list)  #: (Sample, stamp_ns)
    result: object = None
    separation_ns: int | None = None
    separation: object = None  #: the stepper's Separation
    settle_ns: int | None = None  #: stamp of the settled step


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


def launch_report(result, ns: int) -> dm.DiagnosticArray:
    """The node's ~/launch_report: the LaunchResult as key/values, stamped at ``ns`` (separation)."""
    msg = dm.DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    status = dm.DiagnosticStatus(level=b"\x00", name="/catapult: launch report", message="launch 1", hardware_id="catapult")
    status.values = [dm.KeyValue(key=k, value=repr(float("nan") if v is None else v)) for k, v in result.to_dict().items()]
    msg.status = [status]
    return msg


def drive(
    log, params=None, max_steps: int | None = None, publish_every: int = 10, end: bool = True, pre_arm: bool = True, advertise: bool = True
) -> Published:
    """One launch through ``log``'s hooks, in the node's order; ``max_steps`` stops early (abort).

    As the node does: the state topic and ``on_state`` at release (LAUNCHING) and separation
    (BRAKING); ``launch_speed`` at separation stamped with the separation instant; at settling
    ``launch_report`` (stamped at separation), ``on_settled``, ``on_launch_end`` and only then
    the transition to LAUNCHED. ``advertise=False``: the topics are known from an earlier
    launch (the node advertises once, at start).
    """
    params = params or load(None)
    out = Published()
    step_ns = None  # the last physics step handed to the log

    def publish(topic, type_name, msg, ns):
        log.on_publish(topic, serialize_exact(msg), ns)  # the node hands the observers CDR bytes
        out.messages.append((topic, type_name, msg, ns))
        out.log_times.append(ns if step_ns is None or ns >= step_ns else step_ns)

    previous = ["SAFE"]

    def state(text, ns):
        publish("/catapult/state", "std_msgs/msg/String", sd.String(data=text), ns)
        log.on_state(text, previous[0], "", ns)
        previous[0] = text

    if advertise:
        for topic, type_name, qos in TOPICS:
            log.on_advertise(topic, type_name, qos)
    if pre_arm:  # latched state published long before the launch
        publish("/catapult/state", "std_msgs/msg/String", sd.String(data="idle"), T0_NS - 60_000_000_000)
    stepper = LaunchStepper(params)
    arm_ns = T0_NS - 2_000_000_000
    log.on_arm(params, None, 1, arm_ns)
    state("armed", arm_ns + 1000)
    log.on_release(T0_NS)
    state("LAUNCHING", T0_NS)
    n = 0
    limit = max_steps if max_steps is not None else round(params.solver.t_max / stepper.dt)
    ns = T0_NS
    while not stepper.settled and n < limit:
        was_attached = stepper.separation is None
        sample = stepper.step()
        n += 1
        ns = stamp(sample.t)
        log.on_sample(sample, ns)
        step_ns = ns
        out.samples.append((sample, ns))
        if was_attached and stepper.separation is not None:
            sep_ns = stamp(stepper.separation.t)
            out.separation_ns = sep_ns
            out.separation = stepper.separation
            publish("/catapult/launch_speed", "std_msgs/msg/Float64", sd.Float64(data=stepper.separation.v), sep_ns)
            log.on_separation(stepper.separation, 5.0, sep_ns)
            state("BRAKING", ns)
            publish("/catapult/attached", "std_msgs/msg/Bool", sd.Bool(data=False), ns)
        if n % publish_every == 0:
            publish("/catapult/joint_states", "sensor_msgs/msg/JointState", joint_state(sample, ns), ns)
            publish("/catapult/pressure", "std_msgs/msg/Float64", sd.Float64(data=sample.d.p), ns)
        if n % 250 == 0:
            publish("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", diag(ns, n // 250 % 3), ns)
    if end:
        if stepper.settled:
            out.result = stepper.result()
            out.settle_ns = ns
            report_ns = out.separation_ns if out.separation_ns is not None else ns
            publish("/catapult/launch_report", "diagnostic_msgs/msg/DiagnosticArray", launch_report(out.result, report_ns), report_ns)
            log.on_settled(out.result, ns)
            log.on_launch_end("settled", out.result, ns)
            state("LAUNCHED", ns + 1000)  # the node's state machine moves on after on_launch_end
        else:
            state("aborted", ns)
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
