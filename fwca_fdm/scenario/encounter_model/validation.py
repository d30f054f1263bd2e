"""Checks of sampled states against a model file's own counts.

``count_marginals`` is what the file says (each variable's counts summed over its
parent configurations, normalised); ``network_marginals`` is what the network
implies (the joint of all variables, enumerated); on a consistent file with no
prior they are equal. ``marginal_chi_square`` is Pearson's goodness-of-fit test of
sampled bins against such a marginal.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from fwca_fdm.scenario.encounter_model.reader import Network
from fwca_fdm.scenario.encounter_model.tables import DirichletPrior, probabilities

#: largest joint table enumerated by :func:`network_marginals` (cells)
MAX_JOINT_CELLS = 20_000_000


def count_marginals(network: Network) -> tuple:
    """Normalised counts of each variable with a block, summed over its parent configurations.

    Returns
    -------
    p : tuple of (ndarray, shape (r_i,)) or None
    """
    return tuple(None if c is None else c.sum(axis=0) / c.sum() for c in network.counts)


def network_joint(network: Network, prior: DirichletPrior) -> np.ndarray:
    """Exact joint distribution of a network whose variables all have count blocks.

    Parameters
    ----------
    network : Network
        The initial network (the transition network's time-t variables have no blocks).
    prior : DirichletPrior

    Returns
    -------
    joint : ndarray, shape network.bins
        P(bin_0, ..., bin_{n-1}); sums to 1.

    Raises
    ------
    ValueError
        A variable without a block, a joint too large to enumerate, or a reachable
        parent configuration without counts (an inconsistent file under prior none).
    """
    if any(c is None for c in network.counts):
        raise ValueError("every variable needs a count block (use the initial network)")
    shape = network.bins
    if math.prod(shape) > MAX_JOINT_CELLS:
        raise ValueError(f"joint of {math.prod(shape)} cells is too large to enumerate")
    n = len(shape)
    axes = [np.arange(r).reshape([r if k == i else 1 for k in range(n)]) for i, r in enumerate(shape)]
    joint = np.ones(shape)
    for i in range(n):
        config = np.zeros([1] * n, dtype=np.int64)
        for p, s in zip(network.parents[i], network.strides(i)):
            config = config + axes[p] * s
        # a configuration without counts (NaN row) matters only where it is reachable
        joint = joint * np.nan_to_num(probabilities(network, i, prior), nan=0.0)[config, axes[i]]
    if not abs(joint.sum() - 1.0) < 1e-9:
        raise ValueError(f"a reachable parent configuration has no counts (total probability {joint.sum():.12g})")
    return joint


def network_marginals(network: Network, prior: DirichletPrior) -> tuple:
    """Exact marginal of every variable (from :func:`network_joint`).

    Returns
    -------
    p : tuple of ndarray, shape (r_i,)
    """
    joint = network_joint(network, prior)
    n = joint.ndim
    return tuple(joint.sum(axis=tuple(k for k in range(n) if k != i)) for i in range(n))


@dataclass(frozen=True)
class ChiSquare:
    """Pearson's chi-square goodness of fit of sampled bins to a distribution.

    Attributes
    ----------
    statistic : float
    dof : int
        Categories after pooling, minus 1.
    p_value : float
    n_samples : int
    pooled_bins : int
        Bins whose expected count was below the threshold, pooled into one category.
    impossible : int
        Samples in bins of probability 0 (any makes ``p_value`` 0).
    """

    statistic: float
    dof: int
    p_value: float
    n_samples: int
    pooled_bins: int
    impossible: int


def marginal_chi_square(bins: np.ndarray, p: np.ndarray, *, min_expected: float = 5.0) -> ChiSquare:
    """Test sampled bins against the marginal ``p``.

    Bins with an expected count below ``min_expected`` are pooled into one category
    (the usual validity condition of the chi-square approximation); a sample in a
    bin of probability 0 is an outright failure.

    Parameters
    ----------
    bins : ndarray of int, shape (N,)
    p : ndarray, shape (r,)
        Sums to 1.
    min_expected : float

    Returns
    -------
    result : ChiSquare
    """
    p = np.asarray(p, dtype=float)
    n = int(bins.size)
    observed = np.bincount(bins, minlength=p.size).astype(float)
    impossible = int(observed[p == 0].sum())
    expected = n * p
    small = (expected < min_expected) & (p > 0)
    big = expected >= min_expected
    obs = list(observed[big])
    exp = list(expected[big])
    if small.any():
        obs.append(observed[small].sum())
        exp.append(expected[small].sum())
    if impossible:
        return ChiSquare(math.inf, len(obs) - 1, 0.0, n, int(small.sum()), impossible)
    if len(obs) < 2:
        return ChiSquare(0.0, 0, 1.0, n, int(small.sum()), 0)
    exp_arr = np.array(exp)
    exp_arr *= sum(obs) / exp_arr.sum()  # pooling leaves the totals equal up to rounding
    res = stats.chisquare(np.array(obs), exp_arr)
    return ChiSquare(float(res.statistic), len(obs) - 1, float(res.pvalue), n, int(small.sum()), 0)
