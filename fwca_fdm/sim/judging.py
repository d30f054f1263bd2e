"""The one judging point: a separation minimum and a model outcome -> the run's verdict.

Every path judges here with the scenario's (or a campaign's) ``[judge]``
(:class:`~fwca_fdm.scenario.judge.Judge`), never with the law's own, possibly
variant-inflated, ``r_safe_m``: a law that flies a larger R_s is held to the same bar.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwca_fdm.scenario.judge import Judge
from fwca_fdm.scenario.spec import Scenario
from fwca_fdm.sim.outcome import Outcome


def judge_of(scenario: Scenario) -> Judge:
    """The scenario's ``[judge]``, or the defaults of its (not the variant's) parameters."""
    return scenario.judge if scenario.judge is not None else Judge.for_params(scenario.params)


@dataclass(frozen=True)
class Verdict:
    """How one run is judged.

    Attributes
    ----------
    outcome : Outcome
        The model failure if the model failed, else ``LOSS_OF_SEPARATION`` on an NMAC, else ``OK``.
    nmac : bool
        Minimum separation below ``judge.nmac_m``.
    well_clear_lost : bool
        Minimum separation below ``judge.well_clear_m``.
    """

    outcome: Outcome
    nmac: bool
    well_clear_lost: bool


def below_nmac(separation_m, judge: Judge):
    """``separation_m < judge.nmac_m`` (any shape; NaN is never below)."""
    return np.asarray(separation_m) < judge.nmac_m


def judge_separations(min_separation_m, judge: Judge) -> tuple:
    """NMAC and loss-of-well-clear flags of many runs (a batch's encounter rows).

    Parameters
    ----------
    min_separation_m : ndarray, m, shape (E,)
    judge : Judge
        The scenarios' or the campaign's ``[judge]``.

    Returns
    -------
    nmac, well_clear_lost : ndarray of bool, shape (E,)
    """
    sep = np.asarray(min_separation_m, dtype=float)
    return sep < judge.nmac_m, sep < judge.well_clear_m


def judge_run(min_separation_m: float, judge: Judge, failure: Outcome | None = None) -> Verdict:
    """The verdict of one run.

    Parameters
    ----------
    min_separation_m : float, m
        Over all pairs and the whole flight (``inf`` without a pair).
    judge : Judge
    failure : Outcome or None
        The model's failure, if it failed.
    """
    nmac, lost = (bool(x) for x in judge_separations(min_separation_m, judge))
    if failure is not None and failure.failed:
        outcome = failure
    else:
        outcome = Outcome.LOSS_OF_SEPARATION if nmac else Outcome.OK
    return Verdict(outcome, nmac, lost)
