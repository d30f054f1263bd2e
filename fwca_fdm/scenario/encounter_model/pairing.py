"""Placing a sampled intruder track against an ownship: the LL uncorrelated pairing at CPA.

A sampled track lives in its own frame (origin, heading north). The pairing moves it
by a rigid motion (a rotation about the vertical and a translation, which keep its
speed, turn rate and vertical rate) so that at ``t_cpa_s`` the intruder's heading is the
ownship's plus the approach angle, its horizontal position is the ownship's plus
``hmd_m`` along the normal of the relative velocity, and its altitude is the ownship's
plus ``vmd_m``. For straight tracks the closest approach is then exactly ``|hmd_m|`` at
``t_cpa_s``, as in ``campaign/encounters.py`` (same normal: ``(-v_rel_east, v_rel_north)``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlacedTracks:
    """Tracks moved into the encounter frame.

    Attributes
    ----------
    north_m, east_m, altitude_m : ndarray, m, shape (n, k)
    heading_rad : ndarray, rad, shape (n, k)
        Clockwise from north, unwrapped.
    rotation_rad : ndarray, rad, shape (n,)
        Rotation applied to each track (clockwise).
    """

    north_m: np.ndarray
    east_m: np.ndarray
    altitude_m: np.ndarray
    heading_rad: np.ndarray
    rotation_rad: np.ndarray


def place_at_cpa(t_s: np.ndarray, north_m: np.ndarray, east_m: np.ndarray, altitude_m: np.ndarray,
                 heading_rad: np.ndarray, speed_mps: np.ndarray, *, t_cpa_s, own_position_m, own_velocity_mps,
                 own_altitude_m, approach_angle_rad, hmd_m, vmd_m) -> PlacedTracks:
    """Move n sampled tracks so that each meets its ownship at CPA with the drawn geometry.

    Parameters
    ----------
    t_s : ndarray, s, shape (k,)
        Sample times of the tracks (``SampledTracks.t_s``).
    north_m, east_m, altitude_m, heading_rad, speed_mps : ndarray, shape (n, k)
        The tracks in their own frame (``SampledTracks`` fields).
    t_cpa_s : array_like, s, shape (n,)
        Time of the nominal closest approach; must be one of ``t_s``.
    own_position_m : array_like, m, shape (n, 2)
        Ownship ``[north, east]`` at ``t_cpa_s``.
    own_velocity_mps : array_like, m/s, shape (n, 2)
        Ownship ``[north, east]`` velocity at ``t_cpa_s``.
    own_altitude_m : array_like, m, shape (n,)
    approach_angle_rad : array_like, rad, shape (n,)
        Intruder heading minus ownship heading at ``t_cpa_s``.
    hmd_m : array_like, m, shape (n,)
        Signed horizontal miss distance along ``(-v_rel_east, v_rel_north) / |v_rel|``.
    vmd_m : array_like, m, shape (n,)
        Intruder altitude minus ownship altitude at ``t_cpa_s``.

    Returns
    -------
    placed : PlacedTracks

    Raises
    ------
    ValueError
        ``t_cpa_s`` not on the sample grid, or no relative motion at CPA.
    """
    t_s = np.asarray(t_s, dtype=float)
    n = north_m.shape[0]
    t_cpa = np.broadcast_to(np.asarray(t_cpa_s, dtype=float), (n,))
    k = np.searchsorted(t_s, t_cpa)
    k = np.clip(k, 0, t_s.size - 1)
    tol = 1e-9 * max(1.0, float(t_s[-1]))
    if np.any(np.abs(t_s[k] - t_cpa) > tol):
        raise ValueError("t_cpa_s must be one of the tracks' sample times")
    rows = np.arange(n)
    own_pos = np.broadcast_to(np.asarray(own_position_m, dtype=float), (n, 2))
    own_vel = np.broadcast_to(np.asarray(own_velocity_mps, dtype=float), (n, 2))
    own_psi = np.arctan2(own_vel[:, 1], own_vel[:, 0])
    psi_cpa = own_psi + np.broadcast_to(np.asarray(approach_angle_rad, dtype=float), (n,))
    theta = psi_cpa - heading_rad[rows, k]
    v_int = speed_mps[rows, k][:, None] * np.stack([np.cos(psi_cpa), np.sin(psi_cpa)], axis=1)
    v_rel = v_int - own_vel
    speed_rel = np.linalg.norm(v_rel, axis=1)
    if np.any(speed_rel <= 0.0):
        raise ValueError("no relative motion at CPA: the miss distance has no direction")
    normal = np.stack([-v_rel[:, 1], v_rel[:, 0]], axis=1) / speed_rel[:, None]
    target = own_pos + np.broadcast_to(np.asarray(hmd_m, dtype=float), (n,))[:, None] * normal
    dn = north_m - north_m[rows, k][:, None]
    de = east_m - east_m[rows, k][:, None]
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    north = target[:, :1] + c * dn - s * de
    east = target[:, 1:] + s * dn + c * de
    alt = altitude_m - altitude_m[rows, k][:, None] + (np.broadcast_to(np.asarray(own_altitude_m, dtype=float), (n,))
                                                       + np.broadcast_to(np.asarray(vmd_m, dtype=float), (n,)))[:, None]
    return PlacedTracks(north_m=north, east_m=east, altitude_m=alt, heading_rad=heading_rad + theta[:, None],
                        rotation_rad=theta)
