"""When a kinematic encounter can be retired: the rest of its flight can change no result.

The vectorised kinematic chunk (:mod:`fwca_fdm.sim.batch_kinematic`) stops flying an encounter
once this proof holds; it only adds flown time then. A property of the paper's law on
one-segment paths (the law is never consulted again), kept apart from the chunk's loop.
"""
from __future__ import annotations

import numpy as np

from fwca_fdm.sim.separation import norm2


def recovered(w: dict, pos, psi, max_dev, floor_m, l1_m: float, t_rem_s: float, iu, ju) -> np.ndarray:
    """Encounters whose results can no longer change: every UAV is recovering onto its
    (one-segment) path and every pair stays beyond ``floor_m`` for the rest of the flight.

    Near the path L1 guidance is the damped oscillator ``y'' + (2V/L1) y' + (2V^2/L1^2) y = 0``
    (zeta = 1/sqrt 2, omega_n = sqrt 2 V / L1) in the signed cross-track ``y``, with
    ``y' = V sin chi`` (``chi`` heading error), so ``|y(t)| <= A = sqrt(y^2 + (y + L1 sin chi)^2)``
    for all later t and ``|chi| <= sqrt 2 A / L1``. A UAV qualifies when ``|y| <= L1 / 10``,
    ``|chi| <= 0.1`` (linear regime) and ``1.5 A`` stays below the encounter's deviation so far;
    a pair when its foot points separate along the straight paths and their distance minus
    ``1.5 A`` of each UAV and the along-track lag ``V t_rem (1 - cos chi_max)`` stays above
    ``floor_m`` + 1 m (then the law is never consulted again and the minimum cannot drop).

    Parameters
    ----------
    w : dict
        Working set (``seg_start``, ``l1_dir``, ``speed``; shapes (W, n, ...)).
    pos : ndarray, m, shape (W, n, 2)
    psi : ndarray, rad, shape (W, n)
    max_dev : ndarray, m, shape (W,)
    floor_m : ndarray, m, shape (W, P)
    l1_m : float, m
    t_rem_s : float, s
    """
    d = w["l1_dir"]
    r = pos - w["seg_start"]
    along = r[..., 0] * d[..., 0] + r[..., 1] * d[..., 1]
    y = d[..., 0] * r[..., 1] - d[..., 1] * r[..., 0]
    chi = np.mod(psi - np.arctan2(d[..., 1], d[..., 0]) + np.pi, 2.0 * np.pi) - np.pi
    amp = 1.5 * np.sqrt(y * y + (y + l1_m * np.sin(chi)) ** 2)
    uav_ok = (along > 0.0) & (np.abs(y) <= 0.1 * l1_m) & (np.abs(chi) <= 0.1) & (amp + 1e-6 <= max_dev[:, None])
    lag = w["speed"] * t_rem_s * (1.0 - np.cos(np.minimum(np.pi / 2.0, np.sqrt(2.0) * amp / l1_m)))
    foot = w["seg_start"] + along[..., None] * d
    r0 = foot[:, iu] - foot[:, ju]
    v = w["speed"][..., None] * d
    v0 = v[:, iu] - v[:, ju]
    apart = (r0[..., 0] * v0[..., 0] + r0[..., 1] * v0[..., 1]) > 0.0
    margin = norm2(r0) - amp[:, iu] - amp[:, ju] - lag[:, iu] - lag[:, ju]
    pair_ok = apart & (margin >= floor_m + 1.0)
    return uav_ok.all(axis=1) & pair_ok.all(axis=1)
