"""WGS-84 geodesy: geodetic <-> ECEF <-> a local ENU tangent plane around the home point.

    >>> from sim.geodesy import Home, LocalTangentPlane
    >>> ltp = LocalTangentPlane(Home(47.397742, 8.545594, 488.0))
    >>> lat, lon, alt = ltp.geodetic_from_enu(100.0, 200.0, 10.0)
    >>> [round(v, 6) for v in ltp.enu_from_geodetic(lat, lon, alt)]
    [100.0, 200.0, 10.0]

The simulated world is the tangent plane at home: ENU (x east, y north, z up), origin at home, z = 0 the
plane through home. A world point maps to WGS-84 exactly through ECEF (the plane is not bent to follow the
Earth, so a point at z = 0 and 10 km from home lies 7.8 m above the ellipsoid, as it would in reality).

Altitude convention: ellipsoid heights are reported as AMSL. The home altitude is taken as AMSL and the geoid
undulation (tens of metres, but nearly constant over a flight area) is ignored, as ArduPilot's and PX4's
SITLs do. Latitudes and longitudes are in degrees, everything else in metres.

Sources: the WGS-84 defining constants of NIMA TR8350.2 (3rd ed., 2000); the geodetic -> ECEF formula,
the radii of curvature and the ECEF -> ENU rotation as in Hofmann-Wellenhof, Lichtenegger & Wasle, "GNSS"
(Springer 2008), chapters 5 and 10; the closed-form ECEF -> geodetic inverse of Heikkinen (1982) as given by
Zhu (1994), "Conversion of Earth-centered Earth-fixed coordinates to geodetic coordinates", IEEE Trans.
Aerospace and Electronic Systems 30(3), 957-961.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

# WGS-84 defining constants and derived values (NIMA TR8350.2, Table 3.1 and 3.3).
WGS84_A = 6378137.0                      # semi-major axis [m]
WGS84_F = 1.0 / 298.257223563            # flattening [-]
WGS84_B = WGS84_A * (1.0 - WGS84_F)      # semi-minor axis [m]
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)     # first eccentricity squared [-]
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared [-]


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """ECEF (x, y, z) [m] of a WGS-84 geodetic point (N the prime-vertical radius of curvature)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    slat, clat = math.sin(lat), math.cos(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * slat * slat)   # prime-vertical radius of curvature
    r = (n + alt_m) * clat
    return (r * math.cos(lon), r * math.sin(lon), (n * (1.0 - WGS84_E2) + alt_m) * slat)


if sys.version_info >= (3, 11):
    _cbrt = math.cbrt
else:
    def _cbrt(x: float) -> float:
        """The real cube root (math.cbrt is new in Python 3.11; the project supports 3.10)."""
        return math.copysign(abs(x) ** (1.0 / 3.0), x)


def ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """WGS-84 (lat_deg, lon_deg, alt_m) of an ECEF point [m]: Heikkinen's closed form (Zhu 1994).

    Exact to well under a millimetre for any point more than a few kilometres from the Earth's centre.
    """
    a2 = WGS84_A * WGS84_A
    b2 = WGS84_B * WGS84_B
    e2 = WGS84_E2
    p2 = x * x + y * y
    p = math.sqrt(p2)
    z2 = z * z
    f = 54.0 * b2 * z2
    g = p2 + (1.0 - e2) * z2 - e2 * (a2 - b2)
    c = e2 * e2 * f * p2 / (g * g * g)
    s = _cbrt(1.0 + c + math.sqrt(c * c + 2.0 * c))
    k = s + 1.0 + 1.0 / s
    pp = f / (3.0 * k * k * g * g)
    q = math.sqrt(1.0 + 2.0 * e2 * e2 * pp)
    r0_sq = 0.5 * a2 * (1.0 + 1.0 / q) - pp * (1.0 - e2) * z2 / (q * (1.0 + q)) - 0.5 * pp * p2
    r0 = -pp * e2 * p / (1.0 + q) + math.sqrt(max(r0_sq, 0.0))
    t = p - e2 * r0
    u = math.sqrt(t * t + z2)
    v = math.sqrt(t * t + (1.0 - e2) * z2)
    z0 = b2 * z / (WGS84_A * v)
    alt = u * (1.0 - b2 / (WGS84_A * v))
    lat = math.atan2(z + WGS84_EP2 * z0, p)
    lon = math.atan2(y, x)
    return (math.degrees(lat), math.degrees(lon), alt)


