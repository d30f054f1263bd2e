"""Broadcast of position and velocity between UAVs (assumption 1 made testable).

Each control period every UAV broadcasts its true state. A link delivers a
message ``latency`` periods later unless it is dropped; received values carry
Gaussian noise. A receiver flies with the newest message it holds (optionally
dead-reckoned to the present). With the defaults this is the paper's perfect,
delay-free information.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from fwca_fdm.scenario.spec import CommsConfig


class Broadcast:
    """Per-link message state for n UAVs.

    Parameters
    ----------
    n : int
        Number of UAVs.
    config : CommsConfig
    period_s : float, s
        Control period; latency is rounded to whole periods.
    rng : numpy.random.Generator
        Source of drops and noise (seeded by the caller).
    """

    def __init__(self, n: int, config: CommsConfig, period_s: float, rng: np.random.Generator):
        self.n = n
        self.config = config
        self.period_s = period_s
        self.rng = rng
        self.latency_periods = int(round(config.latency_s / period_s))
        self._history: deque = deque(maxlen=self.latency_periods + 1)
        self._pos = np.zeros((n, n, 2))
        self._vel = np.zeros((n, n, 2))
        self._stamp = np.full((n, n), -np.inf)
        self._valid = np.zeros((n, n), dtype=bool)

    def exchange(self, t_s: float, pos_m: np.ndarray, vel_mps: np.ndarray):
        """Broadcast the true states at ``t_s`` and return what each UAV knows.

        Parameters
        ----------
        t_s : float, s
        pos_m, vel_mps : ndarray, shape (n, 2)

        Returns
        -------
        nb_pos_m, nb_vel_mps : ndarray, shape (n, n, 2)
            ``[i, j]``: j as known to i.
        nb_valid : ndarray of bool, shape (n, n)
        """
        n, cfg = self.n, self.config
        if cfg.perfect:
            # No message history is needed without latency, drops or noise.
            pos = np.broadcast_to(pos_m, (n, n, 2))
            vel = np.broadcast_to(vel_mps, (n, n, 2))
            return pos, vel, ~np.eye(n, dtype=bool)
        self._history.append((t_s, np.array(pos_m, dtype=float), np.array(vel_mps, dtype=float)))
        if len(self._history) > self.latency_periods:
            stamp, p, v = self._history[0]
            arrive = ~np.eye(n, dtype=bool)
            if cfg.drop_probability > 0.0:
                arrive &= self.rng.random((n, n)) >= cfg.drop_probability
            p = np.broadcast_to(p, (n, n, 2)).copy()
            v = np.broadcast_to(v, (n, n, 2)).copy()
            if cfg.position_noise_m > 0.0:
                p += self.rng.normal(0.0, cfg.position_noise_m, (n, n, 2))
            if cfg.velocity_noise_mps > 0.0:
                v += self.rng.normal(0.0, cfg.velocity_noise_mps, (n, n, 2))
            self._pos[arrive] = p[arrive]
            self._vel[arrive] = v[arrive]
            self._stamp[arrive] = stamp
            self._valid |= arrive
        pos = self._pos
        if cfg.extrapolate:
            age = np.where(self._valid, t_s - self._stamp, 0.0)
            pos = pos + self._vel * age[..., None]
        return pos.copy(), self._vel.copy(), self._valid.copy()
