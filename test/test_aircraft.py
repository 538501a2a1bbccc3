"""The core tells its observers where the aircraft is (twin/aircraft.py), in process, virtual time.

``InProcessTwin`` drives the same ``Twin`` the node and the MAVLink-only twin run; an observer
records every ``on_vehicle``. Expected positions come from test_site.py's exact ECEF reference
and from the launch's own reported figures (separation travel, launch speed), not from the
vehicle: on the trolley at the site, moving along the guides, at separation the launch speed,
then the climb-out and the loiter, and a reset back to the site; ``ready_to_arm`` exactly when
an arm is accepted.
"""

from __future__ import annotations

import itertools
import math

import pytest
from test_site import exact_enu_to_geodetic

from catapult_twin.client.errors import ParameterRefusedError
from catapult_twin.client.in_process import InProcessTwin
from catapult_twin.model import Separation
from catapult_twin.model.flyout import fly_out
from catapult_twin.plugin_api.events import TwinObserver, VehicleState


class Recorder(TwinObserver):
    """Every ``on_vehicle`` (stamp, state)."""

    def __init__(self):
        self.seen: list[tuple[int, VehicleState]] = []

    def on_vehicle(self, vehicle: VehicleState, stamp_ns: int) -> None:
        self.seen.append((stamp_ns, vehicle))

    @property
    def last(self) -> VehicleState:
        return self.seen[-1][1]


def metres_between(a: VehicleState, lat: float, lon: float) -> float:
    """Horizontal distance, m, near the site (flat: fine at metres)."""
    north = (a.lat_deg - lat) * 111_000.0
    east = (a.lon_deg - lon) * 111_000.0 * math.cos(math.radians(lat))
    return math.hypot(north, east)


@pytest.fixture
def twin():
    rec = Recorder()
    t = InProcessTwin({"charge.instant": True, "flyout.duration": 8.0, "launcher.elevation_deg": 5.0}, observers=[rec])
    yield t, rec
    t.close()


def test_a_launch_as_a_ground_station_sees_it(twin):
    t, rec = twin
    site = t.twin.params.site
    t.advance(0.1)
    at_rest = rec.last
    assert at_rest.phase == "on_trolley" and not at_rest.in_air and at_rest.ready_to_arm
    assert (at_rest.lat_deg, at_rest.lon_deg, at_rest.alt_msl_m) == pytest.approx((site.latitude_deg, site.longitude_deg, site.altitude_m), abs=1e-9)
    assert t.arm().success
    t.wait_for_state("ARMED")
    t.advance(0.05)
    assert not rec.last.ready_to_arm, "armed: an arm would be refused"
    n_before = len(rec.seen)
    assert t.release().success
    speed = t.launch_speed()
    report = t.report()
    moving = rec.seen[n_before:]
    # every physics step told it while the physics ran (1 ms grid)
    stamps = [s for s, v in moving if v.phase == "on_trolley" and v.airspeed > 0]
    assert stamps and all(b - a == 1_000_000 for a, b in itertools.pairwise(stamps))
    # on the trolley: along the guides (azimuth 353 deg, elevation 5 deg), no faster than the launch speed
    last_attached = [v for _, v in moving if v.phase == "on_trolley"][-1]
    assert last_attached.heading_deg == pytest.approx(353.0) and last_attached.pitch == pytest.approx(math.radians(5.0))
    assert 0.8 * speed < last_attached.airspeed < 1.01 * speed  # the trolley peaks just before separation
    first_free = next(v for _, v in moving if v.phase != "on_trolley")
    assert first_free.phase == "climb_out" and first_free.in_air
    # the separation point: separation_travel along the guides
    s = report["separation_travel"]
    psi, phi = math.radians(353.0), math.radians(5.0)
    sep = exact_enu_to_geodetic(site.latitude_deg, site.longitude_deg, site.altitude_m,
                                s * math.cos(phi) * math.sin(psi), s * math.cos(phi) * math.cos(psi), s * math.sin(phi))
    assert metres_between(first_free, sep[0], sep[1]) < 0.1 and first_free.airspeed == pytest.approx(speed, rel=0.01)
    # after the fly-out's 8 s (the trolley settled long before): the loiter, level, until reset
    t.advance(10.0)
    loiter = rec.last
    assert loiter.phase == "loiter" and loiter.in_air and loiter.roll == pytest.approx(math.radians(30.0))
    # at the fly-out's final height: the offline flight (DOP853, model.flyout.fly_out) from the reported separation
    final = fly_out(t.twin.params, Separation(report["separation_time"], s, speed, report["pressure_at_separation"])).final
    assert loiter.rel_alt_m == pytest.approx(final.h, abs=0.01) and loiter.airspeed == pytest.approx(final.v, abs=1e-3)
    assert metres_between(loiter, site.latitude_deg, site.longitude_deg) < final.x + 2.0 * 60.0  # within x_end + 2 R
    t.wait_for_state("LAUNCHED")
    assert not rec.last.ready_to_arm
    assert t.reset().success
    t.advance(0.1)
    back = rec.last
    assert back.phase == "on_trolley" and not back.in_air and back.ready_to_arm
    assert metres_between(back, site.latitude_deg, site.longitude_deg) < 1e-3


def test_ready_to_arm_follows_the_arm_check(twin):
    t, rec = twin
    t.advance(0.1)
    assert rec.last.ready_to_arm
    # a speed margin the default launch (1.12) does not reach: the arm check refuses, and the pre-arm bit says so first
    t.set_params({"uav.min_speed_margin": 1.5})
    t.advance(0.1)
    assert not rec.last.ready_to_arm
    assert not t.arm().success
    t.set_params({"uav.min_speed_margin": 1.1})
    t.advance(0.1)
    assert rec.last.ready_to_arm and t.arm().success


def test_a_new_site_moves_the_aircraft_before_any_launch(twin):
    t, rec = twin
    t.set_params({"site.latitude_deg": 47.4, "site.longitude_deg": 8.5, "site.altitude_m": 430.0})
    t.advance(0.1)
    v = rec.last
    assert (v.lat_deg, v.lon_deg, v.alt_msl_m, v.home_lat_deg) == pytest.approx((47.4, 8.5, 430.0, 47.4), abs=1e-9)


def test_a_site_out_of_range_is_refused_at_set_naming_key_and_range(twin):
    t, rec = twin
    with pytest.raises(ParameterRefusedError) as err:
        t.set_params({"site.latitude_deg": 95.0})
    assert "site.latitude_deg" in str(err.value) and "[-90, 90]" in str(err.value), str(err.value)
    t.advance(0.1)
    assert rec.last.lat_deg == pytest.approx(t.twin.params.site.latitude_deg), "nothing applied"
