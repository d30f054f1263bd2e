"""The paper's model, eq. (1), integrated exactly: a constant heading rate over
a control period is a circular arc (a straight line for omega = 0)."""
from __future__ import annotations

import numpy as np

from fwca_fdm.sim.base import Backend, FlightState, StepLog
from fwca_fdm.sim.timegrid import TimeGrid


def arc_displacement(psi_rad, omega_rps, speed_mps, tau_s):
    """Exact displacement of eq. (1) after ``tau_s`` at constant ``omega``.

    ``Delta = v tau sinc(omega tau / 2) [cos(psi + omega tau/2), sin(psi + omega tau/2)]``
    which is the chord of the arc and stays exact as omega -> 0.

    Parameters
    ----------
    psi_rad, omega_rps, speed_mps : ndarray, shape (...)
    tau_s : ndarray or float, s, broadcastable

    Returns
    -------
    delta_m : ndarray, m, shape (..., 2)
    """
    half = 0.5 * np.asarray(omega_rps) * tau_s
    chord = np.asarray(speed_mps) * tau_s * np.sinc(half / np.pi)
    mid = np.asarray(psi_rad) + half
    return np.stack([chord * np.cos(mid), chord * np.sin(mid)], axis=-1)


def arc_samples(pos_m, psi_rad, omega_rps, speed_mps, tau_s):
    """States of eq. (1) at the offsets ``tau_s`` into a period flown at constant ``omega``.

    The one arc integration of every kinematic path (the backend, the vectorised chunk, the
    dense path): the same expressions, so their trajectories are the same to the bit.

    Parameters
    ----------
    pos_m : ndarray, m, shape (..., 2)
    psi_rad, omega_rps, speed_mps : ndarray, shape (...)
    tau_s : ndarray, s, shape (S,)

    Returns
    -------
    pos_m : ndarray, m, shape (S, ..., 2)
    psi_rad : ndarray, rad, shape (S, ...), wrapped to [0, 2 pi)
    """
    psi = np.asarray(psi_rad)
    tau = np.asarray(tau_s, dtype=float).reshape((-1,) + (1,) * psi.ndim)
    pos = np.asarray(pos_m)[None] + arc_displacement(psi[None], np.asarray(omega_rps)[None],
                                                     np.asarray(speed_mps)[None], tau)
    return pos, np.mod(psi[None] + np.asarray(omega_rps)[None] * tau, 2.0 * np.pi)


class KinematicBackend(Backend):
    """Unicycle model of eq. (1) for n UAVs at constant speeds.

    Parameters
    ----------
    pos_m : ndarray, m, shape (n, 2)
    psi_rad : ndarray, rad, shape (n,)
    speed_mps : ndarray, m/s, shape (n,)
    """

    name = "kinematic"

    def __init__(self, pos_m, psi_rad, speed_mps):
        self.pos_m = np.array(pos_m, dtype=float)
        self.psi_rad = np.array(psi_rad, dtype=float)
        self.speed_mps = np.array(speed_mps, dtype=float)

    def state(self) -> FlightState:
        vel = self.speed_mps[:, None] * np.stack([np.cos(self.psi_rad), np.sin(self.psi_rad)], axis=-1)
        return FlightState(self.pos_m.copy(), vel, self.psi_rad.copy())

    def _step_impl(self, omega_cmd_rps, period_s, n_sub) -> StepLog:
        sub_pos, sub_psi = arc_samples(self.pos_m, self.psi_rad, omega_cmd_rps, self.speed_mps,
                                       TimeGrid(period_s, 1, n_sub).tau_s)
        self.pos_m = sub_pos[-1].copy()
        self.psi_rad = sub_psi[-1].copy()
        return StepLog(self.state(), sub_pos, sub_psi)
