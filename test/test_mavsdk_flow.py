"""MAVSDK's standard takeoff flow against the twin: connect, wait until the global position and
home are OK, read home, arm, take off (the release), wait in_air, watch the position follow the
flight. The same steps as MAVSDK's takeoff example, through its native C++ core (the ``mavsdk``
wheel); every wait bounded, and the time each took printed (run with ``-s`` to see them).

Two twins, the 50 kg preset with the fly-out on for 10 s: ``no_ros``, the MAVLink-only twin
``catapult-twin sim --no-ros`` in a process of its own (the core with the vehicle, charge
instant), where the package has it; and ``mini``, test/vehicle_rig.py's MiniTwin (the launch
physics, the vehicle and the MAVLink link in a real-time thread, as the core drives them).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import free_udp_port
from vehicle_rig import MiniTwin

from catapult_twin.model import config

mavsdk = pytest.importorskip("mavsdk", reason="the MAVSDK binding (pip install mavsdk, requirements.txt)")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.telemetry import FixType, Telemetry  # noqa: E402

#: A ground station (MAVSDK's core, its own threads) and a twin (a process, or the real-time thread): not the fast tier.
pytestmark = [pytest.mark.slow, pytest.mark.process]

#: Bounds of each wait, s (generous: a loaded 2-core host; discovery includes the twin's start).
DISCOVER_S, HEALTH_S, ARMED_S, IN_AIR_S, WATCH_S = 30.0, 20.0, 15.0, 10.0, 6.0
#: Metres per degree of latitude near the default site (WGS-84 meridian arc at 35.4 deg S, rounded).
M_PER_DEG_LAT = 110_950.0


def wait_for(what: str, timeout: float, check):
    """Poll ``check()`` until truthy, or fail naming ``what``; returns (value, seconds waited)."""
    t0 = time.monotonic()
    while True:
        value = check()
        if value:
            return value, time.monotonic() - t0
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"MAVSDK flow: no {what} within {timeout:g} s")
        time.sleep(0.05)


REPO = Path(__file__).resolve().parents[1]
HAS_NO_ROS = importlib.util.find_spec("catapult_twin.standalone") is not None
FLYOUT_S = 10.0


class NoRosTwin:
    """``catapult-twin sim --no-ros`` in a process of its own, its MAVLink sent to ``url``."""

    def __init__(self, url: str):
        args = ["--params-file", str(REPO / "config" / "catapult.params.yaml"), "-p", f"mavlink.url:={url}",
                "-p", f"flyout.duration:={FLYOUT_S}", "-p", "charge.instant:=true", "-p", "log.enabled:=false"]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "catapult_twin", "sim", "--no-ros", *args], cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )
        self.loop_errors: list[str] = []

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            _, err = self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
            self.loop_errors.append("did not stop within 20 s of SIGINT")
        if self.proc.returncode != 0:
            self.loop_errors.append(f"exit status {self.proc.returncode}: {err[-2000:]}")


@pytest.mark.parametrize("kind", [
    pytest.param("no_ros", marks=pytest.mark.skipif(not HAS_NO_ROS, reason="no catapult_twin.standalone (sim --no-ros) yet")),
    "mini",
])
def test_mavsdk_standard_takeoff_flow_sees_an_aircraft(kind):
    base = config.build(config.load_file(REPO / "config" / "paper_50kg.yaml"))
    params = dataclasses.replace(base, flyout=dataclasses.replace(base.flyout, duration=FLYOUT_S))
    port = free_udp_port()
    drone_sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    drone_sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    url = f"udpout:127.0.0.1:{port}"
    twin = NoRosTwin(url) if kind == "no_ros" else MiniTwin(params, url).start()
    times: dict[str, float] = {}
    try:
        def autopilot():
            return next((s for s in drone_sdk.get_systems() if s.has_autopilot() and s.is_connected()), None)

        system, times["discovery"] = wait_for("system with an autopilot", DISCOVER_S, autopilot)
        telemetry, action = Telemetry(system), Action(system)
        print(f"\nflight mode {telemetry.flight_mode()!r} (MAVSDK decodes a generic autopilot's custom_mode as PX4's)")

        def health_ok():
            h = telemetry.health()
            return h if h.is_global_position_ok and h.is_home_position_ok else None

        health, times["health: global position and home OK"] = wait_for("global position and home OK", HEALTH_S, health_ok)
        assert health.is_armable, "SYS_STATUS pre-arm bit: an arm would be accepted in SAFE"
        home = telemetry.home()
        site = params.site
        assert home.latitude_deg == pytest.approx(site.latitude_deg, abs=2e-7)
        assert home.longitude_deg == pytest.approx(site.longitude_deg, abs=2e-7)
        assert home.absolute_altitude_m == pytest.approx(site.altitude_m, abs=0.01)
        gps = telemetry.gps_info()
        assert gps.num_satellites == 12 and gps.fix_type == FixType.FIX_3D, gps

        t0 = time.monotonic()
        action.arm()  # ARM_DISARM 1: SAFE -> CHARGING, ACCEPTED
        times["arm command"] = time.monotonic() - t0
        _, times["armed (charged)"] = wait_for("armed", ARMED_S, telemetry.armed)
        # the pre-arm bit drops once armed (an arm is refused in ARMED); SYS_STATUS comes at 1 Hz
        wait_for("is_armable false once armed", 3.0, lambda: not telemetry.health().is_armable)

        t0 = time.monotonic()
        action.takeoff()  # NAV_TAKEOFF: the release
        times["takeoff command"] = time.monotonic() - t0
        _, times["in_air"] = wait_for("in_air", IN_AIR_S, telemetry.in_air)

        # watch the climb-out: position and altitude follow the flight along the guides' azimuth
        track = []
        t_end = time.monotonic() + WATCH_S
        while time.monotonic() < t_end:
            p = telemetry.position()
            track.append((time.monotonic(), p.latitude_deg, p.longitude_deg, p.relative_altitude_m, p.absolute_altitude_m))
            time.sleep(0.2)
    finally:
        twin.stop()
        drone_sdk.destroy()
    print(f"\nMAVSDK flow against the {kind} twin, seconds per wait: " + ", ".join(f"{k} {v:.2f}" for k, v in times.items()))
    assert not twin.loop_errors, twin.loop_errors
    (ta, lat_a, lon_a, rel_a, _), (tb, lat_b, lon_b, rel_b, abs_b) = track[1], track[-1]
    north = (lat_b - lat_a) * M_PER_DEG_LAT
    east = (lon_b - lon_a) * M_PER_DEG_LAT * math.cos(math.radians(lat_a))
    bearing = math.degrees(math.atan2(east, north)) % 360.0
    speed = math.hypot(north, east) / (tb - ta)
    assert bearing == pytest.approx(params.launcher.azimuth_deg, abs=2.0), "the track follows the guides' azimuth"
    # the launch speed (17.5 m/s) held near it by the climb law: over the ground at 17-18.5 m/s
    assert 16.0 < speed < 19.0, f"ground speed from the positions {speed:.2f} m/s"
    assert rel_b > rel_a > -params.flyout.release_height, "the UAV climbs out"
    assert abs_b - rel_b == pytest.approx(params.site.altitude_m, abs=0.05), "absolute = home + relative"
