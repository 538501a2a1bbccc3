"""The telemetry templates against rclpy's own type support (an independent decoder)."""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import AccelStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import FluidPressure, JointState, Temperature

from catapult_twin.plugin_api.events import TwinObserver
from catapult_twin.plugin_api.observers import hook_table
from catapult_twin.topics import telemetry_cdr as tc

STAMP_NS = 1_765_548_123_456_789_012  # 2025-12-12, every digit of the nanoseconds significant


def header_ok(msg, frame: str) -> None:
    assert msg.header.stamp.sec == STAMP_NS // 10**9
    assert msg.header.stamp.nanosec == STAMP_NS % 10**9
    assert msg.header.frame_id == frame


@pytest.mark.parametrize("names", [("trolley", "piston"), ("a",), ("joint_with_a_long_name", "b", "cc")])
@pytest.mark.parametrize("frame", ["", "guides", "abc"])
def test_joint_state_decodes_with_rclpy(names, frame):
    n = len(names)
    values = [1.0 + 0.5 * i for i in range(3 * n)]
    layout = tc.joint_state(frame, names)
    msg = deserialize_message(layout.encode(STAMP_NS, *values), JointState)
    header_ok(msg, frame)
    assert list(msg.name) == list(names)
    assert list(msg.position) == values[:n]
    assert list(msg.velocity) == values[n : 2 * n]
    assert list(msg.effort) == values[2 * n :]


@pytest.mark.parametrize("frame", ["", "receiver", "a_frame_of_odd_length"])
def test_stamped_types_decode_with_rclpy(frame):
    fp = deserialize_message(tc.fluid_pressure(frame).encode(STAMP_NS, 801325.5, 2.5), FluidPressure)
    header_ok(fp, frame)
    assert (fp.fluid_pressure, fp.variance) == (801325.5, 2.5)
    tm = deserialize_message(tc.temperature(frame).encode(STAMP_NS, -12.25, 0.125), Temperature)
    header_ok(tm, frame)
    assert (tm.temperature, tm.variance) == (-12.25, 0.125)
    ac = deserialize_message(tc.accel_stamped(frame).encode(STAMP_NS, 1, 2, 3, 4, 5, 6), AccelStamped)
    header_ok(ac, frame)
    lin, ang = ac.accel.linear, ac.accel.angular
    assert (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z) == (1, 2, 3, 4, 5, 6)
    v3 = deserialize_message(tc.vector3_stamped(frame).encode(STAMP_NS, math.pi, -0.0, 1e300), Vector3Stamped)
    header_ok(v3, frame)
    assert (v3.vector.x, v3.vector.y, v3.vector.z) == (math.pi, -0.0, 1e300)
    wr = deserialize_message(tc.wrench_stamped(frame).encode(STAMP_NS, 7, 8, 9, 10, 11, 12), WrenchStamped)
    header_ok(wr, frame)
    f, t = wr.wrench.force, wr.wrench.torque
    assert (f.x, f.y, f.z, t.x, t.y, t.z) == (7, 8, 9, 10, 11, 12)


def test_sizes_are_the_exact_cdr_length():
    # JointState, 2 joints, frame "": 4 encapsulation + 8 stamp + 4+1 frame (+3 pad) + 4 count
    # + 4+8 "trolley\0" + 4+7 "piston\0" (+1 pad) + 3 x (4 count + 4 pad + 16)  = 116
    assert tc.joint_state("", ("trolley", "piston")).size == 116
    # FluidPressure, frame "receiver": 4 + 8 + 4+9 (+3 pad) + 16 = 44
    assert tc.fluid_pressure("receiver").size == 44


def test_wrong_value_count_is_an_error():
    with pytest.raises(ValueError, match="6 values expected, got 5"):
        tc.joint_state("", ("trolley", "piston")).encode(0, 1, 2, 3, 4, 5)


def test_encode_leaves_the_template_untouched():
    layout = tc.fluid_pressure("receiver")
    first = layout.encode(5, 1.0, 0.0)
    layout.encode(6, 2.0, 0.0)
    assert layout.encode(5, 1.0, 0.0) == first


def test_hook_table_leaves_out_the_base_no_ops():
    class SampleOnly(TwinObserver):
        def on_sample(self, sample, stamp_ns):
            pass

    class Duck:  # not a TwinObserver: whatever it has is called
        def poll(self, stamp_ns):
            pass

    only, duck = SampleOnly(), Duck()
    table = hook_table([only, duck])
    assert table["on_sample"] == [only]
    assert table["poll"] == [duck]
    assert table["on_publish"] == []
    inst = SampleOnly()
    inst.on_publish = lambda topic, data, stamp_ns: None  # set on the instance
    assert hook_table([inst])["on_publish"] == [inst]