def _check_lat_lon(what: str, lat_deg: float, lon_deg: float) -> None:
    if not (math.isfinite(lat_deg) and -90.0 <= lat_deg <= 90.0):
        raise ValueError(f"{what} latitude must be within [-90, 90] deg, got {lat_deg}")
    if not (math.isfinite(lon_deg) and -180.0 <= lon_deg <= 180.0):
        raise ValueError(f"{what} longitude must be within [-180, 180] deg, got {lon_deg}")


@dataclass(frozen=True, slots=True)
class Home:
    """The home point: origin of the local ENU frame.

    Attributes:
        lat_deg: WGS-84 latitude [deg], within [-90, 90].
        lon_deg: WGS-84 longitude [deg], within [-180, 180].
        alt_m: altitude [m], taken as AMSL (= ellipsoid height; the geoid is ignored, see the module doc).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        _check_lat_lon("Home", self.lat_deg, self.lon_deg)
        if not math.isfinite(self.alt_m):
            raise ValueError(f"Home altitude alt_m must be finite, got {self.alt_m}")


class LocalTangentPlane:
    """The ENU tangent plane at ``home``: exact conversions to and from WGS-84 through ECEF.

    ENU from ECEF is the standard rotation by longitude and latitude; the inverse goes back through
    ECEF and Heikkinen/Zhu. Round trip better than 1 mm within 100 km of home.
    """

    __slots__ = ("_c", "_h0", "_o", "home")

    def __init__(self, home: Home) -> None:
        self.home = home
        lat, lon = math.radians(home.lat_deg), math.radians(home.lon_deg)
        self._c = (math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon))
        self._o = geodetic_to_ecef(home.lat_deg, home.lon_deg, home.alt_m)
        self._h0 = home.alt_m

    def enu_from_ecef(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """ENU (east, north, up) [m] relative to home of an ECEF point [m]."""
        slat, clat, slon, clon = self._c
        dx, dy, dz = x - self._o[0], y - self._o[1], z - self._o[2]
        t = clon * dx + slon * dy
        return (-slon * dx + clon * dy, -slat * t + clat * dz, clat * t + slat * dz)

    def ecef_from_enu(self, e: float, n: float, u: float) -> tuple[float, float, float]:
        """ECEF (x, y, z) [m] of a point given in ENU [m] relative to home (the transposed rotation)."""
        slat, clat, slon, clon = self._c
        t = -slat * n + clat * u
        return (self._o[0] - slon * e + clon * t,
                self._o[1] + clon * e + slon * t,
                self._o[2] + clat * n + slat * u)

    def enu_from_geodetic(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """ENU (east, north, up) [m] relative to home of a WGS-84 point (alt AMSL, see the module doc)."""
        return self.enu_from_ecef(*geodetic_to_ecef(lat_deg, lon_deg, alt_m))

    def geodetic_from_enu(self, e: float, n: float, u: float) -> tuple[float, float, float]:
        """WGS-84 (lat_deg, lon_deg, alt_m AMSL) of a point given in ENU [m] relative to home."""
        return ecef_to_geodetic(*self.ecef_from_enu(e, n, u))


def _north_east(lat1: float, lon1: float, lat2: float, lon2: float) -> tuple[float, float]:
    """(north, east) [m] of point 2 in the tangent plane of point 1 (both on the ellipsoid)."""
    _check_lat_lon("first point", lat1, lon1)
    _check_lat_lon("second point", lat2, lon2)
    e, n, _ = LocalTangentPlane(Home(lat1, lon1, 0.0)).enu_from_geodetic(lat2, lon2, 0.0)
    return (n, e)


def distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Horizontal distance [m] from point 1 to point 2 on the ellipsoid (for waypoint radii and mission legs).

    The horizontal part of point 2 in point 1's tangent plane, the same geometry the local ENU frame uses:
    within 5 mm of the WGS-84 geodesic for points up to 10 km apart and within 5 m (0.005%) at 100 km.
    """
    north, east = _north_east(lat1_deg, lon1_deg, lat2_deg, lon2_deg)
    return math.hypot(north, east)


def bearing_deg(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Compass bearing [deg, 0 = north, clockwise, in [0, 360)] from point 1 to point 2, as ``distance_m``."""
    north, east = _north_east(lat1_deg, lon1_deg, lat2_deg, lon2_deg)
    return math.degrees(math.atan2(east, north)) % 360.0
