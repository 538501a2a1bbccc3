"""``~/uav/odometry`` and ``~/uav/fix`` (topics/vehicle.py) against the geometry by hand, and on the wire.

The attitude is checked by what it does: the body's forward axis, rotated by the published
quaternion, must point along the flight path (heading clockwise from north, pitch up), its left
axis level for a level wing; the body-frame twist of a point mass flying its path is
``(airspeed, 0, 0)``. The messages are read back from their CDR bytes by rclpy's own type support.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import NavSatFix

from catapult_twin.log.cdr import serialize_exact
from catapult_twin.plugin_api.events import VehicleState
from catapult_twin.topics import vehicle as uav


def state(heading_deg: float, pitch_deg: float, roll_deg: float = 0.0, speed: float = 17.5) -> VehicleState:
    yaw, gamma = math.radians(heading_deg), math.radians(pitch_deg)
    horizontal = speed * math.cos(gamma)
    return VehicleState(
        lat_deg=-35.36, lon_deg=149.17, alt_msl_m=600.0, rel_alt_m=16.0,
        vn=horizontal * math.cos(yaw), ve=horizontal * math.sin(yaw), vd=-speed * math.sin(gamma),
        roll=math.radians(roll_deg), pitch=gamma, yaw=yaw, airspeed=speed, groundspeed=horizontal,
        climb_rate=speed * math.sin(gamma), heading_deg=heading_deg, in_air=True, phase="climb_out",
        home_lat_deg=-35.363261, home_lon_deg=149.16523, home_alt_msl_m=584.0, east_m=12.0, north_m=-40.0, up_m=16.0,
    )  # fmt: skip


def rotation(q) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w), written out by hand."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


@pytest.mark.parametrize(("heading", "pitch", "roll"), [(0.0, 0.0, 0.0), (90.0, 10.0, 0.0), (353.0, 5.0, 0.0), (200.0, -3.0, 30.0)])
def test_the_body_axes_point_along_the_flight_path(heading, pitch, roll):
    # msg_docs/topics.md: ~/uav/odometry, frame "site" (ENU), child "uav" (FLU), twist in the body frame
    st = state(heading, pitch, roll)
    msg = deserialize_message(serialize_exact(uav.odometry(st, 1_234_000_000)), Odometry)
    q = (msg.pose.pose.orientation.x, msg.pose.pose.orientation.y, msg.pose.pose.orientation.z, msg.pose.pose.orientation.w)
    assert sum(c * c for c in q) == pytest.approx(1.0)
    r = rotation(q)
    h, g = math.radians(heading), math.radians(pitch)
    forward = np.array([math.sin(h) * math.cos(g), math.cos(h) * math.cos(g), math.sin(g)])  # ENU
    assert r[:, 0] == pytest.approx(forward, abs=1e-12)
    # the left wing: level when not banked; a right-wing-down bank raises it by the bank angle
    assert r[2, 1] == pytest.approx(math.cos(g) * math.sin(math.radians(roll)), abs=1e-12)
    v = msg.twist.twist.linear
    assert (v.x, v.y, v.z) == pytest.approx((st.airspeed, 0.0, 0.0), abs=1e-9)
    assert msg.header.frame_id == "site" and msg.child_frame_id == "uav"
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z) == (12.0, -40.0, 16.0)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 234_000_000)


def test_the_fix_is_the_wgs84_position():
    # msg_docs/topics.md: ~/uav/fix
    st = state(353.0, 5.0)
    msg = deserialize_message(serialize_exact(uav.nav_sat_fix(st, 5)), NavSatFix)
    assert (msg.latitude, msg.longitude, msg.altitude) == (-35.36, 149.17, 600.0)
    assert msg.status.status == 0 and msg.status.service == 1  # STATUS_FIX, SERVICE_GPS
    assert msg.position_covariance_type == 0 and msg.header.frame_id == "uav"


def test_the_outlet_publishes_both_for_a_listener_or_a_logger_only():
    # msg_docs/topics.md: ~/uav/odometry and ~/uav/fix, every telemetry round, built only when
    # someone listens or an observer logs
    from catapult_twin.topics.outlet import Publisher, TopicOutlet

    sent = []

    class Pub(Publisher):
        count = 0

        def subscribers(self, key):
            return self.count if key in ("uav_odometry", "uav_fix") else 0

        def publish(self, key, msg, stamp_ns, to_dds=True):
            sent.append((key, to_dds))

    pub = Pub()
    logging = [False]
    wall = [100.0]
    out = TopicOutlet(pub, "/catapult", "catapult", lambda: logging[0], wall_clock=lambda: wall[0])
    out.vehicle(state(0, 0), 1)
    assert sent == []  # nobody listens, nothing logs: nothing built
    logging[0] = True
    wall[0] += 0.05
    out.vehicle(state(0, 0), 2)
    assert sent == [("uav_odometry", False), ("uav_fix", False)]  # to the log only
    pub.count = 1
    out.refresh_listeners()
    wall[0] += 0.05
    out.vehicle(state(0, 0), 3)
    assert sent[2:] == [("uav_odometry", True), ("uav_fix", True)]
    # 20 Hz of wall time (topics.md): telemetry rounds at 200 Hz for 1 s give 20 of each
    sent.clear()
    for _ in range(200):
        wall[0] += 0.005
        out.vehicle(state(0, 0), 4)
    assert 2 * 19 <= len(sent) <= 2 * 21, len(sent)  # 20 a second, give or take the window's ends
