"""The boundary between BlueSky's world and the law's frame (pure numpy, no BlueSky import).

BlueSky keeps aircraft in latitude/longitude (deg), heading and track (deg,
clockwise from north), true airspeed (m/s) and ground-speed components
(m/s, north/east), and integrates positions on a flat earth of radius
:data:`EARTH_RADIUS_M` (``lat += dt v_north / R``, ``lon += dt v_east / (R cos lat)``).
The law wants ``[north, east]`` metres and radians (:mod:`fwca_fdm.law.interface`).
Everything that converts between the two lives here, so it happens once, at the
boundary, and is tested against BlueSky's own functions where they exist.

Scenario files give speeds as calibrated airspeed in knots and altitudes in
feet; :func:`tas_to_cas_mps` is BlueSky's ISA conversion (``bluesky.tools.aero``),
restated so that ``fwca export --bluesky`` works without BlueSky installed
(the tests check it equals BlueSky's where BlueSky is installed).
"""
from __future__ import annotations

import math

import numpy as np

#: BlueSky's flat-earth radius, m (``bluesky.tools.aero.Rearth``)
EARTH_RADIUS_M = 6371000.0
#: gravity BlueSky turns with, m/s^2 (``bluesky.tools.aero.g0``)
G0_MPS2 = 9.80665
#: BlueSky's knot and foot, m/s and m (``bluesky.tools.aero.kts`` / ``ft``; its knot is rounded)
KNOT_MPS = 0.514444
FOOT_M = 0.3048

# BlueSky's ISA troposphere (bluesky.tools.aero.vatmos), used only for the CAS of a CRE command
_R_AIR = 287.05287
_P0_PA, _RHO0_KGPM3, _T0_K = 101325.0, 1.225, 288.15
_T_STRAT_K = 216.65


def local_to_geodetic(pos_m, origin_deg) -> tuple:
    """North/east metres about ``origin_deg`` -> latitude, longitude (deg), BlueSky's flat earth.

    Parameters
    ----------
    pos_m : array_like, m, shape (..., 2)
        ``[north, east]``.
    origin_deg : (float, float), deg
        Latitude and longitude of the local origin.

    Returns
    -------
    lat_deg, lon_deg : ndarray, deg, shape (...)
    """
    p = np.asarray(pos_m, dtype=float)
    lat0, lon0 = origin_deg
    lat = lat0 + np.degrees(p[..., 0] / EARTH_RADIUS_M)
    lon = lon0 + np.degrees(p[..., 1] / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon


def geodetic_to_local(lat_deg, lon_deg, origin_deg) -> np.ndarray:
    """Inverse of :func:`local_to_geodetic`, m, shape (..., 2)."""
    lat0, lon0 = origin_deg
    north = np.radians(np.asarray(lat_deg, dtype=float) - lat0) * EARTH_RADIUS_M
    dlon = (np.asarray(lon_deg, dtype=float) - lon0 + 180.0) % 360.0 - 180.0
    east = np.radians(dlon) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return np.stack([north, east], axis=-1)


def law_inputs(lat_deg, lon_deg, gs_north_mps, gs_east_mps, hdg_deg) -> tuple:
    """The law's inputs from BlueSky's traffic arrays, one local frame per ownship.

    Each ownship i sits at the origin of its own north/east tangent plane;
    neighbour j is placed at the flat-earth offset BlueSky itself uses between
    two aircraft (latitude difference times R, longitude difference times
    R cos of the mean latitude). The law only uses differences of positions,
    so this is exact for it at any latitude and any spread of the traffic.

    Parameters
    ----------
    lat_deg, lon_deg : array_like, deg, shape (n,)
    gs_north_mps, gs_east_mps : array_like, m/s, shape (n,)
        Ground-velocity components.
    hdg_deg : array_like, deg, shape (n,)
        Heading, clockwise from north.

    Returns
    -------
    own_pos_m : ndarray, m, shape (n, 2)
        Zeros (each ownship at its own origin).
    own_vel_mps : ndarray, m/s, shape (n, 2)
    own_psi_rad : ndarray, rad, shape (n,)
    nb_pos_m : ndarray, m, shape (n, n, 2)
        ``[i, j]``: position of j in i's frame.
    nb_vel_mps : ndarray, m/s, shape (n, n, 2)
    """
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    n = lat.shape[-1]
    dlat = lat[None, :] - lat[:, None]
    dlon = np.mod(lon[None, :] - lon[:, None] + math.pi, 2.0 * math.pi) - math.pi
    coslat = np.cos(0.5 * (lat[None, :] + lat[:, None]))
    nb_pos = np.stack([EARTH_RADIUS_M * dlat, EARTH_RADIUS_M * coslat * dlon], axis=-1)
    vel = np.stack([np.asarray(gs_north_mps, dtype=float), np.asarray(gs_east_mps, dtype=float)], axis=-1)
    nb_vel = np.broadcast_to(vel[None, :, :], (n, n, 2)).copy()
    return np.zeros((n, 2)), vel, np.radians(np.asarray(hdg_deg, dtype=float)), nb_pos, nb_vel


def bank_for_rate_deg(omega_rps, speed_mps) -> np.ndarray:
    """Bank angle at which BlueSky turns at ``|omega|``: ``atan(|omega| V / g)``, deg.

    BlueSky turns at ``g tan(bank) / V`` (``Traffic.update_airspeed``), so the
    bound of eq. (2) is the bank of ``omega_max`` (49.3 deg at 0.6 rad/s and 19 m/s).
    """
    return np.degrees(np.arctan(np.abs(np.asarray(omega_rps, dtype=float)) * np.asarray(speed_mps, dtype=float)
                                / G0_MPS2))


def tas_to_cas_mps(tas_mps: float, altitude_m: float) -> float:
    """Calibrated airspeed of ``tas_mps`` at ``altitude_m`` in BlueSky's ISA, m/s."""
    t = max(_T0_K - 0.0065 * altitude_m, _T_STRAT_K)
    rho = _RHO0_KGPM3 * (t / _T0_K) ** 4.256848030018761 * math.exp(-max(0.0, altitude_m - 11000.0) / 6341.552161)
    p = rho * _R_AIR * t
    qdyn = p * ((1.0 + rho * tas_mps * tas_mps / (7.0 * p)) ** 3.5 - 1.0)
    return math.sqrt(7.0 * _P0_PA / _RHO0_KGPM3 * ((qdyn / _P0_PA + 1.0) ** (2.0 / 7.0) - 1.0))
