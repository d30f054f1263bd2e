"""Conditional probability tables of a network: counts plus a Dirichlet prior, normalised.

Shared by the fast sampler, its slow reference and the validation, so all three
draw from exactly the same numbers.
"""
from __future__ import annotations

from enum import Enum

import numpy as np

from fwca_fdm.errors import InputError
from fwca_fdm.scenario.encounter_model.reader import EncounterModel, Network


class DirichletPrior(Enum):
    """Pseudo-counts added to every cell of a count table before normalising."""

    #: none: the distribution is the normalised counts (a configuration never seen
    #: in the data has no distribution; drawing from it is an error)
    NONE = "none"
    #: the "BDe" prior of the model's authors, 1 / (r_i q_i) per cell: a
    #: configuration never seen draws uniformly; others move by < 1 count in total
    BDE = "bde"
    #: one pseudo-count per cell (the constant prior of the authors' ``em_sample.m``):
    #: smooths sparsely counted configurations noticeably
    ONE = "one"

    def pseudo_count(self, r: int, q: int) -> float:
        """Pseudo-count of one cell of a table with ``r`` bins and ``q`` configurations."""
        return {DirichletPrior.NONE: 0.0, DirichletPrior.BDE: 1.0 / (r * q), DirichletPrior.ONE: 1.0}[self]


def probabilities(network: Network, i: int, prior: DirichletPrior) -> np.ndarray:
    """P(bin | parent configuration) of variable ``i``.

    Parameters
    ----------
    network : Network
    i : int
        Variable with a count block.
    prior : DirichletPrior

    Returns
    -------
    p : ndarray, shape (q_i, r_i)
        Rows sum to 1; a row without counts under ``DirichletPrior.NONE`` is NaN.
    """
    counts = network.counts[i].astype(float)
    q, r = counts.shape
    alpha = counts + prior.pseudo_count(r, q)
    total = alpha.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, alpha / total, np.nan)


def cumulative(p: np.ndarray) -> np.ndarray:
    """Row-wise cumulative probabilities whose last column is exactly 1 (NaN rows stay NaN).

    A uniform draw ``u`` in [0, 1) selects the bin ``#{k : u >= c_k}``; a bin of
    probability 0 is never selected.
    """
    c = np.cumsum(p, axis=1)
    c[:, -1] = np.where(np.isnan(c[:, -1]), np.nan, 1.0)
    return c


class Tables:
    """Cumulative tables of both networks of a model under one prior.

    Parameters
    ----------
    model : EncounterModel
    prior : DirichletPrior

    Attributes
    ----------
    initial, transition : tuple of (ndarray, shape (q_i, r_i)) or None
        Cumulative tables per variable (None where the network has no block).
    """

    def __init__(self, model: EncounterModel, prior: DirichletPrior):
        self.model = model
        self.prior = prior
        self.initial = tuple(None if c is None else cumulative(probabilities(model.initial, i, prior))
                             for i, c in enumerate(model.initial.counts))
        self.transition = tuple(None if c is None else cumulative(probabilities(model.transition, i, prior))
                                for i, c in enumerate(model.transition.counts))

    def unseen(self, network_name: str, label: str, config: int) -> InputError:
        """The error for a draw from a parent configuration without counts (prior ``none``)."""
        section = "N_initial" if network_name == "initial" else "N_transition"
        return InputError(f"variable '{label}': parent configuration {config} has no counts, so it has no "
                          "distribution without a prior (use the BDe prior)", key=section, file=self.model.path)
