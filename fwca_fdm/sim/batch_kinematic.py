"""A chunk of kinematic encounters as one vectorised simulation over (E, n).

Every step of :class:`~fwca_fdm.sim.base.Simulator` with the kinematic
backend is done here on arrays with a leading encounter axis: the perfect
broadcast of assumption 1, L1 guidance, the law (Algorithm 1, or any law of
the law interface such as the baselines), the exact-arc integration of eq. (1)
and the 100 Hz sub-sampling that the reference logs.
Nothing is logged: the minimum separation of every pair is tracked as the run
goes (first minimum over the samples, then the same closed-form refinement
between neighbouring samples as :func:`~fwca_fdm.sim.separation.refine_minimum`),
and so are the largest cross-track deviation and the time in danger mode.

The result equals :func:`~fwca_fdm.sim.batch.run_batch_reference` on the
same scenarios to floating-point rounding (the tests hold it to 1e-9 m).
Degraded communications (latency, drops, noise) are not vectorised: callers
use the reference for them (:func:`supports`).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fwca_fdm.law.decide import Decision, LawState
from fwca_fdm.law.interface import Law
from fwca_fdm.law.params import LawParams
from fwca_fdm.law.variants import Variant
from fwca_fdm.scenario.spec import Scenario
from fwca_fdm.sim.guidance import PathSet, advance_segments, l1_command
from fwca_fdm.sim.kinematic import arc_displacement
from fwca_fdm.sim.outcome import Outcome

#: logging rate of the reference simulator that the sub-sampling reproduces, Hz
LOG_RATE_HZ = 100.0


@dataclass(frozen=True)
class KinematicChunk:
    """Start states and reference paths of E encounters of n UAVs each.

    Attributes
    ----------
    pos_m : ndarray, m, shape (E, n, 2)
        Initial positions ``[north, east]``.
    psi_rad : ndarray, rad, shape (E, n)
        Initial headings, clockwise from north.
    speed_mps : ndarray, m/s, shape (E, n)
    path_points_m : ndarray, m, shape (E, n, k, 2)
        Waypoints, padded by repeating the last one.
    path_n_points : ndarray of int, shape (E, n)
        Real number of waypoints of each path (>= 2).
    """

    pos_m: np.ndarray
    psi_rad: np.ndarray
    speed_mps: np.ndarray
    path_points_m: np.ndarray
    path_n_points: np.ndarray

    @property
    def shape(self) -> tuple:
        """``(E, n)``."""
        return self.psi_rad.shape

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario]) -> KinematicChunk:
        """Stack scenarios of equal UAV count."""
        e, n = len(scenarios), scenarios[0].n
        k = max(len(u.path_m) for sc in scenarios for u in sc.uavs)
        pts = np.zeros((e, n, k, 2))
        npts = np.zeros((e, n), dtype=int)
        for a, sc in enumerate(scenarios):
            for i, u in enumerate(sc.uavs):
                p = np.asarray(u.path_m, dtype=float)
                pts[a, i, : len(p)] = p
                pts[a, i, len(p):] = p[-1]
                npts[a, i] = len(p)
        return cls(np.array([sc.positions_m() for sc in scenarios]).reshape(e, n, 2),
                   np.array([sc.headings_rad() for sc in scenarios]).reshape(e, n),
                   np.array([sc.speeds_mps() for sc in scenarios]).reshape(e, n), pts, npts)


def homogeneity_key(scenario: Scenario) -> tuple:
    """Scenarios with the same key can fly in one vectorised chunk."""
    return (scenario.n, scenario.params, scenario.duration_s, scenario.guidance.l1_m)


def supports(scenario: Scenario) -> bool:
    """True when this module reproduces the reference for the scenario.

    Perfect in-process broadcast, L1 guidance (the MPC and the UDP agents fly the reference), 2+ UAVs.
    """
    return scenario.in_process_l1 and scenario.comms.perfect and scenario.n >= 2


def supports_law(law) -> bool:
    """True for every law behind the law interface (:class:`~fwca_fdm.law.interface.Law`).

    The interface promises leading batch axes free, so one call covers the chunk. The paper's
    law and its variants fly with the skips of :func:`skips_law`; any other law (the baselines
    MVP and VO) is consulted for every encounter every period, its memory kept whole.
    """
    return isinstance(law, Law)


def skips_law(law) -> bool:
    """True when :func:`fly_chunk` may skip the law and retire encounters: the paper's law.

    Skipping the law where no neighbour is within R_c^o, slicing its memory (latch, last
    command) by encounter and retiring encounters use properties of Algorithm 1, not of the
    baselines (MVP, VO act from R_d, and their memories are opaque to the chunk).
    """
    return isinstance(law, Variant)


def _law(law, own_pos, own_vel, own_psi, omega_nom, state, params: LawParams, eye) -> Decision:
    """The one place the chunk calls the law, with the perfect broadcast of assumption 1.

    For the paper's law :func:`fly_chunk` relies on two properties (to be kept by a
    replacement, or :func:`_law_reach_m` and :func:`_law_idle` changed with it): with no
    neighbour within :func:`_law_reach_m` and nothing latched it returns the saturated path
    command and leaves its state unchanged, and so it does for a variant without avoidance.

    Parameters
    ----------
    own_pos, own_vel : ndarray, m and m/s, shape (E, n, 2)
    own_psi, omega_nom : ndarray, rad and rad/s, shape (E, n)
    state : object
        The law's memory for these E encounters.
    params : LawParams
        As flown (:meth:`~fwca_fdm.law.interface.Law.effective_params`).
    eye : ndarray of bool, shape (n, n)
        Off-diagonal mask: i knows every j != i.
    """
    e, n = own_psi.shape
    return law.decide(own_pos, own_vel, own_psi, np.broadcast_to(own_pos[:, None], (e, n, n, 2)),
                      np.broadcast_to(own_vel[:, None], (e, n, n, 2)), np.broadcast_to(eye, (e, n, n)),
                      omega_nom, state, params)


def _at_rest_unless(live: np.ndarray, *arrays: np.ndarray) -> tuple:
    """The arrays (leading encounter axis) with the rows of failed encounters set to 0.

    Failed encounters stay in a chunk flown with a law whose memory cannot be sliced; the law
    sees them at rest at the origin (its output for them is discarded) rather than non-finite.
    """
    if live.all():
        return arrays
    return tuple(np.where(live.reshape(live.shape + (1,) * (a.ndim - 1)), a, 0.0) for a in arrays)


def _law_reach_m(params: LawParams) -> float:
    """Range beyond which a neighbour cannot change the command, m.

    Algorithm 1 enters danger mode only for a threat within R_c^o (``update_buffer``
    clears every latch beyond it), and in safe mode flies the path command.
    """
    return params.r_conflict_out_m


def _law_idle(variant: Variant) -> bool:
    """True when the law only passes the path command through (the ``none`` baseline)."""
    return not variant.avoidance


def _l1_straight(pos_m, vel_mps, start_m, direction, l1_m: float, omega_max_rps: float):
    """:func:`~fwca_fdm.sim.guidance.l1_command` for one-segment paths, the same operations without the
    segment bookkeeping (the target is always on the only segment, extended), shape (N,)."""
    along = np.einsum("nk,nk->n", pos_m - start_m, direction)
    s_target = np.maximum(along, 0.0) + l1_m
    los = start_m + direction * s_target[:, None] - pos_m
    speed = np.linalg.norm(vel_mps, axis=-1)
    cross = vel_mps[:, 0] * los[:, 1] - vel_mps[:, 1] * los[:, 0]
    eta = np.arctan2(cross, np.einsum("nk,nk->n", vel_mps, los))
    dist = np.maximum(np.linalg.norm(los, axis=-1), 1e-6)
    omega = np.where(np.abs(eta) < np.pi / 2.0, 2.0 * speed * np.sin(eta) / dist, np.sign(eta) * omega_max_rps)
    return np.clip(omega, -omega_max_rps, omega_max_rps)


def _norm2(v: np.ndarray) -> np.ndarray:
    """``|v|`` over a last axis of length 2; the same sum of squares as ``np.linalg.norm``, faster."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def _cross_track(sub_pos, start, direction, length, last_col):
    """Distance of positions to each UAV's polyline (last segment extended), m.

    Mirrors :func:`~fwca_fdm.sim.guidance.cross_track_distance` on padded paths.

    Parameters
    ----------
    sub_pos : ndarray, m, shape (S, N, 2)
    start, direction : ndarray, shape (N, k-1, 2)
        Segment starts and (unnormalised) segment vectors.
    length : ndarray, m, shape (N, k-1)
    last_col : ndarray of bool, shape (N, k-1)
        The real last segment of each path (its foot parameter is not capped at 1).

    Returns
    -------
    dist_m : ndarray, m, shape (S, N)
    """
    rel = sub_pos[:, :, None, :] - start[None]
    t = np.einsum("snkc,nkc->snk", rel, direction) / np.maximum(length ** 2, 1e-12)[None]
    t = np.clip(t, 0.0, np.where(last_col, np.inf, 1.0)[None])
    foot = rel - t[..., None] * direction[None]
    return _norm2(foot).min(axis=-1)


