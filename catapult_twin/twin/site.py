"""The launcher's site on the Earth: a local east-north-up (ENU) frame at the guides' start.

WGS-84 ellipsoid. ``enu_to_geodetic`` is the tangent-plane approximation with the meridian
radius M and prime-vertical radius N evaluated at the site latitude, carried to second order
in distance / radius (the Earth's curvature under the plane, the latitude dependence of M and
of the meridians' convergence, and the point's height over the plane). Against an exact
ECEF transformation the error (horizontal and vertical together) is below 2 mm within 2 km of
the site and up to 300 m above it at latitudes up to 80 deg (1.0 mm at the default site), below
0.2 mm within 500 m, and 8.6 mm at 2 km at 85 deg (test/test_site.py measures it; the
first-order formula alone is 0.43 m off at 2 km, mostly the d^2 / 2R rise of the plane). The
fly-out and the loiter stay within about 1 km of the site, where GPS_RAW_INT's stated
accuracy (eph 1 m) is a thousand times coarser.

Travel along the guides (distance ``s`` from the start, elevation phi, azimuth psi as a
true heading) and the flight (``x`` downrange, ``h`` height, along the azimuth) map to ENU
here; the vehicle (``vehicle.py``) turns ENU into what a ground station reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model import CatapultParams

#: WGS-84 semi-major axis, m, and flattening (NIMA TR8350.2).
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
#: First eccentricity squared, e^2 = f (2 - f).
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


@dataclass(frozen=True)
class Site:
    """The site point (the guides' start): geodetic position and the guides' direction."""

    latitude_deg: float  #: WGS-84, deg
    longitude_deg: float  #: WGS-84, deg
    altitude_m: float  #: above mean sea level, m (used as the height of the ENU origin)
    azimuth_deg: float = 0.0  #: true heading of the guides, deg clockwise from north
    elevation_deg: float = 0.0  #: elevation of the guides, deg

    @classmethod
    def from_params(cls, params: CatapultParams) -> Site:
        """The site of a parameter set (``site.*``, ``launcher.azimuth_deg``, ``launcher.elevation_deg``)."""
        s = params.site
        return cls(s.latitude_deg, s.longitude_deg, s.altitude_m, params.launcher.azimuth_deg, params.launcher.elevation_deg)

    @property
    def meridian_radius(self) -> float:
        """M = a (1 - e^2) / (1 - e^2 sin^2 lat)^(3/2), m: north-south radius of curvature."""
        s = math.sin(math.radians(self.latitude_deg))
        return WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s * s) ** 1.5

    @property
    def prime_vertical_radius(self) -> float:
        """N = a / sqrt(1 - e^2 sin^2 lat), m: east-west radius of curvature."""
        s = math.sin(math.radians(self.latitude_deg))
        return WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)


def enu_to_geodetic(site: Site, east: float, north: float, up: float) -> tuple[float, float, float]:
    """(latitude deg, longitude deg, altitude m) of the point ``east``, ``north``, ``up`` (m) of the
    site's ENU frame (a tangent plane at the site point); error < 2 mm within 2 km (module docstring)."""
    lat0 = math.radians(site.latitude_deg)
    s, c = math.sin(lat0), math.cos(lat0)
    w = 1.0 - WGS84_E2 * s * s
    m = WGS84_A * (1.0 - WGS84_E2) / w**1.5 + site.altitude_m + up  # the point's height shrinks the angle
    n = WGS84_A / math.sqrt(w) + site.altitude_m + up
    t = s / c if c > 1e-12 else 0.0  # at a pole the longitude is undefined; keep it finite
    dlat = north / m
    # second order: the meridian radius grows with latitude, and due east on a tangent plane drifts away from the pole
    dlat += -1.5 * WGS84_E2 * s * c / w * dlat * dlat - east * east * t / (2.0 * m * n)
    dlon = (east / (n * c) + east * north * t / (m * n * c)) if c > 1e-12 else 0.0
    # the plane rises over the curved Earth: height above the ellipsoid grows with d^2 / 2R
    dh = up + 0.5 * (north * north / m + east * east / n)
    lon = math.degrees(math.radians(site.longitude_deg) + dlon)
    lon = (lon + 180.0) % 360.0 - 180.0
    return math.degrees(lat0 + dlat), lon, site.altitude_m + dh


def geodetic_to_enu(site: Site, latitude_deg: float, longitude_deg: float, altitude_m: float) -> tuple[float, float, float]:
    """The inverse of ``enu_to_geodetic``: (east, north, up) m; three fixed-point corrections of the
    first-order inverse (each shrinks the residual by ~d/R, so it is at rounding after them)."""
    m0, n0 = site.meridian_radius + site.altitude_m, site.prime_vertical_radius + site.altitude_m
    c = math.cos(math.radians(site.latitude_deg))
    dlon = (longitude_deg - site.longitude_deg + 180.0) % 360.0 - 180.0
    target = (math.radians(latitude_deg - site.latitude_deg) * m0, math.radians(dlon) * n0 * c, altitude_m - site.altitude_m)
    e, n, u = target[1], target[0], target[2]
    for _ in range(3):
        lat, lon, alt = enu_to_geodetic(site, e, n, u)
        got_lon = (lon - site.longitude_deg + 180.0) % 360.0 - 180.0
        n += target[0] - math.radians(lat - site.latitude_deg) * m0
        e += target[1] - math.radians(got_lon) * n0 * c
        u += target[2] - (alt - site.altitude_m)
    return e, n, u


def along_heading(distance: float, up: float, azimuth_rad: float) -> tuple[float, float, float]:
    """ENU (m) of a point ``distance`` m horizontally along true heading ``azimuth_rad``, ``up`` m high."""
    return distance * math.sin(azimuth_rad), distance * math.cos(azimuth_rad), up


def guides_to_enu(s: float, elevation_rad: float, azimuth_rad: float) -> tuple[float, float, float]:
    """ENU (m) of the point ``s`` m along the guides from their start (the site point)."""
    return along_heading(s * math.cos(elevation_rad), s * math.sin(elevation_rad), azimuth_rad)


def flight_to_enu(
    release_enu: tuple[float, float, float], x: float, h: float, azimuth_rad: float
) -> tuple[float, float, float]:
    """ENU (m) of the fly-out's point ``x`` m downrange, ``h`` m up from the UAV's position at
    release ``release_enu`` (the flight is in the vertical plane of the guides' azimuth)."""
    e, n, u = along_heading(x, h, azimuth_rad)
    return release_enu[0] + e, release_enu[1] + n, release_enu[2] + u
