"""The log's CDR packers (``catapult_twin.log.cdr`` and the generated ones): byte for byte what
rosbags serializes, and what rclpy serializes on random values.
"""

from __future__ import annotations

import pytest
from launch_driver import plain
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

EXACT_CDR_CASES = [
    ("std_msgs/msg/Bool", lambda m: m.Bool(data=True)),
    ("std_msgs/msg/Empty", lambda m: m.Empty()),
    ("std_msgs/msg/String", lambda m: m.String(data="ünïcode")),
    ("std_msgs/msg/Int8MultiArray", lambda m: m.Int8MultiArray(data=[1, -2, 3])),
    ("sensor_msgs/msg/JointState", lambda m: m.JointState(name=["a", "bcd"], position=[1.0], effort=[2.0, 3.0])),
    ("sensor_msgs/msg/FluidPressure", lambda m: m.FluidPressure(fluid_pressure=7e5, variance=1.0)),
    ("sensor_msgs/msg/Imu", lambda m: m.Imu()),
    ("geometry_msgs/msg/PoseArray", lambda m: m.PoseArray(poses=[m.Pose(), m.Pose()])),
    ("geometry_msgs/msg/WrenchStamped", lambda m: m.WrenchStamped()),
    ("diagnostic_msgs/msg/DiagnosticArray", lambda m: m.DiagnosticArray(status=[m.DiagnosticStatus(level=b"\x02", name="x", values=[m.KeyValue(key="k", value="")])])),
    ("rosgraph_msgs/msg/Clock", lambda m: m.Clock()),
]


@pytest.mark.parametrize(("type_name", "make"), EXACT_CDR_CASES, ids=[c[0] for c in EXACT_CDR_CASES])
def test_exact_cdr_is_what_rosbags_serializes(type_name, make):
    import importlib

    from rclpy.serialization import deserialize_message

    from catapult_twin.log.cdr import rclpy_exact, serialize_exact

    module = importlib.import_module(f"{type_name.split('/')[0]}.msg")
    msg = make(module)
    data = serialize_exact(msg)
    decoded = TYPESTORE.deserialize_cdr(data, type_name)
    assert plain(decoded) == plain(msg)
    assert data == bytes(TYPESTORE.serialize_cdr(decoded, type_name))  # byte for byte, zero padding
    assert len(rclpy_exact(msg)) == len(data)  # the rclpy path cuts at the same length
    assert plain(deserialize_message(data, type(msg))) == plain(msg)  # and rclpy reads it back


def test_generated_packers_match_rclpy_on_random_values():
    """The node's message types with random contents: packer == rosbags bytes, rclpy reads it back."""
    import random

    import diagnostic_msgs.msg as dm
    import geometry_msgs.msg as gm
    import sensor_msgs.msg as sm
    from rclpy.serialization import deserialize_message

    from catapult_twin.log.cdr import serialize_exact

    rng = random.Random(5)

    def text():
        return "".join(rng.choice("abcé_/ 0") for _ in range(rng.randrange(0, 12)))

    def stamp(msg):
        msg.header.stamp.sec = rng.randrange(-(2**31), 2**31)
        msg.header.stamp.nanosec = rng.randrange(0, 10**9)
        msg.header.frame_id = text()
        return msg

    for _ in range(200):
        n = rng.randrange(0, 5)
        js = stamp(sm.JointState(name=[text() for _ in range(n)], position=[rng.uniform(-1e3, 1e3) for _ in range(n)]))
        js.velocity = [rng.gauss(0, 1) for _ in range(rng.randrange(0, 3))]
        acc = stamp(gm.AccelStamped())
        acc.accel.linear.x, acc.accel.angular.z = rng.uniform(-1e4, 1e4), rng.uniform(-1, 1)
        fp = stamp(sm.FluidPressure(fluid_pressure=rng.uniform(0, 3e6), variance=rng.random()))
        wr = stamp(gm.WrenchStamped())
        wr.wrench.force.y = rng.uniform(-10, 10)
        tmp = stamp(sm.Temperature(temperature=rng.uniform(-50, 50)))
        diag = stamp(dm.DiagnosticArray())
        diag.status = [
            dm.DiagnosticStatus(level=bytes([rng.randrange(4)]), name=text(), message=text(), hardware_id=text(),
                                values=[dm.KeyValue(key=text(), value=text()) for _ in range(rng.randrange(3))])
            for _ in range(rng.randrange(3))
        ]
        for msg in (js, acc, fp, wr, tmp, diag):
            cls = type(msg)
            type_name = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
            data = serialize_exact(msg)
            assert plain(deserialize_message(data, cls)) == plain(msg), type_name
            assert data == bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(data, type_name), type_name)), type_name
