"""Separation between log samples: the one closed-form refinement every path uses."""
from __future__ import annotations

import numpy as np


def norm2(v: np.ndarray) -> np.ndarray:
    """``|v|`` over a last axis of length 2 (the sum of squares of ``np.linalg.norm``, faster)."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def refine_minima(rel_prev, has_prev, rel_at, rel_next, has_next, t_prev, t_at, t_next):
    """Exact minimum of ``|rel|`` around sampled minima, interpolating linearly between samples.

    Between log samples (10 ms apart) relative motion is a straight line to O(dt^2), so the
    closest approach on the two intervals either side of the sampled minimum is found in
    closed form; a crossing with zero miss is then not reported as ``v_rel dt / 2``.

    Parameters
    ----------
    rel_prev, rel_at, rel_next : ndarray, m, shape (M, 2)
        Relative position at the sample before the minimum, at it and after it.
    has_prev, has_next : ndarray of bool, shape (M,)
        Whether that neighbouring sample exists (the log's first or last sample has none).
    t_prev, t_at, t_next : ndarray, s, shape (M,)

    Returns
    -------
    distance_m : ndarray, m, shape (M,)
    time_s : ndarray, s, shape (M,)
    """
    best_d = norm2(rel_at)
    best_t = np.array(t_at, dtype=float, copy=True)
    for p0, p1, ok, ta, tb in ((rel_prev, rel_at, has_prev, t_prev, t_at),
                               (rel_at, rel_next, has_next, t_at, t_next)):
        d = p1 - p0
        dd = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(dd == 0.0, 0.0, np.minimum(1.0, np.maximum(
                0.0, -(p0[..., 0] * d[..., 0] + p0[..., 1] * d[..., 1]) / dd)))
            dist = norm2(p0 + s[..., None] * d)
            better = ok & (dist < best_d)
            best_d = np.where(better, dist, best_d)
            best_t = np.where(better, ta + s * (tb - ta), best_t)
    return best_d, best_t


def refine_minimum(t_s, rel_m, k: int):
    """:func:`refine_minima` of one series around its sample ``k``.

    Parameters
    ----------
    t_s : ndarray, s, shape (M,)
    rel_m : ndarray, m, shape (M, 2)
    k : int

    Returns
    -------
    distance_m : float
    time_s : float
    """
    t_s, rel_m = np.asarray(t_s, dtype=float), np.asarray(rel_m, dtype=float)
    m = len(t_s)
    kp, kn = max(k - 1, 0), min(k + 1, m - 1)
    d, t = refine_minima(rel_m[kp][None], np.array([k >= 1]), rel_m[k][None], rel_m[kn][None],
                         np.array([k + 1 < m]), t_s[kp:kp + 1], t_s[k:k + 1], t_s[kn:kn + 1])
    return float(d[0]), float(t[0])
