"""The aircraft's telemetry streams: what an autopilot tells a ground station about position,
attitude, health and battery, at an autopilot's default rates, each settable by the GCS.

Rates follow PX4's "normal" MAVLink mode, the one of its ground-station UDP link
(``streams_mode_normal`` in PX4-Autopilot src/modules/mavlink/mavlink_main.cpp): SYS_STATUS
1 Hz, GPS_RAW_INT 5 Hz, GLOBAL_POSITION_INT 5 Hz, ATTITUDE 15 Hz, HOME_POSITION 0.5 Hz,
BATTERY_STATUS 0.5 Hz, VFR_HUD 4 Hz (here: in the air outside the launch). The encoders are pure functions of a
``VehicleState``; ``Streams`` is the schedule with MAV_CMD_SET_MESSAGE_INTERVAL's semantics.
Documented in msg_docs/mavlink.md ("Messages sent", "Telemetry streams").
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav2

from ..plugin_api.events import VehicleState
from .messages import schedule

SYS_STATUS = mav2.MAVLINK_MSG_ID_SYS_STATUS
GPS_RAW_INT = mav2.MAVLINK_MSG_ID_GPS_RAW_INT
GLOBAL_POSITION_INT = mav2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
ATTITUDE = mav2.MAVLINK_MSG_ID_ATTITUDE
HOME_POSITION = mav2.MAVLINK_MSG_ID_HOME_POSITION
BATTERY_STATUS = mav2.MAVLINK_MSG_ID_BATTERY_STATUS
VFR_HUD = mav2.MAVLINK_MSG_ID_VFR_HUD

#: Default rate of each stream, Hz (PX4 mavlink_main.cpp streams_mode_normal; module docstring).
DEFAULT_RATES_HZ: dict[int, float] = {
    SYS_STATUS: 1.0,
    GPS_RAW_INT: 5.0,
    GLOBAL_POSITION_INT: 5.0,
    ATTITUDE: 15.0,
    HOME_POSITION: 0.5,
    BATTERY_STATUS: 0.5,
    VFR_HUD: 4.0,
}
#: Order in which streams due in the same poll go out (health first: MAVSDK's wait reads it).
STREAM_ORDER = (SYS_STATUS, HOME_POSITION, GPS_RAW_INT, GLOBAL_POSITION_INT, ATTITUDE, BATTERY_STATUS, VFR_HUD)

#: SYS_STATUS sensors the twin reports present, enabled and healthy: gyro, accelerometer, compass,
#: static and pitot pressure, GPS, the attitude estimate (AHRS) and the battery monitor.
SENSORS = (
    mav2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mav2.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
    | mav2.MAV_SYS_STATUS_SENSOR_GPS
    | mav2.MAV_SYS_STATUS_AHRS
    | mav2.MAV_SYS_STATUS_SENSOR_BATTERY
)
#: Present and enabled always; healthy exactly when an arm would be accepted (as ArduPilot does).
PREARM = mav2.MAV_SYS_STATUS_PREARM_CHECK

#: The battery: a 6S LiPo avionics pack shown at its nominal 22.2 V (3.7 V a cell), full, never draining.
BATTERY_CELLS = 6
BATTERY_CELL_MV = 3700
BATTERY_VOLTAGE_MV = BATTERY_CELLS * BATTERY_CELL_MV
BATTERY_REMAINING_PCT = 100
#: GPS_RAW_INT quality: a good 3D fix (HDOP 0.8, VDOP 1.2, 12 satellites; accuracies 1.0 m / 1.5 m / 0.1 m/s).
GPS_FIX = mav2.GPS_FIX_TYPE_3D_FIX
GPS_EPH, GPS_EPV, GPS_SATELLITES = 80, 120, 12
GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MM_S = 1000, 1500, 100
#: Below this ground speed GPS_RAW_INT's course over ground is unknown (UINT16_MAX), m/s.
COG_MIN_SPEED = 0.1
UINT16_MAX = 0xFFFF
INT16_MAX = 0x7FFF


def period_ns(rate_hz: float) -> int:
    """Period of a rate, ns."""
    return round(1e9 / rate_hz)


class Streams:
    """Which stream is due when; intervals settable as MAV_CMD_SET_MESSAGE_INTERVAL says
    (interval µs > 0: that interval; 0: back to the default; -1: off)."""

    def __init__(self) -> None:
        self._period = {m: period_ns(r) for m, r in DEFAULT_RATES_HZ.items()}
        self._next: dict[int, int | None] = dict.fromkeys(DEFAULT_RATES_HZ)

    @staticmethod
    def streamed(msg_id: int) -> bool:
        """True for the messages whose interval can be set."""
        return msg_id in DEFAULT_RATES_HZ

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """Apply MAV_CMD_SET_MESSAGE_INTERVAL; the MAV_RESULT: DENIED for a message not streamed
        or an interval below -1 (or not finite)."""
        if not self.streamed(msg_id) or not math.isfinite(interval_us) or interval_us < -1:
            return mav2.MAV_RESULT_DENIED
        if interval_us == -1:
            self._period[msg_id] = 0
        elif interval_us == 0:
            self._period[msg_id] = period_ns(DEFAULT_RATES_HZ[msg_id])
        else:
            self._period[msg_id] = max(1, round(interval_us * 1000))
        self._next[msg_id] = None  # the new rate starts now
        return mav2.MAV_RESULT_ACCEPTED

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL's interval_us: -1 off, 0 a message not streamed."""
        if not self.streamed(msg_id):
            return 0
        p = self._period[msg_id]
        return -1 if p == 0 else round(p / 1000)

    def due(self, msg_id: int, stamp_ns: int) -> bool:
        """True when ``msg_id`` should go out at ``stamp_ns``: ``messages.schedule`` (fixed rate on
        the node clock, re-anchored after a stall or a clock jump back); never while off."""
        p = self._period[msg_id]
        if p == 0:
            return False
        send, self._next[msg_id] = schedule(self._next[msg_id], stamp_ns, p)
        return send