def _cross_track_straight(pos, start, vec, len2):
    """:func:`_cross_track` for one-segment paths (a ray from ``start`` along ``vec``), m, shape (N,)."""
    rx, ry = pos[:, 0] - start[:, 0], pos[:, 1] - start[:, 1]
    t = np.maximum((rx * vec[:, 0] + ry * vec[:, 1]) / len2, 0.0)
    fx, fy = rx - t * vec[:, 0], ry - t * vec[:, 1]
    return np.sqrt(fx * fx + fy * fy)


def _refine(rel_prev, has_prev, rel_at, rel_next, has_next, t_prev, t_at, t_next):
    """Vectorised :func:`~fwca_fdm.sim.separation.refine_minimum` around the sampled minimum.

    All arrays have shape (M, 2) for vectors and (M,) otherwise; returns (distance_m, time_s).
    """
    best_d = _norm2(rel_at)
    best_t = t_at.copy()
    for p0, p1, ok, ta, tb in ((rel_prev, rel_at, has_prev, t_prev, t_at),
                               (rel_at, rel_next, has_next, t_at, t_next)):
        d = p1 - p0
        dd = np.einsum("mk,mk->m", d, d)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(dd == 0.0, 0.0, np.minimum(1.0, np.maximum(0.0, -np.einsum("mk,mk->m", p0, d) / dd)))
        dist = _norm2(p0 + s[:, None] * d)
        better = ok & (dist < best_d)
        best_d = np.where(better, dist, best_d)
        best_t = np.where(better, ta + s * (tb - ta), best_t)
    return best_d, best_t


