"""twin/vehicle.py in-process: on the trolley, released (fly-out off), climb-out, loiter, reset.

Positions are judged with the exact ECEF reference of test_site.py; the climb-out runs a
stand-in stepper with a known straight path, so what is tested is the vehicle's mapping,
stepping and loiter, not the fly-out physics (test_flyout.py's).
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace
from typing import Any

import pytest
from test_site import exact_enu_to_geodetic

from catapult_twin.model import CatapultParams, Separation
from catapult_twin.twin import vehicle as vehicle_mod
from catapult_twin.twin.vehicle import LOITER_BANK_DEG, Vehicle

G = 9.80665  # standard gravity, m/s^2
DT = 0.001


def params(elevation_deg: float = 20.0, azimuth_deg: float = 90.0, duration: float = 0.0) -> CatapultParams:
    base = CatapultParams()
    base = replace(base, launcher=replace(base.launcher, elevation_deg=elevation_deg, azimuth_deg=azimuth_deg))
    return replace(base, flyout=replace(base.flyout, duration=duration))


def sample(s: float, v: float, attached: bool = True) -> Any:
    return SimpleNamespace(attached=attached, d=SimpleNamespace(s=s, v=v))


class StraightLine:
    """A stand-in fly-out: a straight climb at speed V and path angle GAMMA from the separation point."""

    V, GAMMA = 20.0, math.radians(10.0)

    def __init__(self, p: CatapultParams, sep: Separation, dt: float):
        self.dt, self.n = dt, 0
        self.x0, self.h0 = sep.s * math.cos(p.elevation), sep.s * math.sin(p.elevation)
        self.state = self._at(0)

    def _at(self, n: int) -> Any:
        t = n * self.dt
        return SimpleNamespace(
            t=t, x=self.x0 + self.V * math.cos(self.GAMMA) * t, h=self.h0 + self.V * math.sin(self.GAMMA) * t,
            v=self.V, gamma=self.GAMMA, stalled=False, on_ground=False,
        )

    def step(self) -> Any:
        self.n += 1
        self.state = self._at(self.n)
        return self.state


def exact_position(p: CatapultParams, e: float, n: float, u: float) -> tuple[float, float, float]:
    return exact_enu_to_geodetic(p.site.latitude_deg, p.site.longitude_deg, p.site.altitude_m, e, n, u)


def assert_at(state, want: tuple[float, float, float], tol_m: float = 0.01) -> None:
    m_per_deg = 111_000.0
    assert abs(state.lat_deg - want[0]) * m_per_deg < tol_m
    assert abs(state.lon_deg - want[1]) * m_per_deg * math.cos(math.radians(want[0])) < tol_m
    assert state.alt_msl_m == pytest.approx(want[2], abs=tol_m)


def test_on_the_trolley_position_velocity_attitude_follow_the_guides():
    p = params(elevation_deg=20.0, azimuth_deg=90.0)
    veh = Vehicle(p, DT)
    at_rest = veh.state(0, ready_to_arm=True)
    assert_at(at_rest, (p.site.latitude_deg, p.site.longitude_deg, p.site.altitude_m))
    assert at_rest.ready_to_arm and not at_rest.in_air and at_rest.phase == "on_trolley"
    assert (at_rest.home_lat_deg, at_rest.home_lon_deg, at_rest.home_alt_msl_m) == (p.site.latitude_deg, p.site.longitude_deg, p.site.altitude_m)
    veh.on_sample(sample(3.0, 10.0))
    st = veh.state(10**8)
    phi = math.radians(20.0)
    # 3 m along guides heading due east at 20 deg: east 3 cos 20, up 3 sin 20
    assert_at(st, exact_position(p, 3.0 * math.cos(phi), 0.0, 3.0 * math.sin(phi)))
    assert st.rel_alt_m == pytest.approx(3.0 * math.sin(phi), abs=1e-3)
    assert (st.vn, st.ve, st.vd) == pytest.approx((0.0, 10.0 * math.cos(phi), -10.0 * math.sin(phi)), abs=1e-9)
    assert (st.roll, st.pitch, st.yaw) == pytest.approx((0.0, phi, math.pi / 2))
    assert st.heading_deg == pytest.approx(90.0) and st.airspeed == 10.0 and st.climb_rate == pytest.approx(10.0 * math.sin(phi))
    assert not st.in_air
    # the trolley alone after separation (not attached) does not move the UAV
    veh.on_sample(sample(3.5, 9.0, attached=False))
    assert veh.state(10**8).ve == pytest.approx(10.0 * math.cos(phi))


def test_fly_out_off_stays_at_the_separation_point_with_the_launch_speed():
    p = params(elevation_deg=10.0, azimuth_deg=353.0, duration=0.0)
    veh = Vehicle(p, DT)
    veh.on_separation(Separation(t=0.44, s=4.5, v=17.5, p=4e5), 440_000_000)
    psi, phi = math.radians(353.0), math.radians(10.0)
    want = exact_position(p, 4.5 * math.cos(phi) * math.sin(psi), 4.5 * math.cos(phi) * math.cos(psi), 4.5 * math.sin(phi))
    for later_ns in (440_000_000, 5_000_000_000, 60_000_000_000):
        st = veh.state(later_ns)
        assert_at(st, want)
        assert st.in_air and st.phase == "released" and st.airspeed == 17.5
        assert st.groundspeed == pytest.approx(17.5 * math.cos(phi)) and st.heading_deg == pytest.approx(353.0)


def test_climb_out_follows_the_stepper_then_loiters_level_on_a_continuous_circle():
    duration = 2.0
    p = params(elevation_deg=0.0, azimuth_deg=30.0, duration=duration)
    veh = Vehicle(p, DT, stepper=StraightLine)
    sep_ns = 400_000_000
    veh.on_separation(Separation(t=0.4, s=4.5, v=17.5, p=4e5), sep_ns)
    psi, gam, v = math.radians(30.0), StraightLine.GAMMA, StraightLine.V
    # 0.7505 s after the separation: 750 whole steps done
    st = veh.state(sep_ns + 750_500_000)
    t = 0.750
    x, h = 4.5 + v * math.cos(gam) * t, v * math.sin(gam) * t
    assert_at(st, exact_position(p, x * math.sin(psi), x * math.cos(psi), h))
    assert st.phase == "climb_out" and st.in_air and st.pitch == pytest.approx(gam) and st.climb_rate == pytest.approx(v * math.sin(gam))
    assert (st.vn, st.ve) == pytest.approx((v * math.cos(gam) * math.cos(psi), v * math.cos(gam) * math.sin(psi)))
    # the end of the climb-out, then the loiter
    x_end, h_end = 4.5 + v * math.cos(gam) * duration, v * math.sin(gam) * duration
    end_ns = sep_ns + int(duration * 1e9)
    first = veh.state(end_ns)
    assert first.phase == "loiter"
    assert_at(first, exact_position(p, x_end * math.sin(psi), x_end * math.cos(psi), h_end))  # continuous position
    assert first.heading_deg == pytest.approx(30.0) and first.roll == pytest.approx(math.radians(LOITER_BANK_DEG))
    radius = v * v / (G * math.tan(math.radians(LOITER_BANK_DEG)))  # coordinated turn
    # the centre: R to the right (clockwise turn) of the track's end
    ce, cn = x_end * math.sin(psi) + radius * math.cos(psi), x_end * math.cos(psi) - radius * math.sin(psi)
    period = 2.0 * math.pi * radius / v
    for frac in (0.25, 0.5, 0.8):
        st = veh.state(end_ns + int(frac * period * 1e9))
        heading = psi + 2.0 * math.pi * frac  # clockwise: the heading grows
        e, n = ce - radius * math.cos(heading), cn + radius * math.sin(heading)
        assert_at(st, exact_position(p, e, n, h_end))
        # level in the site's tangent plane: the ellipsoid falls away by d^2 / 2R (1.4 mm at 130 m)
        assert st.rel_alt_m == pytest.approx(h_end, abs=0.01) and st.climb_rate == 0.0
        assert st.heading_deg == pytest.approx(math.degrees(heading) % 360.0)
        assert math.hypot(st.vn, st.ve) == pytest.approx(v)
    # a whole period brings it back to where the loiter began
    assert_at(veh.state(end_ns + int(period * 1e9)), exact_position(p, x_end * math.sin(psi), x_end * math.cos(psi), h_end))


def test_steps_once_per_physics_step_however_it_is_asked():
    p = params(elevation_deg=0.0, azimuth_deg=0.0, duration=1.0)
    calls = []

    class Counting(StraightLine):
        def step(self):
            calls.append(1)
            return super().step()

    veh = Vehicle(p, DT, stepper=Counting)
    veh.on_separation(Separation(t=0.0, s=0.0, v=17.5, p=4e5), 0)
    for k in range(1, 301):
        veh.state(k * 1_000_000)  # once per step
    assert len(calls) == 300
    veh.state(900_000_000)  # a jump: the missing steps at once
    assert len(calls) == 900
    veh.state(50_000_000_000)  # long after: no more than the duration's steps
    assert len(calls) == 1000 and veh.phase == "loiter"


def test_reset_puts_the_uav_back_on_the_trolley():
    p = params(duration=1.0)
    veh = Vehicle(p, DT, stepper=StraightLine)
    veh.on_separation(Separation(t=0.4, s=4.5, v=17.5, p=4e5), 0)
    assert veh.state(3_000_000_000).phase == "loiter"
    veh.reset()
    st = veh.state(4_000_000_000)
    assert st.phase == "on_trolley" and not st.in_air and st.airspeed == 0.0
    assert_at(st, (p.site.latitude_deg, p.site.longitude_deg, p.site.altitude_m))


def test_duration_read_from_the_parameters():
    assert vehicle_mod.flyout_duration(CatapultParams()) == 0.0  # off by default
    assert vehicle_mod.flyout_duration(params(duration=3.5)) == 3.5


def test_with_the_model_stepper_the_vehicle_flies_its_states():
    """The vehicle steps model.flyout.FlyoutStepper once per physics step: its height and track
    are the stepper's own, run beside it here, mapped along the azimuth."""
    from catapult_twin.model.flyout import FlyoutStepper

    p = params(elevation_deg=10.0, azimuth_deg=0.0, duration=3.0)
    sep = Separation(t=0.4, s=4.5, v=25.0, p=4e5)
    veh = Vehicle(p, DT)
    veh.on_separation(sep, 0)
    st = veh.state(0)
    phi = math.radians(10.0)
    assert_at(st, exact_position(p, 0.0, 4.5 * math.cos(phi), 4.5 * math.sin(phi)))
    assert st.airspeed == pytest.approx(25.0) and st.pitch == pytest.approx(phi)
    beside = FlyoutStepper(p, sep, DT)
    for _ in range(1500):
        f = beside.step()
    st = veh.state(1_500_000_000)
    assert st.phase == "climb_out" and st.in_air
    assert_at(st, exact_position(p, 0.0, f.x, f.h))
    assert st.airspeed == pytest.approx(f.v) and st.pitch == pytest.approx(f.gamma)
    assert veh.state(5_000_000_000).phase == "loiter"


