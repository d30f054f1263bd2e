"""Safe-mode path following: L1 nonlinear guidance on waypoint polylines.

Park, Deyst & How (2004) L1 guidance: aim at a reference point a distance L1
ahead along the path and command lateral acceleration ``2 V^2 sin(eta) / L1``,
i.e. heading rate ``2 V sin(eta) / L1``. It is the standard fixed-wing path
follower (PX4 and ArduPlane fly it), needs no model beyond eq. (1), and works
within a heading-rate bound, which suits a heading-rate law on top.

Paths are padded to a common length so every UAV is handled in one array
operation; the last segment is extended beyond the final waypoint.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fwca_fdm.sim.separation import norm2


@dataclass(frozen=True)
class PathSet:
    """Reference polylines of n UAVs.

    Attributes
    ----------
    points_m : ndarray, m, shape (n, k, 2)
        Waypoints ``[north, east]``, padded by repeating the last one.
    n_points : ndarray of int, shape (n,)
        Real number of waypoints of each path (>= 2).
    """

    points_m: np.ndarray
    n_points: np.ndarray

    @classmethod
    def from_lists(cls, paths: list) -> "PathSet":
        """Build from a list of ``(k_i, 2)`` waypoint lists."""
        k = max(len(p) for p in paths)
        pts = np.zeros((len(paths), k, 2))
        for i, p in enumerate(paths):
            arr = np.asarray(p, dtype=float)
            pts[i, : len(arr)] = arr
            pts[i, len(arr):] = arr[-1]
        return cls(pts, np.array([len(p) for p in paths]))

    @property
    def n_segments(self) -> np.ndarray:
        """Segments per path, shape (n,)."""
        return self.n_points - 1

    def segments(self):
        """Segment starts, unit directions and lengths (computed once per path set).

        Returns
        -------
        start : ndarray, m, shape (n, k-1, 2)
        direction : ndarray, shape (n, k-1, 2)
        length : ndarray, m, shape (n, k-1)
        """
        return self._segments

    @cached_property
    def _segments(self):
        start = self.points_m[:, :-1]
        delta = self.points_m[:, 1:] - start
        length = np.linalg.norm(delta, axis=-1)
        direction = delta / np.where(length > 0, length, 1.0)[..., None]
        # Padding segments have zero length; give them the last real direction
        # so extrapolation past the final waypoint is well defined.
        last = np.take_along_axis(direction, (self.n_segments - 1)[:, None, None], axis=1)
        idx = np.arange(direction.shape[1])[None, :]
        direction = np.where((idx >= self.n_segments[:, None])[..., None], last, direction)
        return start, direction, length


    @cached_property
    def feet(self) -> tuple:
        """What :func:`cross_track_m` needs of every path (computed once per path set).

        Returns
        -------
        start, delta : ndarray, m, shape (n, k-1, 2)
            Segment starts and (unnormalised) segment vectors.
        len2 : ndarray, m^2, shape (n, k-1)
            Squared segment lengths (at least 1e-12).
        upper : ndarray, shape (n, k-1)
            Cap of the foot parameter: 1, and ``inf`` on each path's last real segment (extended).
        real : ndarray of bool, shape (n, k-1)
            Real segments (not padding).
        """
        start = self.points_m[:, :-1]
        delta = self.points_m[:, 1:] - start
        len2 = np.maximum(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1], 1e-12)
        idx = np.arange(delta.shape[1])[None, :]
        last = self.n_segments[:, None] - 1
        upper = np.where(idx == last, np.inf, 1.0)
        return start, delta, len2, upper, idx <= last

    def cross_track_m(self, pos_m: np.ndarray) -> np.ndarray:
        """Distance of positions of shape (S, n, 2) to each UAV's path, m, shape (S, n)."""
        return cross_track_m(pos_m, *self.feet)

    @cached_property
    def cumulative_m(self) -> np.ndarray:
        """Path length at each waypoint, m, shape (n, k) (computed once per path set)."""
        length = self._segments[2]
        return np.concatenate([np.zeros((length.shape[0], 1)), np.cumsum(length, axis=1)], axis=1)


def _project(pos, start, direction, length, seg):
    """Along-track position of ``pos`` on segment ``seg``, and that segment's data."""
    rows = np.arange(pos.shape[0])
    s0, d, ln = start[rows, seg], direction[rows, seg], length[rows, seg]
    along = np.einsum("nk,nk->n", pos - s0, d)
    return along, s0, d, ln


def advance_segments(pos_m, seg_idx, paths: PathSet) -> np.ndarray:
    """Move each UAV's active segment forward past the waypoints it has passed.

    Parameters
    ----------
    pos_m : ndarray, m, shape (n, 2)
    seg_idx : ndarray of int, shape (n,)

    Returns
    -------
    seg_idx : ndarray of int, shape (n,)
    """
    start, direction, length = paths.segments()
    seg = np.array(seg_idx, dtype=int)
    last = paths.n_segments - 1
    for _ in range(start.shape[1]):
        along, _, _, ln = _project(pos_m, start, direction, length, seg)
        step = (along >= ln) & (seg < last)
        if not step.any():
            break
        seg = seg + step
    return seg


