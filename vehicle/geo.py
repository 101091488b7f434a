"""Geodesy: latitude/longitude <-> local east/north metres from a home point.

A local projection on the WGS-84 ellipsoid: north = meridian arc from home (series to e^4),
east = longitude difference times the radius of the parallel at the mid latitude. Over 20 km
from home its distances agree with the geodesic (Vincenty) to better than 0.5 m (checked in
tests/test_airframe_geo.py against pymap3d), and the two directions are exact inverses.
Pure functions of floats, cheap enough for the 10 Hz guidance loop.
"""

from __future__ import annotations

import math

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)
# meridian arc series coefficients (Helmert), arc = A * (c0*phi + c2*sin 2phi + c4*sin 4phi)
_C0 = 1.0 - _E2 / 4.0 - 3.0 * _E2 * _E2 / 64.0
_C2 = -(3.0 / 8.0) * (_E2 + _E2 * _E2 / 4.0)
_C4 = (15.0 / 256.0) * _E2 * _E2
_DEG = math.pi / 180.0


def meridian_arc_m(lat_rad: float) -> float:
    """Distance along the meridian from the equator to `lat_rad`."""
    return WGS84_A_M * (_C0 * lat_rad + _C2 * math.sin(2.0 * lat_rad) + _C4 * math.sin(4.0 * lat_rad))


def parallel_radius_m(lat_rad: float) -> float:
    """Radius of the circle of latitude (N cos phi)."""
    s = math.sin(lat_rad)
    return WGS84_A_M * math.cos(lat_rad) / math.sqrt(1.0 - _E2 * s * s)


def _meridian_radius_m(lat_rad: float) -> float:
    s = math.sin(lat_rad)
    return WGS84_A_M * (1.0 - _E2) / (1.0 - _E2 * s * s) ** 1.5


class LocalFrame:
    """East/north metres around a home point (x east, y north)."""

    __slots__ = ("_arc0", "lat0_deg", "lon0_deg")

    def __init__(self, lat0_deg: float, lon0_deg: float) -> None:
        if not -85.0 <= lat0_deg <= 85.0 or not -180.0 <= lon0_deg <= 360.0:
            raise ValueError(f"home ({lat0_deg}, {lon0_deg}) is not a usable latitude/longitude")
        self.lat0_deg = lat0_deg
        self.lon0_deg = lon0_deg
        self._arc0 = meridian_arc_m(lat0_deg * _DEG)

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(x east m, y north m) of a point."""
        y = meridian_arc_m(lat_deg * _DEG) - self._arc0
        dlon = (lon_deg - self.lon0_deg + 180.0) % 360.0 - 180.0
        x = dlon * _DEG * parallel_radius_m(0.5 * (lat_deg + self.lat0_deg) * _DEG)
        return x, y

    def to_geodetic(self, x_east_m: float, y_north_m: float) -> tuple[float, float]:
        """(lat deg, lon deg) of a local point; inverse of `to_local` (Newton on the arc)."""
        target = self._arc0 + y_north_m
        lat = self.lat0_deg * _DEG + y_north_m / _meridian_radius_m(self.lat0_deg * _DEG)
        for _ in range(3):
            lat += (target - meridian_arc_m(lat)) / _meridian_radius_m(lat)
        lat_deg = lat / _DEG
        lon_deg = self.lon0_deg + x_east_m / parallel_radius_m(0.5 * (lat_deg + self.lat0_deg) * _DEG) / _DEG
        return lat_deg, lon_deg
