"""The link's aircraft telemetry: GPS_RAW_INT, GLOBAL_POSITION_INT, HOME_POSITION, ATTITUDE,
SYS_STATUS, BATTERY_STATUS and VFR_HUD from ``on_vehicle``, their rates, and the stream commands.

The hooks are called directly (test/mavlink_rig.py) with a ``VehicleState`` built here; what
reaches a raw UDP socket is decoded with pymavlink and compared with values computed here
from the MAVLink message definitions (units, scalings) and msg_docs/mavlink.md.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mavlink_rig
import pytest
from mavlink_rig import COMP, SYS, NodeSteps, Wire, frame, make_link, wait_wire
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.model import CatapultParams
from catapult_twin.plugin_api.events import VehicleState

rig = mavlink_rig.rig

#: PX4's normal-mode stream rates (mavlink_main.cpp streams_mode_normal), Hz, as msg_docs states them.
PX4_NORMAL_HZ = {"SYS_STATUS": 1.0, "GPS_RAW_INT": 5.0, "GLOBAL_POSITION_INT": 5.0, "ATTITUDE": 15.0, "HOME_POSITION": 0.5, "BATTERY_STATUS": 0.5}

#: A UAV climbing out north-west of CMAC at 22 m/s, 8 deg path angle, heading 353 deg.
SPEED, GAMMA, HEADING = 22.0, math.radians(8.0), 353.0
FLYING = VehicleState(
    lat_deg=-35.3621234, lon_deg=149.1650987, alt_msl_m=612.345, rel_alt_m=28.345,
    vn=SPEED * math.cos(GAMMA) * math.cos(math.radians(HEADING)), ve=SPEED * math.cos(GAMMA) * math.sin(math.radians(HEADING)),
    vd=-SPEED * math.sin(GAMMA), roll=0.0, pitch=GAMMA, yaw=math.radians(HEADING), airspeed=SPEED,
    groundspeed=SPEED * math.cos(GAMMA), climb_rate=SPEED * math.sin(GAMMA), heading_deg=HEADING, in_air=True,
    phase="climb_out", home_lat_deg=-35.363261, home_lon_deg=149.165230, home_alt_msl_m=584.0, ready_to_arm=False,
)
ON_TROLLEY = dataclasses.replace(
    FLYING, lat_deg=-35.363261, lon_deg=149.165230, alt_msl_m=584.0, rel_alt_m=0.0, vn=0.0, ve=0.0, vd=0.0, pitch=0.0,
    airspeed=0.0, groundspeed=0.0, climb_rate=0.0, in_air=False, phase="on_trolley", ready_to_arm=True,
)


class Rig:
    """A link sending to a raw socket, polled on node-clock steps of 10 ms (``NodeSteps``)."""

    def __init__(self, twin, vehicle: VehicleState | None):
        self.wire = Wire()
        self.link = make_link(twin, f"udpout:127.0.0.1:{self.wire.port}")
        self.steps = NodeSteps(twin.boot_ns, 0.01)
        self.vehicle = vehicle

    def run(self, seconds: float) -> list:
        """Poll for ``seconds`` of node time, the vehicle handed over before each poll; the messages received."""
        start = len(self.wire.msgs)
        for _ in range(round(seconds / 0.01)):
            stamp = self.steps()
            if self.vehicle is not None:
                self.link.on_vehicle(self.vehicle, stamp)
            self.link.poll(stamp)
            self.wire.drain()
        wait_wire(self.link, lambda: self.steps.t_ns, [self.wire], lambda: True, "draining")
        return self.wire.msgs[start:]

    def command(self, command: int, *params: float) -> None:
        """Send a COMMAND_LONG from a ground station (the link's address is the source of its frames)."""
        wait_wire(self.link, self.steps, [self.wire], lambda: self.wire.senders, "the link's first frame")
        p = [*params, *[0.0] * (7 - len(params))]
        self.wire.send(frame(mav2.MAVLink_command_long_message(SYS, COMP, command, 0, *p)), next(iter(self.wire.senders))[1])

    def answer(self, command: int, then: str | None = None):
        """Poll until the ACK of ``command`` (and a ``then`` message after it) arrive; (ack, then-message)."""
        start = len(self.wire.msgs)

        def got():
            new = self.wire.msgs[start:]
            ack = [m for m in new if m.get_type() == "COMMAND_ACK" and m.command == command]
            if not ack:
                return None
            if then is None:
                return ack[0], None
            after = [m for m in new[new.index(ack[0]) :] if m.get_type() == then]
            return (ack[0], after[0]) if after else None

        wait_wire(self.link, self.steps, [self.wire], lambda: got() is not None, f"the answer to command {command}")
        return got()

    def close(self):
        self.wire.close()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def doc_stream_table() -> dict[str, tuple[int, float]]:
    """msg_docs/mavlink.md's "Telemetry streams" table: stream -> (message id, default rate Hz)."""
    text = (Path(__file__).resolve().parents[1] / "msg_docs" / "mavlink.md").read_text()
    section = text[text.index("## Telemetry streams") :]
    rows = {}
    for line in section[: section.index("\n#")].splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[1].isdigit():
            rows[cells[0]] = (int(cells[1]), float(cells[2].split()[0]))
    return rows


def test_the_documented_stream_table_is_px4_normal_mode_and_the_ids_are_mavlinks():
    # msg_docs/mavlink.md: every row of the stream table
    table = doc_stream_table()
    assert {k: hz for k, (_, hz) in table.items() if k != "VFR_HUD"} == PX4_NORMAL_HZ
    assert table["VFR_HUD"][1] == 4.0  # PX4 normal mode's VFR_HUD
    for name, (mid, _) in table.items():
        assert getattr(mav2, f"MAVLINK_MSG_ID_{name}") == mid, name


def counts(msgs: list) -> dict[str, int]:
    out: dict[str, int] = {}
    for m in msgs:
        out[m.get_type()] = out.get(m.get_type(), 0) + 1
    return out


def test_streams_at_px4_normal_rates_and_nothing_without_a_vehicle(rig):
    # msg_docs/mavlink.md: SYS_STATUS, GPS_RAW_INT, GLOBAL_POSITION_INT, ATTITUDE, HOME_POSITION, BATTERY_STATUS
    _, twin, _ = rig
    with Rig(twin, None) as r:
        none = counts(r.run(2.0))
        assert not set(none) & set(PX4_NORMAL_HZ), f"telemetry before the twin told where the aircraft is: {none}"
        r.vehicle = ON_TROLLEY
        got = counts(r.run(8.0))
    for name, hz in PX4_NORMAL_HZ.items():
        want = hz * 8.0
        assert abs(got.get(name, 0) - want) <= 1, f"{name}: {got.get(name, 0)} in 8 s, want {want:g} (+-1)"
    # on the ground the HUD stays at 1 Hz with the heartbeat (not the in-air 4 Hz)
    assert abs(got["VFR_HUD"] - 8) <= 1 and abs(got["HEARTBEAT"] - 8) <= 1


def test_field_values_follow_the_vehicle_state(rig):
    # msg_docs/mavlink.md: GPS_RAW_INT, GLOBAL_POSITION_INT, HOME_POSITION, ATTITUDE, BATTERY_STATUS, VFR_HUD
    _, twin, _ = rig
    link_params = CatapultParams()
    with Rig(twin, FLYING) as r:
        r.link.on_arm(link_params, _prediction(), 1, r.steps.t_ns)
        msgs = r.run(2.5)
    last = {m.get_type(): m for m in msgs}
    gps, pos, home, att, bat, hud = (last[n] for n in ("GPS_RAW_INT", "GLOBAL_POSITION_INT", "HOME_POSITION", "ATTITUDE", "BATTERY_STATUS", "VFR_HUD"))
    # degE7, mm, cm/s, cdeg: the MAVLink common.xml units
    assert (gps.lat, gps.lon, gps.alt) == (-353621234, 1491650987, 612345)
    assert gps.fix_type == mav2.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible == 12 and (gps.eph, gps.epv) == (80, 120)
    assert gps.vel == round(100 * SPEED * math.cos(GAMMA)) and gps.cog == 35300
    assert (pos.lat, pos.lon, pos.alt, pos.relative_alt) == (-353621234, 1491650987, 612345, 28345)
    assert (pos.vx, pos.vy, pos.vz) == (round(100 * FLYING.vn), round(100 * FLYING.ve), round(100 * FLYING.vd)) and pos.hdg == 35300
    assert (home.latitude, home.longitude, home.altitude) == (-353632610, 1491652300, 584000) and (home.x, home.y, home.z) == (0, 0, 0)
    # ATTITUDE yaw in (-pi, pi]: 353 deg is -7 deg
    assert att.yaw == pytest.approx(math.radians(-7.0), abs=1e-6) and att.pitch == pytest.approx(GAMMA, abs=1e-6) and att.roll == 0.0
    assert bat.voltages[0] == 22200 and bat.voltages[1] == 0xFFFF and bat.battery_remaining == 100 and bat.current_battery == -1
    assert bat.type == mav2.MAV_BATTERY_TYPE_LIPO and bat.temperature == 0x7FFF
    # in the air outside the launch the HUD follows the flight at 4 Hz: MSL altitude, heading in whole degrees
    assert hud.airspeed == pytest.approx(SPEED) and hud.groundspeed == pytest.approx(SPEED * math.cos(GAMMA), rel=1e-6)
    assert hud.alt == pytest.approx(612.345, abs=1e-3) and hud.climb == pytest.approx(SPEED * math.sin(GAMMA), rel=1e-6) and hud.heading == 353
    assert abs(counts(msgs)["VFR_HUD"] - 10) <= 1
    # throttle: the propeller law at the airspeed, T(v) = T0 max(0, 1 - v / (J0 f D)), in percent
    p = link_params
    assert hud.throttle == round(100 * max(0.0, 1.0 - SPEED / p.zero_thrust_speed))


def _prediction():
    from catapult_twin.model import simulate

    return simulate(CatapultParams(), series=False).result


@pytest.mark.parametrize("ready", [True, False])
def test_sys_status_sensors_and_the_prearm_bit(rig, ready):
    # msg_docs/mavlink.md: SYS_STATUS
    _, twin, _ = rig
    with Rig(twin, dataclasses.replace(ON_TROLLEY, ready_to_arm=ready)) as r:
        st = [m for m in r.run(1.5) if m.get_type() == "SYS_STATUS"][-1]
    s = mav2
    sensors = (
        s.MAV_SYS_STATUS_SENSOR_3D_GYRO | s.MAV_SYS_STATUS_SENSOR_3D_ACCEL | s.MAV_SYS_STATUS_SENSOR_3D_MAG
        | s.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | s.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
        | s.MAV_SYS_STATUS_SENSOR_GPS | s.MAV_SYS_STATUS_AHRS | s.MAV_SYS_STATUS_SENSOR_BATTERY
    )
    prearm = s.MAV_SYS_STATUS_PREARM_CHECK
    assert st.onboard_control_sensors_present == sensors | prearm == st.onboard_control_sensors_enabled
    # MAVSDK: is_global_position_ok = GPS present & healthy; is_armable = PREARM_CHECK healthy
    assert st.onboard_control_sensors_health == sensors | (prearm if ready else 0)
    assert st.voltage_battery == 22200 and st.battery_remaining == 100


def test_set_message_interval_rate_off_default_and_refusals(rig):
    # msg_docs/mavlink.md: MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_GET_MESSAGE_INTERVAL
    _, twin, _ = rig
    cmd = mav2.MAV_CMD_SET_MESSAGE_INTERVAL
    att = float(mav2.MAVLINK_MSG_ID_ATTITUDE)
    with Rig(twin, ON_TROLLEY) as r:
        r.command(cmd, att, 250_000.0)  # 4 Hz
        assert r.answer(cmd)[0].result == mav2.MAV_RESULT_ACCEPTED
        assert abs(counts(r.run(5.0)).get("ATTITUDE", 0) - 20) <= 1
        r.command(mav2.MAV_CMD_GET_MESSAGE_INTERVAL, att)
        ack, interval = r.answer(mav2.MAV_CMD_GET_MESSAGE_INTERVAL, then="MESSAGE_INTERVAL")
        assert ack.result == mav2.MAV_RESULT_ACCEPTED and (interval.message_id, interval.interval_us) == (30, 250_000)
        r.command(cmd, att, -1.0)  # off
        assert r.answer(cmd)[0].result == mav2.MAV_RESULT_ACCEPTED
        assert counts(r.run(2.0)).get("ATTITUDE", 0) == 0
        r.command(cmd, att, 0.0)  # the default again
        r.answer(cmd)
        assert abs(counts(r.run(4.0)).get("ATTITUDE", 0) - 60) <= 1
        for bad in ((float(mav2.MAVLINK_MSG_ID_RC_CHANNELS), 100_000.0), (att, -2.0)):
            r.command(cmd, *bad)
            assert r.answer(cmd)[0].result == mav2.MAV_RESULT_DENIED, bad


def test_home_on_request_and_before_any_vehicle(rig):
    # msg_docs/mavlink.md: MAV_CMD_GET_HOME_POSITION, MAV_CMD_REQUEST_MESSAGE
    _, twin, _ = rig
    with Rig(twin, None) as r:
        r.command(mav2.MAV_CMD_REQUEST_MESSAGE, float(mav2.MAVLINK_MSG_ID_HOME_POSITION))
        assert r.answer(mav2.MAV_CMD_REQUEST_MESSAGE)[0].result == mav2.MAV_RESULT_TEMPORARILY_REJECTED  # no site known yet
        r.vehicle = FLYING
        r.run(0.05)
        for command, p1 in ((mav2.MAV_CMD_REQUEST_MESSAGE, 242.0), (mav2.MAV_CMD_GET_HOME_POSITION, 0.0)):
            r.command(command, p1)
            ack, home = r.answer(command, then="HOME_POSITION")
            assert ack.result == mav2.MAV_RESULT_ACCEPTED and (home.latitude, home.longitude, home.altitude) == (-353632610, 1491652300, 584000)
        for mid, name in ((24, "GPS_RAW_INT"), (33, "GLOBAL_POSITION_INT"), (30, "ATTITUDE"), (1, "SYS_STATUS"), (147, "BATTERY_STATUS"),
                          (74, "VFR_HUD"), (245, "EXTENDED_SYS_STATE"), (0, "HEARTBEAT")):
            r.command(mav2.MAV_CMD_REQUEST_MESSAGE, float(mid))
            ack, _reply = r.answer(mav2.MAV_CMD_REQUEST_MESSAGE, then=name)
            assert ack.result == mav2.MAV_RESULT_ACCEPTED, name


def test_a_climb_out_that_ends_on_the_ground_lands_the_vehicle(rig):
    # msg_docs/mavlink.md: EXTENDED_SYS_STATE, on_ground
    _, twin, _ = rig
    with Rig(twin, FLYING) as r:
        r.link.on_state("LAUNCHING", "ARMED", "", r.steps.t_ns)
        r.link.on_separation(mavlink_rig.a_separation(), 5.0, r.steps.t_ns)
        r.link.on_state("BRAKING", "LAUNCHING", "", r.steps.t_ns)
        flying = [m.landed_state for m in r.run(1.5) if m.get_type() == "EXTENDED_SYS_STATE"]
        r.vehicle = dataclasses.replace(FLYING, phase="on_ground", in_air=False, airspeed=0.0, groundspeed=0.0, vn=0.0, ve=0.0, vd=0.0)
        down = [m.landed_state for m in r.run(1.5) if m.get_type() == "EXTENDED_SYS_STATE"]
        r.link.on_state("LAUNCHED", "BRAKING", "", r.steps.t_ns)  # the trolley settles later: still on the ground
        later = [m.landed_state for m in r.run(1.5) if m.get_type() == "EXTENDED_SYS_STATE"]
    assert flying and flying[-1] == mav2.MAV_LANDED_STATE_IN_AIR  # (TAKEOFF from LAUNCHING first)
    assert down and down[-1] == mav2.MAV_LANDED_STATE_ON_GROUND
    assert later and set(later) == {mav2.MAV_LANDED_STATE_ON_GROUND}
