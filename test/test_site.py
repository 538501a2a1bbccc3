"""twin/site.py: the tangent-plane map against an exact ECEF transformation written here."""

from __future__ import annotations

import math

import pytest

from catapult_twin.model import CatapultParams
from catapult_twin.twin.site import Site, enu_to_geodetic, flight_to_enu, geodetic_to_enu, guides_to_enu

# WGS-84 (NIMA TR8350.2), written again here so the reference does not share the code's constants.
A = 6378137.0
E2 = (1.0 / 298.257223563) * (2.0 - 1.0 / 298.257223563)


def ecef(lat: float, lon: float, h: float) -> tuple[float, float, float]:
    """Geodetic (rad, rad, m) -> ECEF (m)."""
    n = A / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
    return (n + h) * math.cos(lat) * math.cos(lon), (n + h) * math.cos(lat) * math.sin(lon), (n * (1.0 - E2) + h) * math.sin(lat)


def geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """ECEF -> geodetic by Bowring-style fixed point on latitude (converges to rounding in a few steps)."""
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - E2))
    for _ in range(20):
        n = A / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1.0 - E2 * n / (n + h)))
    n = A / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
    return lat, lon, p / math.cos(lat) - n


def exact_enu_to_geodetic(lat0_deg: float, lon0_deg: float, h0: float, e: float, n: float, u: float) -> tuple[float, float, float]:
    """The ENU point rotated into ECEF and converted exactly (deg, deg, m)."""
    lat0, lon0 = math.radians(lat0_deg), math.radians(lon0_deg)
    x0, y0, z0 = ecef(lat0, lon0, h0)
    sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
    dx = -so * e - sl * co * n + cl * co * u
    dy = co * e - sl * so * n + cl * so * u
    dz = cl * n + sl * u
    lat, lon, h = geodetic(x0 + dx, y0 + dy, z0 + dz)
    return math.degrees(lat), math.degrees(lon), h


def error_m(site: Site, got: tuple[float, float, float], want: tuple[float, float, float]) -> float:
    """Distance between two geodetic points near the site, m."""
    m, n = site.meridian_radius, site.prime_vertical_radius
    dlat = math.radians(got[0] - want[0]) * m
    dlon = math.radians((got[1] - want[1] + 180.0) % 360.0 - 180.0) * n * math.cos(math.radians(site.latitude_deg))
    return math.sqrt(dlat**2 + dlon**2 + (got[2] - want[2]) ** 2)


SITES = [Site(-35.363261, 149.165230, 584.0), Site(0.0, 0.0, 0.0), Site(60.0, -179.999, 2000.0), Site(78.2, 15.6, 10.0)]


@pytest.mark.parametrize("site", SITES, ids=lambda s: f"{s.latitude_deg}")
def test_tangent_plane_error_within_2_km(site):
    """The documented figures: < 2 mm within 2 km (latitudes up to 80 deg), < 0.2 mm within 500 m."""
    for d, bound in ((500.0, 2e-4), (2000.0, 2e-3)):
        worst = worst_error(site, d)
        assert worst < bound, f"worst error {worst * 1e3:.3f} mm at {d:g} m, documented < {bound * 1e3:g} mm"


def worst_error(site: Site, d: float) -> float:
    """The largest error on a circle of radius d m (16 bearings) at 0, 100 and 300 m up, m."""
    worst = 0.0
    for k in range(16):
        a = 2.0 * math.pi * k / 16
        for u in (0.0, 100.0, 300.0):
            e, n = d * math.sin(a), d * math.cos(a)
            got = enu_to_geodetic(site, e, n, u)
            want = exact_enu_to_geodetic(site.latitude_deg, site.longitude_deg, site.altitude_m, e, n, u)
            worst = max(worst, error_m(site, got, want))
    return worst


