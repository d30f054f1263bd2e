"""Safe-mode path following by model predictive control (the paper's section V set-up).

Each UAV solves its own receding-horizon problem on the unicycle of eq. (1)
with the heading-rate bound (2) on every step of the horizon; the formulation,
the parameters and the choice of solver are in ``docs/guidance.md``.

In short: the inputs ``u_0 .. u_{N-1}`` (heading rates held for one control
period each) are the decision variables. Around a nominal input sequence (the
previous solution shifted by one period: warm start) the predicted states are
affine in ``u``: the heading exactly, the position to first order. The Frenet
errors (cross-track distance to the active path segment, heading error to its
direction), the inputs, their changes and, as an option, a soft separation
from the neighbours' broadcast predictions are squared residuals affine in
``u``, so each period is one box-constrained QP with N variables, solved by
OSQP (real-time iteration; more linearise-and-solve iterations on request).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from fwca_fdm.scenario.spec import MpcConfig


@dataclass(frozen=True)
class NeighbourPlan:
    """A neighbour's broadcast predicted positions.

    Attributes
    ----------
    pos_m : ndarray, m, shape (m, 2)
        Predicted positions at ``t0_s + k step_s`` (k = 0..m-1).
    t0_s : float, s
    step_s : float, s
    vel_mps : ndarray, m/s, shape (2,)
        Velocity used to extend the plan past its end.
    """

    pos_m: np.ndarray
    t0_s: float
    step_s: float
    vel_mps: np.ndarray

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """Positions at times ``t_s`` (nearest plan sample; straight line past the end), shape (len(t), 2)."""
        k = np.rint((np.asarray(t_s) - self.t0_s) / self.step_s).astype(int)
        last = len(self.pos_m) - 1
        kc = np.clip(k, 0, last)
        extra = np.maximum(k - last, 0) * self.step_s
        return self.pos_m[kc] + extra[:, None] * self.vel_mps[None]


def _wrap(a):
    return np.mod(np.asarray(a) + np.pi, 2.0 * np.pi) - np.pi


class PathMpc:
    """One UAV's receding-horizon path follower.

    Parameters
    ----------
    path_m : ndarray, m, shape (k, 2)
        Reference waypoints ``[north, east]`` (last segment extends past the end).
    config : MpcConfig
    omega_max_rps : float, rad/s
        Heading-rate bound (2), imposed on every step of the horizon.
    period_s : float, s
        Control period T (the step of the horizon).
    """

    def __init__(self, path_m, config: MpcConfig, omega_max_rps: float, period_s: float):
        wp = np.asarray(path_m, dtype=float)
        self.config = config
        self.omega_max_rps = float(omega_max_rps)
        self.period_s = float(period_s)
        n = config.horizon_steps
        self.n_steps = n
        self._a = wp[:-1]
        d = wp[1:] - wp[:-1]
        self._len = np.linalg.norm(d, axis=-1)
        self._d = d / self._len[:, None]
        self._chi = np.arctan2(self._d[:, 1], self._d[:, 0])
        self._normal = np.stack([-self._d[:, 1], self._d[:, 0]], axis=-1)
        t = self.period_s
        # Heading-rate response: omega_{k+1} = omega_k + alpha (u_k - omega_k) with
        # alpha = 1 - exp(-T/lag); integrated exactly, the heading gains
        # (T - lag alpha) u_k + lag alpha omega_k over a period. lag = 0 is eq. (1):
        # alpha = 1 and the gain is T u_k.
        lag = config.lag_s
        self._alpha = 1.0 - math.exp(-t / lag) if lag > 0.0 else 1.0
        c = lag * self._alpha
        k_idx = np.arange(n)
        power = k_idx[:, None] - 1 - k_idx[None, :]
        w_of_u = np.where(power >= 0, self._alpha * (1.0 - self._alpha) ** np.maximum(power, 0), 0.0)
        w_of_w0 = (1.0 - self._alpha) ** k_idx
        gain_u = (t - c) * np.eye(n) + c * w_of_u           # heading gained in step k, per u
        # rows k = 0..N: psi_k = psi_0 + psi_w0[k] omega_0 + psi_map[k] . u
        self._psi_map = np.concatenate([np.zeros((1, n)), np.cumsum(gain_u, axis=0)])
        self._psi_w0 = np.concatenate([[0.0], np.cumsum(c * w_of_w0)])
        # position perturbation uses the mid-period heading (psi_k + psi_{k+1}) / 2
        self._mid_map = 0.5 * (self._psi_map[:-1] + self._psi_map[1:])
        self._omega_est = 0.0
        self._w0 = 0.0
        self._diff = np.eye(n) - np.eye(n, k=-1)
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # CSC order of the upper triangle
        self._triu = (rows[order], cols[order])
        self._solver = None
        self.plan_rps = np.zeros(n)
        self.pred_pos_m = np.zeros((n + 1, 2))
        self.solve_times_s: list = []
        self.solve_cpu_s: list = []
        self.failures = 0

    # -- model -------------------------------------------------------------
    def _rollout(self, p0, psi0, speed, u):
        """Predicted headings (N+1,), positions (N+1, 2), mid headings (N,), chords (N,).

        With ``lag_s = 0`` these are the exact arcs of eq. (1); with a lag the
        heading is exact and each step is the arc of its mean heading rate.
        """
        t = self.period_s
        psi = psi0 + self._psi_w0 * self._w0 + self._psi_map @ u
        dpsi = np.diff(psi)
        mid = psi[:-1] + 0.5 * dpsi
        chord = speed * t * np.sinc(0.5 * dpsi / np.pi)
        step = chord[:, None] * np.stack([np.cos(mid), np.sin(mid)], axis=-1)
        pos = p0[None] + np.concatenate([np.zeros((1, 2)), np.cumsum(step, axis=0)])
        return psi, pos, mid, chord

    def _segments_of(self, pos, seg0):
        """Active segment of each predicted point: the first from ``seg0`` not yet passed."""
        along = np.einsum("ksj,sj->ks", pos[:, None, :] - self._a[None], self._d)
        idx = np.arange(len(self._len))
        last = len(self._len) - 1
        open_ = (idx[None] >= seg0) & ((along < self._len[None]) | (idx[None] == last))
        return np.argmax(open_, axis=1)

    # -- one period --------------------------------------------------------
    def command(self, t_s: float, pos_m, psi_rad: float, speed_mps: float, seg_idx: int,
                last_omega_rps: float, neighbours: tuple = ()) -> float:
        """Solve this period's problem and return the heading rate to fly now.

        Parameters
        ----------
        t_s : float, s
            Current time (to align neighbour predictions).
        pos_m : ndarray, m, shape (2,)
        psi_rad : float, rad
        speed_mps : float, m/s
        seg_idx : int
            Active path segment (from the simulator's waypoint logic).
        last_omega_rps : float, rad/s
            Command flown in the last period (the rate penalty starts from it,
            so leaving danger mode is smooth).
        neighbours : tuple of NeighbourPlan
            Broadcast predictions for the soft separation cost (used when its
            weight is positive).

        Returns
        -------
        omega_rps : float, rad/s
            First input of the solution, inside the bound.
        """
        t0, c0 = time.perf_counter(), time.thread_time()
        p0 = np.asarray(pos_m, dtype=float)
        # heading rate now, from the rate then and the command flown since (lag model; = that command if lag = 0)
        self._w0 = (1.0 - self._alpha) * self._omega_est + self._alpha * float(last_omega_rps)
        self._omega_est = self._w0
        u = np.concatenate([self.plan_rps[1:], self.plan_rps[-1:]])
        for _ in range(self.config.iterations):
            u = self._solve_once(t_s, p0, float(psi_rad), float(speed_mps), int(seg_idx),
                                 float(last_omega_rps), neighbours, u)
        self.plan_rps = u
        self.pred_pos_m = self._rollout(p0, float(psi_rad), float(speed_mps), u)[1]
        self.solve_times_s.append(time.perf_counter() - t0)
        # CPU time of this thread: what the solve costs, whatever else the machine runs
        self.solve_cpu_s.append(time.thread_time() - c0)
        return float(np.clip(u[0], -self.omega_max_rps, self.omega_max_rps))

    def _solve_once(self, t_s, p0, psi0, speed, seg0, u_last, neighbours, ubar):
        cfg, n = self.config, self.n_steps
        psi, pos, mid, chord = self._rollout(p0, psi0, speed, ubar)
        g = chord[:, None] * np.stack([-np.sin(mid), np.cos(mid)], axis=-1)          # (N, 2)
        jac = np.concatenate([np.zeros((1, 2, n)),
                              np.cumsum(g[:, :, None] * self._mid_map[:, None, :], axis=0)])  # (N+1, 2, N)
        seg = self._segments_of(pos[1:], seg0)
        normal = self._normal[seg]
        e_y = np.einsum("kj,kj->k", pos[1:] - self._a[seg], normal)
        j_y = np.einsum("kj,kjn->kn", normal, jac[1:])
        e_psi = _wrap(psi[1:] - self._chi[seg])
        j_psi = self._psi_map[1:]
        w_err = np.ones(n)
        w_err[-1] = cfg.terminal_factor
        # residual r = c + J (u - ubar) -> c - J ubar + J u
        blocks = [(np.sqrt(cfg.cross_weight_per_m2 * w_err), e_y, j_y),
                  (np.sqrt(cfg.heading_weight_per_rad2 * w_err), e_psi, j_psi)]
        h = cfg.input_weight_s2 * np.eye(n) + cfg.rate_weight_s2 * (self._diff.T @ self._diff)
        q = np.zeros(n)
        q[0] -= cfg.rate_weight_s2 * u_last
        if cfg.separation_weight_per_m2 > 0.0 and neighbours:
            times = t_s + self.period_s * np.arange(1, n + 1)
            for nb in neighbours:
                other = nb.at(times)
                rel = pos[1:] - other
                dist = np.linalg.norm(rel, axis=-1)
                near = dist < cfg.separation_m
                if not near.any():
                    continue
                unit = rel / np.maximum(dist, 1e-6)[:, None]
                j_d = np.einsum("kj,kjn->kn", unit, jac[1:])
                # hinge (d_sep - d)^2 where the prediction comes too close
                wsep = np.where(near, np.sqrt(cfg.separation_weight_per_m2), 0.0)
                blocks.append((wsep, dist - cfg.separation_m, j_d))
        for w, c, jm in blocks:
            jw = w[:, None] * jm
            cw = w * (c - jm @ ubar)
            h += jw.T @ jw
            q += jw.T @ cw
        return self._qp(h, q, ubar)

    def _qp(self, h, q, warm):
        lim = self.omega_max_rps
        px = h[self._triu]
        if self._solver is None:
            n = self.n_steps
            pmat = sp.csc_matrix((px, self._triu), shape=(n, n))
            self._solver = osqp.OSQP()
            self._solver.setup(pmat, q, sp.identity(n, format="csc"), np.full(n, -lim), np.full(n, lim),
                               verbose=False, eps_abs=1e-6, eps_rel=1e-6, polishing=False,
                               warm_starting=True, max_iter=4000)
        else:
            self._solver.update(Px=px, q=q)
        self._solver.warm_start(x=np.clip(warm, -lim, lim))
        res = self._solver.solve(raise_error=False)  # failures are counted and fall back to the warm start
        status = res.info.status_val
        if status == osqp.SolverStatus.OSQP_SIGINT:
            raise KeyboardInterrupt
        if status not in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE):
            self.failures += 1
            return np.clip(warm, -lim, lim)
        return np.asarray(res.x, dtype=float)


class MpcGuidance:
    """Per-UAV MPC problems behind one call (in-process mode).

    Each UAV has its own :class:`PathMpc` (the distributed set-up); neighbour
    predictions are the other UAVs' plans of the previous period, as a
    broadcast would deliver them with a perfect network.

    Parameters
    ----------
    paths : list of ndarray, m, shape (k_i, 2)
    config : MpcConfig
    omega_max_rps : float, rad/s
    period_s : float, s
    """

    def __init__(self, paths, config: MpcConfig, omega_max_rps: float, period_s: float):
        self.controllers = [PathMpc(p, config, omega_max_rps, period_s) for p in paths]
        self.config = config
        self.period_s = period_s
        self._plan_t0 = None
        self.last_solve_s = np.full(len(paths), np.nan)

    def command(self, t_s, pos_m, vel_mps, psi_rad, seg_idx, last_omega_rps) -> np.ndarray:
        """Heading-rate commands of all UAVs, rad/s, shape (n,).

        Neighbour predictions are the plans of the previous period with the
        current velocity for their extension (what a broadcast sent now carries).
        """
        n = len(self.controllers)
        speed = np.linalg.norm(vel_mps, axis=-1)
        plans = [None] * n
        if self._plan_t0 is not None:
            plans = [NeighbourPlan(c.pred_pos_m, self._plan_t0, self.period_s, np.array(vel_mps[i]))
                     for i, c in enumerate(self.controllers)]
        out = np.zeros(n)
        for i, ctl in enumerate(self.controllers):
            nbs = tuple(plans[j] for j in range(n) if j != i and plans[j] is not None)
            out[i] = ctl.command(t_s, pos_m[i], psi_rad[i], speed[i], seg_idx[i], last_omega_rps[i], nbs)
            self.last_solve_s[i] = ctl.solve_times_s[-1]
        self._plan_t0 = t_s
        return out