class _StreamingMinimum:
    """Sampled minimum of |rel| per (encounter, pair) and its neighbouring samples.

    Keeps what :func:`~fwca_fdm.sim.separation.refine_minimum` needs: the
    relative position at the first sample of the minimum and one sample either
    side, with their times.
    """

    def __init__(self, rel0: np.ndarray):
        shape = rel0.shape[:-1]
        self.best = _norm2(rel0)
        self.t_at = np.zeros(shape)
        self.rel_at, self.rel_prev, self.rel_next = rel0.copy(), np.zeros_like(rel0), np.zeros_like(rel0)
        self.t_prev, self.t_next = np.zeros(shape), np.zeros(shape)
        self.has_prev = np.zeros(shape, dtype=bool)
        self.has_next = np.zeros(shape, dtype=bool)
        #: the sample after the minimum has not been seen yet
        self.pending = np.ones(shape, dtype=bool)

    def update(self, rows, rel, rel_before, t_block, t_before, live):
        """Take a block of samples of some encounters.

        Parameters
        ----------
        rows : ndarray of int, shape (Ea,)
            Encounters in the block.
        rel : ndarray, m, shape (S, Ea, P, 2)
            Relative positions at the block's samples.
        rel_before : ndarray, m, shape (Ea, P, 2)
            Relative position at the sample just before the block.
        t_block : ndarray, s, shape (S,)
        t_before : float, s
        live : ndarray of bool, shape (Ea, 1)
            Encounters still flying.
        """
        n_sub = rel.shape[0]
        sep = _norm2(rel)
        pending = self.pending[rows]
        fill = pending & live
        rel_next = np.where(fill[..., None], rel[0], self.rel_next[rows])
        t_next = np.where(fill, t_block[0], self.t_next[rows])
        has_next = self.has_next[rows] | fill
        pending = pending & ~live
        kb = np.argmin(sep, axis=0)
        mb = np.take_along_axis(sep, kb[None], axis=0)[0]
        best = self.best[rows]
        upd = live & (mb < best)
        rel_at, rel_prev = self.rel_at[rows], self.rel_prev[rows]
        t_at, t_prev = self.t_at[rows], self.t_prev[rows]
        has_prev = self.has_prev[rows]
        if upd.any():
            def gather(idx):
                return np.take_along_axis(rel, idx[None, ..., None], axis=0)[0]
            nxt_ok = kb < n_sub - 1
            prev = np.where((kb > 0)[..., None], gather(np.maximum(kb - 1, 0)), rel_before)
            rel_at = np.where(upd[..., None], gather(kb), rel_at)
            rel_prev = np.where(upd[..., None], prev, rel_prev)
            rel_next = np.where((upd & nxt_ok)[..., None], gather(np.minimum(kb + 1, n_sub - 1)), rel_next)
            t_prev = np.where(upd, np.where(kb > 0, t_block[np.maximum(kb - 1, 0)], t_before), t_prev)
            t_next = np.where(upd & nxt_ok, t_block[np.minimum(kb + 1, n_sub - 1)], t_next)
            t_at = np.where(upd, t_block[kb], t_at)
            best = np.where(upd, mb, best)
            has_prev = has_prev | upd
            has_next = np.where(upd, nxt_ok, has_next)
            pending = np.where(upd, ~nxt_ok, pending)
        self.rel_at[rows], self.rel_prev[rows], self.rel_next[rows] = rel_at, rel_prev, rel_next
        self.t_at[rows], self.t_prev[rows], self.t_next[rows] = t_at, t_prev, t_next
        self.best[rows], self.has_prev[rows], self.has_next[rows] = best, has_prev, has_next
        self.pending[rows] = pending
        return upd

    def take_end_samples(self, rows, mask, rel_end, sep_end, t_end):
        """The block's last sample is its minimum (monotone approach) and a new best for ``mask`` pairs.

        ``mask``, ``rel_end``, ``sep_end`` are over the encounters ``rows``. The sample
        before it is left to the caller (``rel_prev`` is filled later).
        """
        self.best[rows] = np.where(mask, sep_end, self.best[rows])
        self.rel_at[rows] = np.where(mask[..., None], rel_end, self.rel_at[rows])
        self.t_at[rows] = np.where(mask, t_end, self.t_at[rows])
        self.has_prev[rows] |= mask
        self.has_next[rows] &= ~mask
        self.pending[rows] |= mask

    def refined(self):
        """Refined minimum distance and time per (encounter, pair)."""
        shape = self.best.shape
        flat = lambda a: a.reshape(-1, *a.shape[len(shape):])
        d, t = _refine(flat(self.rel_prev), flat(self.has_prev), flat(self.rel_at), flat(self.rel_next),
                       flat(self.has_next), flat(self.t_prev), flat(self.t_at), flat(self.t_next))
        return d.reshape(shape), t.reshape(shape)