def test_error_at_2_km_is_the_documented_figure_and_first_order_would_not_do():
    site = SITES[0]
    # the first-order tangent plane (lat += n/M, lon += e/(N cos lat), alt += u), written here
    m, n_r = site.meridian_radius + site.altitude_m, site.prime_vertical_radius + site.altitude_m
    e, n, u = 1414.2, 1414.2, 300.0
    first = (
        site.latitude_deg + math.degrees(n / m),
        site.longitude_deg + math.degrees(e / (n_r * math.cos(math.radians(site.latitude_deg)))),
        site.altitude_m + u,
    )
    want = exact_enu_to_geodetic(site.latitude_deg, site.longitude_deg, site.altitude_m, e, n, u)
    assert error_m(site, first, want) > 0.1  # why the second-order terms are there
    assert error_m(site, enu_to_geodetic(site, e, n, u), want) < 2e-3


@pytest.mark.parametrize("site", SITES, ids=lambda s: f"{s.latitude_deg}")
def test_round_trip_geodetic_to_enu(site):
    for e, n, u in ((0.0, 0.0, 0.0), (1500.0, -800.0, 120.0), (-2000.0, 30.0, -5.0)):
        got = geodetic_to_enu(site, *enu_to_geodetic(site, e, n, u))
        assert got == pytest.approx((e, n, u), abs=1e-6)


def test_site_origin_and_radii():
    site = SITES[0]
    assert enu_to_geodetic(site, 0.0, 0.0, 0.0) == pytest.approx((site.latitude_deg, site.longitude_deg, site.altitude_m), abs=1e-12)
    # radii at the equator and the pole, from a and b alone: M(0) = b^2/a, N(90) = a^2/b
    b = A * math.sqrt(1.0 - E2)
    assert Site(0.0, 0.0, 0.0).meridian_radius == pytest.approx(b * b / A, rel=1e-12)
    assert Site(90.0, 0.0, 0.0).prime_vertical_radius == pytest.approx(A * A / b, rel=1e-12)


def test_guides_and_flight_along_the_azimuth():
    # 10 m along guides at 30 deg elevation heading 090 (east): 8.66 m east, 5 m up
    assert guides_to_enu(10.0, math.radians(30.0), math.radians(90.0)) == pytest.approx((10 * math.sqrt(3) / 2, 0.0, 5.0), abs=1e-12)
    # heading 180 (south): north decreases
    assert guides_to_enu(4.0, 0.0, math.pi) == pytest.approx((0.0, -4.0, 0.0), abs=1e-12)
    # the flight starts where the release put the UAV; heading 353 deg: mostly north, a little west
    release = (1.0, 2.0, 3.0)
    e, n, u = flight_to_enu(release, 100.0, 20.0, math.radians(353.0))
    assert (e, n, u) == pytest.approx((1.0 - 100.0 * math.sin(math.radians(7.0)), 2.0 + 100.0 * math.cos(math.radians(7.0)), 23.0))


def test_site_from_params_defaults_to_sitl_cmac():
    site = Site.from_params(CatapultParams())
    # ArduPilot SITL's default home: CMAC=-35.363261,149.165230,584,353 (Tools/autotest/locations.txt)
    assert (site.latitude_deg, site.longitude_deg, site.altitude_m, site.azimuth_deg) == (-35.363261, 149.165230, 584.0, 353.0)


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("site.latitude_deg", 90.5, "[-90, 90]"),
        ("site.longitude_deg", -180.01, "[-180, 180]"),
        ("site.altitude_m", 9500.0, "[-500, 9000]"),
        ("launcher.azimuth_deg", 360.0, "[0, 360)"),
        ("launcher.azimuth_deg", -1.0, "[0, 360)"),
    ],
)
def test_site_out_of_range_is_a_clear_error_naming_key_and_range(key, value, fragment):
    from catapult_twin.model import config

    with pytest.raises(config.ConfigError) as err:
        config.build({key: value})
    text = str(err.value)
    assert key in text and fragment in text, text
