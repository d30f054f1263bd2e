"""The one time grid of a run: control periods, the fine log rate and the instants of both.

Every simulator path (the reference :class:`~fwca_fdm.sim.base.Simulator`, the kinematic and
lockstep chunks, the dense path) and the work bounds of :mod:`fwca_fdm.scenario.bounds` read the
log rate and the period counts here, so a sample of one path is a sample of every other at the
same floating-point instant.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fwca_fdm.scenario.bounds import LOG_RATE_HZ, log_samples_per_period, periods_in

__all__ = ["LOG_RATE_HZ", "TimeGrid", "fine_time_s"]


def fine_time_s(index, period_s: float, n_sub: int) -> np.ndarray:
    """Time of fine-log sample ``index`` (0 = start), s.

    Sample ``s`` (1..n_sub) of period ``k`` is at ``k T + (T s) / n_sub``: the same
    floating-point value whether computed per period (:meth:`TimeGrid.block_s`) or here.

    Parameters
    ----------
    index : int or ndarray of int
    period_s : float, s
    n_sub : int

    Returns
    -------
    t_s : ndarray of float, s, same shape as ``index``
    """
    g = np.asarray(index, dtype=np.int64)
    kk = np.where(g > 0, (g - 1) // n_sub, 0)
    s = np.where(g > 0, (g - 1) % n_sub + 1, 0)
    t = kk.astype(float) * period_s + (period_s * s.astype(float)) / n_sub
    return np.where(g > 0, t, 0.0)


@dataclass(frozen=True)
class TimeGrid:
    """Control periods and fine-log samples of one run.

    Attributes
    ----------
    period_s : float, s
        Control period (the law's ``control_period_s`` as flown).
    n_periods : int
        Control periods in the duration.
    n_sub : int
        Fine-log samples per period (the log rate times the period, at least 1).
    """

    period_s: float
    n_periods: int
    n_sub: int

    @classmethod
    def of(cls, duration_s: float, period_s: float, log_rate_hz: float = LOG_RATE_HZ) -> TimeGrid:
        """The grid of a run of ``duration_s`` at ``period_s`` logged at ``log_rate_hz``."""
        return cls(float(period_s), periods_in(duration_s, period_s), log_samples_per_period(period_s, log_rate_hz))

    @cached_property
    def tau_s(self) -> np.ndarray:
        """Offsets of a period's fine samples from its start, s, shape (n_sub,): ``T (1..n_sub) / n_sub``."""
        tau = self.period_s * np.arange(1, self.n_sub + 1) / self.n_sub
        tau.setflags(write=False)
        return tau

    def start_s(self, k: int) -> float:
        """Start of control period ``k``, s."""
        return k * self.period_s

    def block_s(self, k: int) -> np.ndarray:
        """Times of the fine samples of period ``k`` (its end included), s, shape (n_sub,)."""
        return k * self.period_s + self.tau_s

    def fine_time_s(self, index) -> np.ndarray:
        """:func:`fine_time_s` on this grid."""
        return fine_time_s(index, self.period_s, self.n_sub)

    @property
    def end_s(self) -> float:
        """Last fine-log instant of the whole run, s."""
        return float(self.block_s(self.n_periods - 1)[-1]) if self.n_periods else 0.0
