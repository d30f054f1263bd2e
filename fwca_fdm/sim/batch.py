"""Run a batch of scenarios and summarise each run in plain arrays.

This is the unit of work of a campaign chunk. :func:`run_batch` is the
contract; :func:`run_batch_reference` flies every scenario on its own through
:class:`~fwca_fdm.sim.base.Simulator` and is the truth that faster
implementations (vectorised kinematic chunks, lockstep FDM) are tested against.
Judging (NMAC, loss of well clear) is not done here: it is a threshold on
``min_separation_m`` applied by :mod:`fwca_fdm.scenario.judge` users.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from fwca_fdm.law.interface import Law
from fwca_fdm.scenario.spec import Scenario
from fwca_fdm.sim import batch_kinematic
from fwca_fdm.sim.flown import flown_params
from fwca_fdm.sim.guidance import cross_track_distance
from fwca_fdm.sim.lockstep_fdm import lockstep_compatible, run_lockstep_fdm
from fwca_fdm.sim.outcome import Outcome
from fwca_fdm.sim.registry import run_scenario
from fwca_fdm.sim.result import RunResult
from fwca_fdm.sim.separation import refine_minimum


@dataclass(frozen=True)
class BatchResult:
    """Summary of E runs, one entry per scenario, in input order.

    Attributes
    ----------
    min_separation_m : ndarray, m, shape (E,)
        Minimum horizontal separation over all pairs and the whole flight,
        refined between log samples (``inf`` for a single UAV).
    time_of_min_separation_s : ndarray, s, shape (E,)
    min_pair : ndarray of int, shape (E, 2)
        UAV indices (i < j) of that minimum; ``-1`` when there is no pair.
    outcome : ndarray of Outcome, shape (E,)
        ``Outcome.OK`` or the model failure; never ``LOSS_OF_SEPARATION``
        (that is a judgement, not a simulation outcome).
    reason : ndarray of str, shape (E,)
        Failure reason, ``""`` when OK.
    flown_s : ndarray, s, shape (E,)
    danger_time_s : ndarray, s, shape (E,)
        Time in danger mode, summed over the UAVs.
    max_deviation_m : ndarray, m, shape (E,)
        Largest cross-track distance of any UAV from its reference path.
    """

    min_separation_m: np.ndarray
    time_of_min_separation_s: np.ndarray
    min_pair: np.ndarray
    outcome: np.ndarray
    reason: np.ndarray
    flown_s: np.ndarray
    danger_time_s: np.ndarray
    max_deviation_m: np.ndarray

    def __len__(self) -> int:
        return len(self.min_separation_m)


def summarise_run(res: RunResult) -> dict:
    """The :class:`BatchResult` fields of one run (scalars)."""
    n = res.n
    best = (np.inf, np.nan, (-1, -1))
    if n >= 2 and len(res.t_s) > 0:
        sep = res.separations_m()
        for i in range(n):
            for j in range(i + 1, n):
                d, t = refine_minimum(res.t_s, res.pos_m[:, i] - res.pos_m[:, j], int(np.argmin(sep[:, i, j])))
                if d < best[0]:
                    best = (d, t, (i, j))
    dev = max((float(cross_track_distance(res.pos_m[:, i], res.paths[i]).max()) for i in range(n)), default=0.0)
    failure = res.failure
    return {
        "min_separation_m": float(best[0]),
        "time_of_min_separation_s": float(best[1]),
        "min_pair": best[2],
        "outcome": failure if failure is not None else Outcome.OK,
        "reason": res.failure_reason if failure is not None else "",
        "flown_s": float(res.t_s[-1]) if len(res.t_s) else 0.0,
        "danger_time_s": float(res.danger.sum() * res.params.control_period_s),
        "max_deviation_m": dev,
    }


def stack_summaries(rows: Sequence[dict]) -> BatchResult:
    """Stack :func:`summarise_run` dicts into a :class:`BatchResult`."""
    def col(key, dtype):
        return np.array([r[key] for r in rows], dtype=dtype)

    return BatchResult(
        min_separation_m=col("min_separation_m", float),
        time_of_min_separation_s=col("time_of_min_separation_s", float),
        min_pair=np.array([r["min_pair"] for r in rows], dtype=int).reshape(len(rows), 2),
        outcome=col("outcome", object),
        reason=col("reason", object),
        flown_s=col("flown_s", float),
        danger_time_s=col("danger_time_s", float),
        max_deviation_m=col("max_deviation_m", float),
    )


def run_batch_reference(scenarios: Sequence[Scenario], model: str, variant: Law) -> BatchResult:
    """Fly every scenario on its own (the reference implementation)."""
    return stack_summaries([summarise_run(run_scenario(sc, model, variant)) for sc in scenarios])


def _fields_to_result(fields: dict) -> BatchResult:
    return BatchResult(**{k: fields[k] for k in BatchResult.__dataclass_fields__})


def _concat_in_order(parts: list, e: int) -> BatchResult:
    """Reassemble ``[(indices, BatchResult), ...]`` into input order."""
    out = {}
    for name in BatchResult.__dataclass_fields__:
        first = getattr(parts[0][1], name)
        arr = np.empty((e,) + first.shape[1:], dtype=first.dtype)
        for idx, res in parts:
            arr[idx] = getattr(res, name)
        out[name] = arr
    return BatchResult(**out)


def run_batch(scenarios: Sequence[Scenario], model: str, variant: Law) -> BatchResult:
    """Fly a batch of scenarios with one model and one variant.

    Parameters
    ----------
    scenarios : sequence of Scenario
        E scenarios; faster implementations may require equal UAV count,
        parameters and duration and fall back to the reference otherwise.
    model : str
        One of :data:`fwca_fdm.sim.registry.MODELS`.
    variant : Law
        A variant of the paper's law or a baseline (:func:`fwca_fdm.law.registry.get_law`).

    Returns
    -------
    BatchResult

    Notes
    -----
    Model ``"kinematic"``: scenarios with perfect comms are grouped by UAV
    count, parameters, duration and L1 look-ahead, and every group flies as one
    vectorised chunk (:mod:`fwca_fdm.sim.batch_kinematic`), with the paper's
    law and with any other law of the interface (the baselines, consulted for
    every encounter every period); the rest fly on the reference. Model
    ``"fdm"`` flies compatible chunks in lockstep; every other case uses the
    reference.
    """
    scenarios = list(scenarios)
    if model == "fdm" and lockstep_compatible(scenarios, variant):
        return stack_summaries(run_lockstep_fdm(scenarios, variant))
    if model != "kinematic" or not scenarios or not batch_kinematic.supports_law(variant):
        return run_batch_reference(scenarios, model, variant)
    groups: dict = {}
    rest = []
    for idx, sc in enumerate(scenarios):
        if batch_kinematic.supports(sc):
            groups.setdefault(batch_kinematic.homogeneity_key(sc), []).append(idx)
        else:
            rest.append(idx)
    parts = []
    for idx in groups.values():
        first = scenarios[idx[0]]
        chunk = batch_kinematic.KinematicChunk.from_scenarios([scenarios[i] for i in idx])
        parts.append((np.array(idx), _fields_to_result(batch_kinematic.fly_chunk(
            chunk, flown_params(first, variant), variant, first.duration_s, first.guidance.l1_m,
            params_flown=True))))
    if rest:
        parts.append((np.array(rest), run_batch_reference([scenarios[i] for i in rest], model, variant)))
    return _concat_in_order(parts, len(scenarios))