def l1_command(pos_m, vel_mps, seg_idx, paths: PathSet, l1_m: float, omega_max_rps: float):
    """Heading-rate command of L1 guidance toward each UAV's path.

    Parameters
    ----------
    pos_m, vel_mps : ndarray, m and m/s, shape (n, 2)
    seg_idx : ndarray of int, shape (n,)
        Active segments (from :func:`advance_segments`).
    paths : PathSet
    l1_m : float, m
        Look-ahead distance along the path.
    omega_max_rps : float, rad/s
        Saturation (2).

    Returns
    -------
    omega_rps : ndarray, rad/s, shape (n,)
    """
    start, direction, length = paths.segments()
    n, nseg = length.shape
    along, _, _, _ = _project(pos_m, start, direction, length, seg_idx)
    cum = paths.cumulative_m
    rows = np.arange(n)
    s_target = cum[rows, seg_idx] + np.maximum(along, 0.0) + l1_m
    # Segment holding the target, limited to the real segments (last one extends).
    tseg = np.minimum((s_target[:, None] >= cum[:, 1:]).sum(axis=1), paths.n_segments - 1)
    target = start[rows, tseg] + direction[rows, tseg] * (s_target - cum[rows, tseg])[:, None]
    return l1_heading_rate(pos_m, vel_mps, target, omega_max_rps)


def l1_command_line(pos_m, vel_mps, start_m, direction, l1_m: float, omega_max_rps: float):
    """:func:`l1_command` for one-segment paths (the segment extended both ways), without the
    segment bookkeeping: the same operations, so the same command to the bit.

    Parameters
    ----------
    pos_m, vel_mps : ndarray, m and m/s, shape (n, 2)
    start_m, direction : ndarray, m and unit, shape (n, 2)
        Start and unit direction of each UAV's (only) segment.
    l1_m : float, m
    omega_max_rps : float, rad/s
    """
    along = np.einsum("nk,nk->n", pos_m - start_m, direction)
    s_target = np.maximum(along, 0.0) + l1_m
    return l1_heading_rate(pos_m, vel_mps, start_m + direction * s_target[:, None], omega_max_rps)


def l1_heading_rate(pos_m, vel_mps, target_m, omega_max_rps: float):
    """The L1 law: heading rate ``2 V sin(eta) / |L1|`` toward the reference point, saturated.

    Beyond 90 degrees off the line of sight the command is the saturated turn toward it.

    Parameters
    ----------
    pos_m, vel_mps, target_m : ndarray, m, m/s and m, shape (n, 2)
    omega_max_rps : float, rad/s

    Returns
    -------
    omega_rps : ndarray, rad/s, shape (n,)
    """
    los = target_m - pos_m
    speed = np.linalg.norm(vel_mps, axis=-1)
    cross = vel_mps[:, 0] * los[:, 1] - vel_mps[:, 1] * los[:, 0]
    eta = np.arctan2(cross, np.einsum("nk,nk->n", vel_mps, los))
    dist = np.maximum(np.linalg.norm(los, axis=-1), 1e-6)
    omega = np.where(np.abs(eta) < np.pi / 2.0, 2.0 * speed * np.sin(eta) / dist,
                     np.sign(eta) * omega_max_rps)
    return np.clip(omega, -omega_max_rps, omega_max_rps)


def _foot(pos_m, start, delta, len2, upper):
    """Foot parameter on each segment and the distance to it, shapes (S, N, k-1).

    ``upper=None``: every segment is a path's last (one-segment paths), extended.
    """
    rel = pos_m[:, :, None, :] - start[None]
    t = (rel[..., 0] * delta[..., 0] + rel[..., 1] * delta[..., 1]) / len2
    t = np.maximum(t, 0.0) if upper is None else np.clip(t, 0.0, upper)
    return t, norm2(rel - t[..., None] * delta)


def cross_track_m(pos_m, start, delta, len2, upper, real) -> np.ndarray:
    """The one cross-track distance: positions to polylines (the last segment extended), m.

    Every path (the reference metrics, the streaming deviation, the kinematic chunk) measures
    deviation here.

    Parameters
    ----------
    pos_m : ndarray, m, shape (S, N, 2)
    start, delta, len2, upper, real : ndarray, shape (N, k-1, ...)
        As :attr:`PathSet.feet` (or rows of it).

    Returns
    -------
    dist_m : ndarray, m, shape (S, N)
    """
    if start.shape[-2] == 1:  # one-segment paths: the ray, no padding (the kinematic chunk's hot case)
        return _foot(pos_m, start, delta, len2, None)[1][..., 0]
    return np.where(real, _foot(pos_m, start, delta, len2, upper)[1], np.inf).min(axis=-1)


def cross_track_distance(pos_m: np.ndarray, waypoints_m: np.ndarray) -> np.ndarray:
    """Distance from positions to one reference path, m, shape (m,) (:func:`cross_track_m`).

    Parameters
    ----------
    pos_m : ndarray, m, shape (m, 2)
    waypoints_m : ndarray, m, shape (k, 2)
    """
    return PathSet.from_lists([waypoints_m]).cross_track_m(np.asarray(pos_m, dtype=float)[:, None])[:, 0]


def path_progress(pos_m: np.ndarray, waypoints_m: np.ndarray) -> np.ndarray:
    """Arc length along the reference path of the nearest foot point, m, shape (m,)."""
    paths = PathSet.from_lists([waypoints_m])
    start, delta, len2, upper, _ = paths.feet
    t, dist = _foot(np.asarray(pos_m, dtype=float)[:, None], start, delta, len2, upper)
    t, dist = t[:, 0], dist[:, 0]
    seg_len = norm2(delta[0])
    best = dist.argmin(axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    rows = np.arange(len(pos_m))
    return cum[best] + t[rows, best] * seg_len[best]
