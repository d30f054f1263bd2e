"""Units and the WGS84 local tangent plane (north/east/down) shared by all aircraft."""
from __future__ import annotations

import math

import numpy as np

FT_M = 0.3048
G_MPS2 = 9.80665

# WGS84
_WGS84_A_M = 6378137.0
_WGS84_F = 1.0 / 298.257223563
_WGS84_E2 = _WGS84_F * (2.0 - _WGS84_F)


class GeodeticFrame:
    """WGS84 local tangent plane (north/east/down) shared by all aircraft.

    Parameters
    ----------
    lat0_deg, lon0_deg : float, deg
        Geodetic origin.
    h0_m : float, m
        Origin height above the ellipsoid.
    """

    def __init__(self, lat0_deg: float = 47.0, lon0_deg: float = 8.0, h0_m: float = 0.0):
        self.lat0_deg = float(lat0_deg)
        self.lon0_deg = float(lon0_deg)
        self.h0_m = float(h0_m)
        lat0 = math.radians(self.lat0_deg)
        lon0 = math.radians(self.lon0_deg)
        self._slat, self._clat = math.sin(lat0), math.cos(lat0)
        self._slon, self._clon = math.sin(lon0), math.cos(lon0)
        self._x0, self._y0, self._z0 = (float(v) for v in self._ecef(lat0, lon0, self.h0_m))
        # Rows: north, east, down unit vectors in ECEF.
        self._r = np.array(
            [
                [-self._slat * self._clon, -self._slat * self._slon, self._clat],
                [-self._slon, self._clon, 0.0],
                [-self._clat * self._clon, -self._clat * self._slon, -self._slat],
            ]
        )

    @staticmethod
    def _ecef(lat, lon, h):
        slat = np.sin(lat)
        n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * slat * slat)
        clat = np.cos(lat)
        return ((n + h) * clat * np.cos(lon), (n + h) * clat * np.sin(lon), (n * (1.0 - _WGS84_E2) + h) * slat)

    def ned_to_geodetic(self, north_m, east_m, down_m):
        """Local NED -> geodetic.

        Parameters
        ----------
        north_m, east_m, down_m : float or array_like, m, shape (n,)

        Returns
        -------
        lat_deg, lon_deg : float or ndarray, deg
        h_m : float or ndarray, m
            Height above the WGS84 ellipsoid.
        """
        ned = np.array([np.asarray(north_m, float), np.asarray(east_m, float), np.asarray(down_m, float)])
        shape = ned.shape[1:]
        ned = ned.reshape(3, -1)
        xyz = self._r.T @ ned
        x = xyz[0] + self._x0
        y = xyz[1] + self._y0
        z = xyz[2] + self._z0
        lon = np.arctan2(y, x)
        p = np.hypot(x, y)
        lat = np.arctan2(z, p * (1.0 - _WGS84_E2))
        # Fixed-point iteration converges to < 1e-12 rad in a few rounds near the surface.
        for _ in range(6):
            slat = np.sin(lat)
            n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * slat * slat)
            h = p / np.cos(lat) - n
            lat = np.arctan2(z, p * (1.0 - _WGS84_E2 * n / (n + h)))
        slat = np.sin(lat)
        n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * slat * slat)
        h = p / np.cos(lat) - n
        out = (np.degrees(lat).reshape(shape), np.degrees(lon).reshape(shape), h.reshape(shape))
        if shape == ():
            return tuple(float(v) for v in out)
        return out

    def geodetic_to_ned(self, lat_rad, lon_rad, h_m):
        """Geodetic -> local NED (numpy-vectorised).

        Parameters
        ----------
        lat_rad, lon_rad : float or array_like, rad
        h_m : float or array_like, m
            Height above the WGS84 ellipsoid.

        Returns
        -------
        north_m, east_m, down_m : float or ndarray, m
        """
        x, y, z = self._ecef(np.asarray(lat_rad, float), np.asarray(lon_rad, float), np.asarray(h_m, float))
        d = np.array([x - self._x0, y - self._y0, z - self._z0])
        shape = d.shape[1:]
        ned = self._r @ d.reshape(3, -1)
        if shape == ():
            return float(ned[0, 0]), float(ned[1, 0]), float(ned[2, 0])
        return ned[0].reshape(shape), ned[1].reshape(shape), ned[2].reshape(shape)

    def _geodetic_to_ned_scalar(self, lat, lon, h):
        # math-only copy of geodetic_to_ned for the per-period state read (numpy
        # costs ~10x more on scalars).
        slat = math.sin(lat)
        clat = math.cos(lat)
        n = _WGS84_A_M / math.sqrt(1.0 - _WGS84_E2 * slat * slat)
        dx = (n + h) * clat * math.cos(lon) - self._x0
        dy = (n + h) * clat * math.sin(lon) - self._y0
        dz = (n * (1.0 - _WGS84_E2) + h) * slat - self._z0
        a, b = self._slat, self._clat
        c, s = self._clon, self._slon
        north = -a * c * dx - a * s * dy + b * dz
        east = -s * dx + c * dy
        down = -b * c * dx - b * s * dy - a * dz
        return north, east, down
