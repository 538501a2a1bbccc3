"""The aircraft on ROS: ``~/uav/odometry`` (nav_msgs/Odometry) and ``~/uav/fix`` (sensor_msgs/NavSatFix).

From the core's ``VehicleState`` (twin/vehicle.py). The odometry is in frame ``site``: the local
east-north-up tangent plane at the guides' start (REP 103: x east, y north, z up), child frame
``uav`` (x forward, y left, z up: FLU); its twist is the velocity in the child frame, as
nav_msgs/Odometry has it. The attitude converts from the autopilot's convention (roll right wing
down, pitch nose up, yaw the true heading clockwise from north) to REP 103: the same roll,
pitch negated, yaw pi/2 - heading. The fix is the WGS-84 position, its altitude the site's MSL
altitude plus the height (the geoid is not modelled: msg_docs/topics.md).
"""

from __future__ import annotations

import math

from nav_msgs.msg import Odometry
from sensor_msgs.msg import NavSatFix, NavSatStatus

from ..plugin_api.events import VehicleState
from .frames import FRAME_UAV, stamp

#: Frame of the odometry: the site's east-north-up plane (twin/site.py).
FRAME_SITE = "site"
#: The topic keys (topics/table.py).
VEHICLE_KEYS = ("uav_odometry", "uav_fix")
#: Their rate, wall Hz: a ground station's map and a 3D view follow a UAV at 20 Hz (PX4 sends
#: its position at 5-50 Hz); built from message classes, ~0.1 ms each, so not at every round.
VEHICLE_RATE_HZ = 20.0


def quaternion_enu(state: VehicleState) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the body (FLU) in the site frame (ENU), from the autopilot's roll/pitch/yaw."""
    roll, pitch, yaw = state.roll, -state.pitch, math.pi / 2.0 - state.yaw
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def _rotate_into_body(q: tuple[float, float, float, float], v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``v`` (site frame) in the body frame: the inverse rotation of ``q``."""
    x, y, z, w = q
    x, y, z = -x, -y, -z  # the conjugate
    vx, vy, vz = v
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx)


def odometry(state: VehicleState, stamp_ns: int) -> Odometry:
    """The aircraft's pose and velocity in the site frame (the velocity in the body frame)."""
    msg = Odometry()
    msg.header.stamp = stamp(stamp_ns)
    msg.header.frame_id = FRAME_SITE
    msg.child_frame_id = FRAME_UAV
    p = msg.pose.pose.position
    p.x, p.y, p.z = state.east_m, state.north_m, state.up_m
    q = quaternion_enu(state)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    t = msg.twist.twist.linear
    t.x, t.y, t.z = _rotate_into_body(q, (state.ve, state.vn, -state.vd))
    return msg


def nav_sat_fix(state: VehicleState, stamp_ns: int) -> NavSatFix:
    """The aircraft's WGS-84 position (a 3D fix from GPS; covariance not given)."""
    msg = NavSatFix()
    msg.header.stamp = stamp(stamp_ns)
    msg.header.frame_id = FRAME_UAV
    msg.status.status = NavSatStatus.STATUS_FIX
    msg.status.service = NavSatStatus.SERVICE_GPS
    msg.latitude, msg.longitude, msg.altitude = state.lat_deg, state.lon_deg, state.alt_msl_m
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    return msg
