"""Danger-mode stretches of a run: how far each UAV flew while manoeuvring (assumption 3 of the paper)."""
from __future__ import annotations

import numpy as np


def danger_stretches(res) -> dict:
    """Contiguous danger-mode stretches of each UAV.

    Parameters
    ----------
    res : RunResult

    Returns
    -------
    stretches : dict of str -> list of dict
        Per UAV id: ``{"t_start_s", "duration_s", "distance_m"}`` (distance
        flown over ground during the stretch, m).
    """
    period = res.params.control_period_s
    out = {}
    for i, uid in enumerate(res.ids):
        d = res.danger[:, i] if len(res.t_ctrl_s) else np.zeros(0, dtype=bool)
        starts = np.flatnonzero(d & ~np.concatenate([[False], d[:-1]]))
        ends = np.flatnonzero(d & ~np.concatenate([d[1:], [False]]))
        steps = np.linalg.norm(np.diff(res.pos_m[:, i], axis=0), axis=-1)
        cum = np.concatenate([[0.0], np.cumsum(steps)])
        lst = []
        for a, b in zip(starts, ends):
            t0, t1 = float(res.t_ctrl_s[a]), float(res.t_ctrl_s[b] + period)
            dist = float(np.interp(t1, res.t_s, cum) - np.interp(t0, res.t_s, cum))
            lst.append({"t_start_s": round(t0, 3), "duration_s": round(t1 - t0, 3),
                        "distance_m": round(dist, 3)})
        out[uid] = lst
    return out


def manoeuvre_summary(res) -> dict:
    """Longest (by distance flown) danger-mode stretch over all UAVs.

    Returns
    -------
    summary : dict
        ``uav``, ``t_start_s``, ``duration_s``, ``distance_m``,
        ``ratio_rci`` (distance / R_c^i) and ``n_stretches``; ``uav`` is None
        when no UAV entered danger mode.
    """
    best = {"uav": None, "t_start_s": None, "duration_s": 0.0, "distance_m": 0.0, "ratio_rci": 0.0}
    count = 0
    for uid, lst in danger_stretches(res).items():
        count += len(lst)
        for s in lst:
            if s["distance_m"] > best["distance_m"]:
                best = {"uav": uid, **s, "ratio_rci": round(s["distance_m"] / res.params.r_conflict_in_m, 3)}
    best["n_stretches"] = count
    return best