def _fill_prev(smin: _StreamingMinimum, ids, mask, prev, iu, ju, tau, n_sub: int) -> None:
    """Sample ``n_sub - 1`` of the period ``prev`` for the pairs in ``mask`` (their ``rel_prev``).

    ``mask`` and ``prev`` are over the working rows ``ids``.
    """
    pos, psi, omega, speed, t_block = prev
    rows = np.flatnonzero(mask.any(axis=1))
    p = pos[rows] + arc_displacement(psi[rows], omega[rows], speed[rows], tau[n_sub - 2])
    rel = p[:, iu] - p[:, ju]
    m = mask[rows]
    g = ids[rows]
    smin.rel_prev[g] = np.where(m[..., None], rel, smin.rel_prev[g])
    smin.t_prev[g] = np.where(m, t_block[n_sub - 2], smin.t_prev[g])


def _recovered(w: dict, pos, psi, max_dev, floor_m, l1_m: float, t_rem_s: float, iu, ju) -> np.ndarray:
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
    margin = _norm2(r0) - amp[:, iu] - amp[:, ju] - lag[:, iu] - lag[:, ju]
    pair_ok = apart & (margin >= floor_m + 1.0)
    return uav_ok.all(axis=1) & pair_ok.all(axis=1)


#: retire finished encounters every this many periods
_RETIRE_EVERY = 10