def _e7(deg: float) -> int:
    return round(deg * 1e7)


def _cdeg(deg: float) -> int:
    """Centidegrees in [0, 35999]."""
    return round(deg * 100.0) % 36000


def wrap_pi(angle: float) -> float:
    """An angle in (-pi, pi], rad (ATTITUDE's yaw range)."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    return (a + 2.0 * math.pi if a <= 0.0 else a) - math.pi


def sys_status(mav: mav2.MAVLink, v: VehicleState):
    """SYS_STATUS: the sensors present/enabled/healthy, the pre-arm bit healthy iff ``ready_to_arm``."""
    health = SENSORS | (PREARM if v.ready_to_arm else 0)
    return mav.sys_status_encode(SENSORS | PREARM, SENSORS | PREARM, health, 0, BATTERY_VOLTAGE_MV, -1, BATTERY_REMAINING_PCT, 0, 0, 0, 0, 0, 0)


def gps_raw_int(mav: mav2.MAVLink, v: VehicleState, time_usec: int):
    """GPS_RAW_INT: a 3D fix at the vehicle's position, ground speed and course."""
    cog = _cdeg(v.heading_deg) if v.groundspeed >= COG_MIN_SPEED else UINT16_MAX
    return mav.gps_raw_int_encode(
        time_usec, GPS_FIX, _e7(v.lat_deg), _e7(v.lon_deg), round(v.alt_msl_m * 1000.0), GPS_EPH, GPS_EPV,
        round(v.groundspeed * 100.0), cog, GPS_SATELLITES, 0, GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MM_S, 0, 0,
    )


def global_position_int(mav: mav2.MAVLink, v: VehicleState, time_boot_ms: int):
    """GLOBAL_POSITION_INT: position, altitudes (MSL and over home), NED velocity, heading (yaw)."""
    return mav.global_position_int_encode(
        time_boot_ms, _e7(v.lat_deg), _e7(v.lon_deg), round(v.alt_msl_m * 1000.0), round(v.rel_alt_m * 1000.0),
        round(v.vn * 100.0), round(v.ve * 100.0), round(v.vd * 100.0), _cdeg(math.degrees(v.yaw)),
    )


def home_position(mav: mav2.MAVLink, v: VehicleState, time_usec: int):
    """HOME_POSITION: the site; the local frame's origin is home (x = y = z = 0), no approach."""
    return mav.home_position_encode(
        _e7(v.home_lat_deg), _e7(v.home_lon_deg), round(v.home_alt_msl_m * 1000.0), 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec,
    )


def attitude(mav: mav2.MAVLink, v: VehicleState, time_boot_ms: int):
    """ATTITUDE: roll, pitch, yaw in (-pi, pi]; body rates 0 (the point mass has none)."""
    return mav.attitude_encode(time_boot_ms, v.roll, v.pitch, wrap_pi(v.yaw), 0.0, 0.0, 0.0)


def battery_status(mav: mav2.MAVLink, v: VehicleState):
    """BATTERY_STATUS: the constant 6S pack (module constants); current, consumption, temperature unknown."""
    voltages = [BATTERY_VOLTAGE_MV] + [UINT16_MAX] * 9
    return mav.battery_status_encode(
        0, mav2.MAV_BATTERY_FUNCTION_ALL, mav2.MAV_BATTERY_TYPE_LIPO, INT16_MAX, voltages, -1, -1, -1,
        BATTERY_REMAINING_PCT, 0, mav2.MAV_BATTERY_CHARGE_STATE_OK,
    )


#: Encoder of each requestable position/health message, by id: (mav, vehicle, time_boot_ms, time_usec) -> message.
ENCODERS: dict[int, Callable] = {
    SYS_STATUS: lambda mav, v, ms, us: sys_status(mav, v),
    GPS_RAW_INT: lambda mav, v, ms, us: gps_raw_int(mav, v, us),
    GLOBAL_POSITION_INT: lambda mav, v, ms, us: global_position_int(mav, v, ms),
    ATTITUDE: lambda mav, v, ms, us: attitude(mav, v, ms),
    HOME_POSITION: lambda mav, v, ms, us: home_position(mav, v, us),
    BATTERY_STATUS: lambda mav, v, ms, us: battery_status(mav, v),
}
