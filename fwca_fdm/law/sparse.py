"""The law of :mod:`fwca_fdm.law.decide` on sparse neighbour-pair lists.

For thousands of UAVs the dense ``(n, n)`` pair arrays of
:func:`~fwca_fdm.law.decide.decide` cost O(n^2) memory and time. Here the
pairs are a list of directed pairs ``(i, j)`` ("what i knows of j"), usually
every pair closer than R_d found with a spatial index; each quantity of
Theorem 1, eqs. (22)/(23), the conflict buffer and rule (26) is computed per
pair and reduced per UAV with scatter-min/max (``np.minimum.at``) and
``np.bincount``. For the same inputs the result equals
:func:`~fwca_fdm.law.decide.decide` exactly (same per-pair arithmetic, the
per-UAV reductions are exact), provided the list holds every pair within R_d.

Pure numpy functions, no I/O.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwca_fdm.law.decide import emergency_demand, mode_command, pair_radii
from fwca_fdm.law.geometry import cpa_time, non_conflicting
from fwca_fdm.law.params import LawParams
from fwca_fdm.law.variants import MultiRule, Variant


@dataclass(frozen=True)
class SparseLawState:
    """Memory of the law between control periods, for n UAVs.

    Attributes
    ----------
    latch_keys : ndarray of int64, shape (L,)
        Sorted keys ``i * n + j`` of the latched directed pairs (j is a threat
        of i's danger episode); the sparse form of ``LawState.latch``.
    last_emergency_rps : ndarray, rad/s, shape (n,)
        Last emergency command (``BufferCommand.HOLD``).
    """

    latch_keys: np.ndarray
    last_emergency_rps: np.ndarray

    @classmethod
    def initial(cls, n: int) -> "SparseLawState":
        """All UAVs in safe mode."""
        return cls(np.zeros(0, dtype=np.int64), np.zeros(n))

    @property
    def n(self) -> int:
        """Number of UAVs."""
        return len(self.last_emergency_rps)

    def danger(self) -> np.ndarray:
        """Danger mode per UAV, bool, shape (n,)."""
        return np.bincount(self.latch_keys // self.n, minlength=self.n) > 0

    def to_dense(self):
        """The equivalent :class:`~fwca_fdm.law.decide.LawState` (for tests, small n)."""
        from fwca_fdm.law.decide import LawState

        n = self.n
        latch = np.zeros((n, n), dtype=bool)
        latch[self.latch_keys // n, self.latch_keys % n] = True
        return LawState(latch, self.last_emergency_rps.copy())

    @classmethod
    def from_dense(cls, state) -> "SparseLawState":
        """From a :class:`~fwca_fdm.law.decide.LawState` without batch axes."""
        n = state.latch.shape[-1]
        i, j = np.nonzero(state.latch)
        return cls(np.sort(i.astype(np.int64) * n + j), np.array(state.last_emergency_rps, dtype=float))


@dataclass(frozen=True)
class SparseDecision:
    """What the law commands for one control period (sparse form of ``Decision``).

    Attributes
    ----------
    omega_cmd_rps, omega_raw_rps : ndarray, rad/s, shape (n,)
    danger : ndarray of bool, shape (n,)
    n_conflicts : ndarray of int, shape (n,)
    conflict : ndarray of bool, shape (P,)
        Theorem 1 violated for the listed pair (within R_d).
    state : SparseLawState
    """

    omega_cmd_rps: np.ndarray
    omega_raw_rps: np.ndarray
    danger: np.ndarray
    n_conflicts: np.ndarray
    conflict: np.ndarray
    state: SparseLawState


def directed_pairs(pairs: np.ndarray) -> tuple:
    """Both directions of undirected pairs.

    Parameters
    ----------
    pairs : ndarray of int, shape (Q, 2)
        Undirected pairs ``(i, j)``, e.g. from ``cKDTree.query_pairs``.

    Returns
    -------
    i, j : ndarray of int64, shape (2Q,)
        Directed pairs: the given direction first, then the reverse.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])


def combine_demands_sparse(u_rps, rho, active, owner, n: int, variant: Variant) -> np.ndarray:
    """Rule (26) on pair lists: the sparse form of ``combine_demands``.

    Parameters
    ----------
    u_rps, rho : ndarray, shape (P,)
        Per-pair demand of eq. (23) and its turn direction.
    active : ndarray of bool, shape (P,)
        Conflicting threats.
    owner : ndarray of int, shape (P,)
        UAV i of each pair.
    n : int

    Returns
    -------
    emergency_rps : ndarray, rad/s, shape (n,)
    """
    mag = np.abs(u_rps)
    pos = active & (rho > 0)
    neg = active & (rho < 0)
    balance = (np.bincount(owner[pos], minlength=n) - np.bincount(owner[neg], minlength=n))
    if variant.multi is MultiRule.MIN:
        u_plus = np.full(n, np.inf)
        u_minus = np.full(n, np.inf)
        np.minimum.at(u_plus, owner[pos], mag[pos])
        np.minimum.at(u_minus, owner[neg], mag[neg])
    else:
        u_plus = np.zeros(n)
        u_minus = np.zeros(n)
        np.maximum.at(u_plus, owner[pos], mag[pos])
        np.maximum.at(u_minus, owner[neg], mag[neg])
    return np.where(balance > 0, np.where(np.isfinite(u_plus), u_plus, 0.0),
                    np.where(balance < 0, -np.where(np.isfinite(u_minus), u_minus, 0.0), 0.0))