def fly_chunk(chunk: KinematicChunk, params: LawParams, law: Law, duration_s: float, l1_m: float,
              *, log_rate_hz: float = LOG_RATE_HZ, params_flown: bool = False) -> dict:
    """Fly E encounters at once in the kinematic model with perfect broadcast.

    Work is skipped only where it cannot change a result (beyond rounding):

    * the paper's law (:func:`skips_law`) is called only for encounters with a
      pair within R_c^o or a latched threat (otherwise
      :func:`~fwca_fdm.law.decide.decide` returns the saturated path command
      and leaves its memory unchanged); any other law is called for the whole
      chunk every period, with its memory whole (failed encounters stay in the
      working set, masked);
    * the 100 Hz sub-samples of a period are computed only for encounters where
      they can lower a pair's minimum (bounded below by the two end separations
      and the speeds; on a monotone approach the block's last sample is its
      minimum) or raise a UAV's deviation (on one-segment paths the distance to
      the path is convex along the chord, and the arc leaves the chord by at most
      its sagitta ``v |omega| T^2 / 8``);
    * with the paper's law, an encounter is retired once the rest of its flight
      can change no result (it only adds flown time): nothing latched, and either every UAV flies
      straight on its (one-segment) path with every pair beyond R_c^o and
      separating, or every UAV is in the linear regime of its L1 recovery with a
      bounded future deviation and every pair provably stays beyond R_c^o and
      its minimum (:func:`_recovered`).

    Parameters
    ----------
    chunk : KinematicChunk
    params : LawParams
        The scenarios' parameters (the law's effective ones are derived here), or with
        ``params_flown`` the ones the law flies with already
        (:func:`fwca_fdm.sim.flown.flown_params`, which the ``rc_lag`` variants need).
    law : Law
        A variant of the paper's law or any law whose ``decide`` broadcasts over a leading
        encounter axis (the interface's promise), e.g. the baselines.
    duration_s : float, s
    l1_m : float, m
        L1 guidance look-ahead.
    log_rate_hz : float, Hz
        Sub-sampling rate for the separation minimum and the deviation.

    Returns
    -------
    fields : dict of str -> ndarray, shape (E, ...)
        The :class:`~fwca_fdm.sim.batch.BatchResult` fields.
    """
    if not params_flown:
        params = law.effective_params(params)
    e, n = chunk.shape
    period = params.control_period_s
    n_sub = max(1, int(round(period * log_rate_hz)))
    n_periods = int(round(duration_s / period))
    wmax = params.omega_max_rps
    iu, ju = np.triu_indices(n, 1)
    eye = ~np.eye(n, dtype=bool)
    tau = period * np.arange(1, n_sub + 1) / n_sub
    tau_end = tau[-1]
    t_final = (n_periods - 1) * period + tau_end
    # Beyond this range (with a small margin for rounding) the paper's law is not consulted.
    r_law = _law_reach_m(params) * (1.0 + 1e-9) + 1e-9
    paper = skips_law(law)
    idle = paper and _law_idle(law)
    # another law's memory is opaque: it is kept whole, so rows are never dropped for it
    law_state = None if paper else law.initial_state(n, (e,))

    paths = PathSet(chunk.path_points_m.reshape(e * n, -1, 2), chunk.path_n_points.reshape(e * n))
    seg_start = paths.points_m[:, :-1]
    seg_vec = paths.points_m[:, 1:] - seg_start
    seg_len = np.linalg.norm(seg_vec, axis=-1)
    last_col = np.arange(seg_vec.shape[1])[None, :] == (paths.n_segments - 1)[:, None]
    one_segment = bool((paths.n_segments == 1).all())
    seg_idx = np.zeros(e * n, dtype=int)

    # Working set (rows = encounters still flying); results are kept per encounter.
    w = {
        "ids": np.arange(e),
        "pos": np.array(chunk.pos_m, dtype=float),
        "psi": np.array(chunk.psi_rad, dtype=float),
        "speed": np.array(chunk.speed_mps, dtype=float),
        "latch": np.zeros((e, n, n), dtype=bool),
        "last": np.zeros((e, n)),
        "l1_start": paths.segments()[0][:, 0].reshape(e, n, 2),
        "l1_dir": paths.segments()[1][:, 0].reshape(e, n, 2),
        "seg_start": seg_start[:, 0].reshape(e, n, 2),
        "seg_vec": seg_vec[:, 0].reshape(e, n, 2),
        "seg_len2": np.maximum(seg_len[:, 0] ** 2, 1e-12).reshape(e, n),
    }
    w["pair_speed"] = w["speed"][:, iu] + w["speed"][:, ju]
    w["vel"] = w["speed"][..., None] * np.stack([np.cos(w["psi"]), np.sin(w["psi"])], axis=-1)
    w["rel"] = w["pos"][:, iu] - w["pos"][:, ju]
    w["sep"] = _norm2(w["rel"])
    dev0 = _cross_track(w["pos"].reshape(1, e * n, 2), seg_start, seg_vec, seg_len, last_col)[0].reshape(e, n)
    w["dev"] = dev0
    smin = _StreamingMinimum(w["rel"])
    missing = np.zeros(smin.best.shape, dtype=bool)
    max_dev = dev0.max(axis=1)
    danger_count = np.zeros(e, dtype=np.int64)
    alive = np.ones(e, dtype=bool)
    flown = np.zeros(e)
    fail_t = np.full(e, np.nan)
    t_before = 0.0
    prev = None

    for k in range(n_periods):
        ids = w["ids"]
        nw = len(ids)
        pos, psi, speed, vel = w["pos"], w["psi"], w["speed"], w["vel"]
        flat_pos, flat_vel = pos.reshape(nw * n, 2), vel.reshape(nw * n, 2)
        if one_segment:
            omega_nom = _l1_straight(flat_pos, flat_vel, w["l1_start"].reshape(nw * n, 2),
                                     w["l1_dir"].reshape(nw * n, 2), l1_m, wmax).reshape(nw, n)
        else:
            seg_idx = advance_segments(flat_pos, seg_idx, paths)
            omega_nom = l1_command(flat_pos, flat_vel, seg_idx, paths, l1_m, wmax).reshape(nw, n)
        omega = np.clip(omega_nom, -wmax, wmax)
        live = alive[ids]
        n_danger = np.zeros(nw, dtype=np.int64)
        if not paper:
            dec = _law(law, *_at_rest_unless(live, pos, vel, psi, omega_nom), law_state, params, eye)
            law_state = dec.state
            omega = np.array(dec.omega_cmd_rps, dtype=float)
            n_danger = np.asarray(dec.danger).sum(axis=-1)
        elif not idle:
            act = np.flatnonzero(((w["sep"] <= r_law).any(axis=1) | w["latch"].any(axis=(1, 2))) & live)
            if len(act):
                dec = _law(law, pos[act], vel[act], psi[act], omega_nom[act],
                           LawState(w["latch"][act], w["last"][act]), params, eye)
                omega[act] = dec.omega_cmd_rps
                w["latch"][act] = dec.state.latch
                w["last"][act] = dec.state.last_emergency_rps
                n_danger[act] = np.asarray(dec.danger).sum(axis=-1)

        new_pos = pos + arc_displacement(psi, omega, speed, tau_end)
        new_psi = np.mod(psi + omega * tau_end, 2.0 * np.pi)
        new_vel = speed[..., None] * np.stack([np.cos(new_psi), np.sin(new_psi)], axis=-1)
        t_block = k * period + tau
        new_rel = new_pos[:, iu] - new_pos[:, ju]
        new_sep = _norm2(new_rel)
        lower = 0.5 * (w["sep"] + new_sep - w["pair_speed"] * period) - 1e-9
        live2 = live[:, None]
        v_rel = new_vel[:, iu] - new_vel[:, ju]
        rdot = (new_rel[..., 0] * v_rel[..., 0] + new_rel[..., 1] * v_rel[..., 1]) / np.maximum(new_sep, 1e-9)
        if n_sub >= 2:
            # Monotone approach: the range rate at the block's end is negative by more than the
            # range can curve in one period (|r''| <= |a_rel| + |v_rel|^2 / r), so the samples
            # decrease through the block and its last one (computed above) is its minimum.
            aw = speed * np.abs(omega)
            curv = aw[:, iu] + aw[:, ju] + w["pair_speed"] ** 2 / np.maximum(lower, 1e-9)
            mono = live2 & (lower > 1.0) & (rdot + 2.0 * curv * period < 0.0)
        else:
            mono = np.zeros(lower.shape, dtype=bool)
        best, pending = smin.best[ids], smin.pending[ids]
        need = ((((lower < best) | pending) & ~mono) & live2).any(axis=1)
        if one_segment:
            new_dev = _cross_track_straight(new_pos.reshape(nw * n, 2), w["seg_start"].reshape(nw * n, 2),
                                            w["seg_vec"].reshape(nw * n, 2), w["seg_len2"].reshape(nw * n)
                                            ).reshape(nw, n)
            bound = np.maximum(w["dev"], new_dev) + speed * np.abs(omega) * period ** 2 / 8.0
            md = np.where(live, np.maximum(max_dev[ids], new_dev.max(axis=1)), max_dev[ids])
            max_dev[ids] = md
            # interior samples can beat the ends only by the sagitta; below 1e-12 m it is rounding
            need_dev = (bound > md[:, None] + 1e-12).any(axis=1) & live
        else:
            need_dev = live.copy()
        updated = np.zeros(lower.shape, dtype=bool)
        rows = np.flatnonzero(need | need_dev)
        processed = np.zeros(nw, dtype=bool)
        if len(rows):
            sub_pos = pos[rows][None] + arc_displacement(psi[rows][None], omega[rows][None], speed[rows][None],
                                                         tau[:, None, None])
            if need[rows].any():
                updated[rows] = smin.update(ids[rows], sub_pos[:, :, iu] - sub_pos[:, :, ju], w["rel"][rows],
                                            t_block, t_before, live2[rows])
                processed[rows] = True
            if one_segment:
                fr = len(rows) * n
                dev = _cross_track_straight(sub_pos.reshape(n_sub * fr, 2),
                                            np.tile(w["seg_start"][rows].reshape(fr, 2), (n_sub, 1)),
                                            np.tile(w["seg_vec"][rows].reshape(fr, 2), (n_sub, 1)),
                                            np.tile(w["seg_len2"][rows].reshape(fr), n_sub))
            else:
                flat_rows = np.repeat(rows * n, n) + np.tile(np.arange(n), len(rows))
                dev = _cross_track(sub_pos.reshape(n_sub, len(rows) * n, 2), seg_start[flat_rows],
                                   seg_vec[flat_rows], seg_len[flat_rows], last_col[flat_rows])
            dev_max = dev.reshape(n_sub, len(rows), n).max(axis=(0, 2))
            r_ids = ids[rows]
            max_dev[r_ids] = np.where(live[rows], np.maximum(max_dev[r_ids], dev_max), max_dev[r_ids])
        take = mono & ~processed[:, None] & (new_sep < smin.best[ids])
        # A minimum taken from a block's end last period keeps it unless this period moved it:
        # its preceding sample comes from last period's state.
        miss = missing[ids]
        resolve = miss & ~updated & ~take
        if resolve.any():
            _fill_prev(smin, ids, resolve, prev, iu, ju, tau, n_sub)
        missing[ids] = ((miss & ~updated & ~resolve) | take) & ~updated
        t_rows = np.flatnonzero(take.any(axis=1))
        if len(t_rows):
            smin.take_end_samples(ids[t_rows], take[t_rows], new_rel[t_rows], new_sep[t_rows], t_block[-1])
        prev = (pos, psi, omega, speed, t_block)
        t_before = t_block[-1]
        flown[ids] = np.where(live, t_block[-1], flown[ids])
        w.update(pos=new_pos, psi=new_psi, vel=new_vel, rel=new_rel, sep=new_sep)
        if one_segment:
            w["dev"] = new_dev
        finite = np.isfinite(new_pos).all(axis=(1, 2)) & np.isfinite(new_psi).all(axis=1)
        # as the reference, danger counts in logged periods only (not in the one that failed)
        danger_count[ids] += np.where(live & finite, n_danger, 0)
        newly = live & ~finite
        # rows can be dropped when their per-encounter state is sliceable: the paper's law on one-segment
        # paths (polylines keep their segment index over the whole chunk); the others stay masked
        drop = newly & (paper and one_segment)
        if newly.any():
            fail_t[ids[newly]] = t_block[-1]
            alive[ids[newly]] = False
        if paper and one_segment and k % _RETIRE_EVERY == _RETIRE_EVERY - 1 and k < n_periods - 1:
            quiet = live & ~w["latch"].any(axis=(1, 2)) & ~smin.pending[ids].any(axis=1)
            on_path = (quiet & (new_sep > r_law).all(axis=1) & (rdot > 0.0).all(axis=1)
                       & (np.abs(omega) <= 1e-12).all(axis=1) & (new_dev <= 1e-9).all(axis=1))
            recovered = quiet & _recovered(w, new_pos, new_psi, max_dev[ids], np.maximum(smin.best[ids], r_law),
                                           l1_m, t_final - t_block[-1], iu, ju)
            done = on_path | recovered
            flown[ids[done]] = t_final
            drop |= done
        if drop.any():
            keep = ~drop
            pending_prev = missing[ids[drop]].any(axis=1)
            if pending_prev.any():  # only failed encounters can get here with a pending minimum
                sel = np.flatnonzero(drop)[pending_prev]
                m = np.zeros_like(missing[ids])
                m[sel] = missing[ids[sel]]
                _fill_prev(smin, ids, m, prev, iu, ju, tau, n_sub)
                missing[ids[sel]] = False
            for key in list(w):
                w[key] = w[key][keep]
            prev = tuple(a[keep] for a in prev[:4]) + (prev[4],)
        if len(w["ids"]) == 0:
            break

    if missing.any():
        _fill_prev(smin, w["ids"], missing[w["ids"]], prev, iu, ju, tau, n_sub)
    d_ref, t_ref = smin.refined()
    pair = np.argmin(d_ref, axis=1)
    rows = np.arange(e)
    outcome = np.array([Outcome.OK if a else Outcome.NON_FINITE for a in alive], dtype=object)
    reason = np.array(["" if a else f"non-finite kinematic state at t = {t:.2f} s"
                       for a, t in zip(alive, fail_t)], dtype=object)
    return {
        "min_separation_m": d_ref[rows, pair],
        "time_of_min_separation_s": t_ref[rows, pair],
        "min_pair": np.stack([iu[pair], ju[pair]], axis=1).astype(int),
        "outcome": outcome,
        "reason": reason,
        "flown_s": flown,
        "danger_time_s": danger_count * params.control_period_s,
        "max_deviation_m": max_dev,
    }