def test_a_launch_too_slow_ends_on_the_ground_not_in_a_loiter():
    p = params(elevation_deg=0.0, azimuth_deg=0.0, duration=20.0)
    veh = Vehicle(p, DT)
    veh.on_separation(Separation(t=0.4, s=4.5, v=6.0, p=4e5), 0)  # far below the lift-off speed
    st = veh.state(20_000_000_000)
    assert st.phase == "on_ground" and not st.in_air and st.airspeed == 0.0
    # on the ground: release_height below the release point (the site)
    assert st.rel_alt_m == pytest.approx(-p.flyout.release_height, abs=0.01)


def test_at_rest_a_new_site_moves_the_aircraft_at_once():
    p = params()
    veh = Vehicle(p, DT)
    first = veh.state(0, ready_to_arm=True)
    assert veh.state(10**9, ready_to_arm=True) == first
    assert veh.state(10**9, ready_to_arm=False).ready_to_arm is False  # the core's verdict is not cached
    moved = replace(p, site=replace(p.site, latitude_deg=51.5, longitude_deg=-0.1, altitude_m=20.0))
    veh.set_params(moved)
    st = veh.state(2 * 10**9)
    assert (st.lat_deg, st.lon_deg, st.alt_msl_m) == pytest.approx((51.5, -0.1, 20.0), abs=1e-9)
    assert (st.home_lat_deg, st.home_lon_deg, st.home_alt_msl_m) == (51.5, -0.1, 20.0)