def decide_sparse(own_pos_m, own_vel_mps, own_psi_rad, pair_i, pair_j, nb_pos_m, nb_vel_mps, nb_valid,
                  omega_nominal_rps, state: SparseLawState, params: LawParams,
                  variant: Variant) -> SparseDecision:
    """One control period of Algorithm 1 for every UAV, on a directed pair list.

    Parameters
    ----------
    own_pos_m, own_vel_mps : ndarray, m and m/s, shape (n, 2)
        True state of each UAV.
    own_psi_rad : ndarray, rad, shape (n,)
    pair_i, pair_j : ndarray of int, shape (P,)
        Directed pairs (i knows j), no self pairs, no duplicates; must hold
        every pair whose known distance is within R_d (more is harmless).
    nb_pos_m, nb_vel_mps : ndarray, shape (P, 2)
        State of j as known to i.
    nb_valid : ndarray of bool, shape (P,)
        i has information on j.
    omega_nominal_rps : ndarray, rad/s, shape (n,)
    state : SparseLawState
    params : LawParams
        Parameters already adjusted by ``variant.effective_params``.
    variant : Variant

    Returns
    -------
    SparseDecision
    """
    omega_nominal = np.asarray(omega_nominal_rps, dtype=float)
    n = omega_nominal.shape[-1]
    pi_ = np.asarray(pair_i, dtype=np.int64)
    pj = np.asarray(pair_j, dtype=np.int64)
    p_rel = np.asarray(own_pos_m)[pi_] - np.asarray(nb_pos_m)
    v_rel = np.asarray(own_vel_mps)[pi_] - np.asarray(nb_vel_mps)
    dist = np.linalg.norm(p_rel, axis=-1)
    valid = np.asarray(nb_valid, dtype=bool) & (pi_ != pj) & (dist <= params.r_detect_m)
    conflict = valid & ~non_conflicting(p_rel, v_rel, params.r_safe_m)
    if variant.horizon_s is not None:
        conflict &= cpa_time(p_rel, v_rel) <= variant.horizon_s
    if not variant.avoidance:
        raw = omega_nominal
        return SparseDecision(np.clip(raw, -params.omega_max_rps, params.omega_max_rps), raw,
                              np.zeros(n, dtype=bool), np.zeros(n, dtype=int), conflict, state)
    keys = pi_ * n + pj
    # Latched pairs absent from the list are beyond R_d >= R_c^o and are cleared,
    # exactly as the dense buffer clears them; they still count for the entry radius.
    lk = state.latch_keys
    at = np.minimum(np.searchsorted(lk, keys), max(len(lk) - 1, 0))
    was_latched = (lk[at] == keys) if len(lk) else np.zeros(len(keys), dtype=bool)
    danger_prev = state.danger()
    r_in, r_out = pair_radii(np.asarray(own_vel_mps)[pi_], nb_vel_mps, params, variant)
    entry = np.where(danger_prev[pi_], r_out, r_in)
    latch = (was_latched | (conflict & (dist <= entry))) & (dist <= r_out) & valid
    danger = np.bincount(pi_[latch], minlength=n) > 0
    active = latch & conflict
    n_active = np.bincount(pi_[active], minlength=n)
    # Only active pairs enter rule (26): evaluate eq. (23) on those alone (same per-pair values).
    # Shapes (A, 1, 2) so decide's per-UAV psi broadcasting ([..., :, None]) lines up per pair.
    a = np.nonzero(active)[0]
    u, rho = emergency_demand(p_rel[a, None, :], v_rel[a, None, :], np.asarray(own_psi_rad)[pi_[a]], params, variant)
    emergency = combine_demands_sparse(u[:, 0], rho[:, 0], np.ones(len(a), dtype=bool), pi_[a], n, variant)
    cmd, raw, last = mode_command(omega_nominal, emergency, danger, n_active, state.last_emergency_rps,
                                  params, variant)
    new_keys = np.sort(keys[latch])
    return SparseDecision(cmd, raw, danger, n_active, conflict, SparseLawState(new_keys, last))
