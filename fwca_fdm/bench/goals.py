"""Speed goals of ``fwca bench`` (issue 18) and the campaign-rate measurement they need.

:func:`campaign_part` times the bundled pairwise campaign's own task
(:func:`fwca_fdm.campaign.tasks.run_task`: sampling, scenarios, flying every
variant with its nominal twin, records; shards are not written) in this
process, in CPU time, over rounds, for the FDM and the kinematic model.
:func:`goal_table` reads the figures a run measured (ratios of medians of
the ``fdm`` part, median rates of the ``campaign`` part) and says for each
goal whether it is met; a goal whose part did not run is "not measured".
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from enum import Enum

#: Campaign timed by :func:`campaign_part` (bundled).
CAMPAIGN = "pairwise"
#: Encounters per round (one chunk of the campaign; every configured variant plus ``none`` flies on them).
FDM_CAMPAIGN_ENCOUNTERS = 4
KINEMATIC_CAMPAIGN_ENCOUNTERS = 2000


class GoalStatus(Enum):
    """Whether a measured figure reaches its goal."""

    MET = "met"
    NOT_MET = "not met"
    NOT_MEASURED = "not measured"


@dataclass(frozen=True)
class Goal:
    """One speed goal: ``figure >= minimum``.

    Parameters
    ----------
    name : str
        Key in the goal table.
    part : str
        ``fwca bench`` part that measures the figure.
    path : tuple of str
        Keys leading to the figure in that part's result.
    minimum : float
        Goal, in ``unit``.
    unit : str
    description : str
    """

    name: str
    part: str
    path: tuple
    minimum: float
    unit: str
    description: str


GOALS: tuple = (
    Goal("autopilot_over_bare", "fdm", ("ratio", "autopilot_over_bare"), 0.85, "ratio of medians",
         "airframe with the in-FDM autopilot / bare airframe, aircraft-steps per CPU second"),
    Goal("chunk_over_bare", "fdm", ("ratio", "chunk_over_bare"), 0.7, "ratio of medians",
         "lockstep chunk of two-UAV FDM encounters / bare airframe, aircraft-steps per CPU second"),
    Goal("single_over_bare", "fdm", ("ratio", "single_over_bare"), 0.5, "ratio of medians",
         "one scenario through the Simulator / bare airframe, aircraft-steps per CPU second"),
    Goal("fdm_campaign_runs_per_cpu_s", "campaign", ("fdm", "median_runs_per_cpu_s"), 15.0,
         "encounter-runs per CPU second",
         f"FDM encounter-runs (encounter x variant, nominal included) per CPU second, bundled {CAMPAIGN} campaign"),
    Goal("kinematic_campaign_runs_per_cpu_s", "campaign", ("kinematic", "median_runs_per_cpu_s"), 25_000.0,
         "encounter-runs per CPU second",
         f"kinematic encounter-runs per CPU second, bundled {CAMPAIGN} campaign"),
)


def _figure(results: dict, goal: Goal):
    node = results.get(goal.part)
    for key in goal.path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return None if node is None else float(node)


def goal_table(results: dict) -> list:
    """Every goal with the figure ``results`` hold for it and whether it is met.

    Parameters
    ----------
    results : dict
        :func:`fwca_fdm.bench.suite.run_suite` output (parts keyed by name).

    Returns
    -------
    rows : list of dict
        ``goal, description, figure, minimum, unit, status`` (status a
        :class:`GoalStatus` value; figure ``None`` when not measured).
    """
    rows = []
    for g in GOALS:
        fig = _figure(results, g)
        status = GoalStatus.NOT_MEASURED if fig is None else (
            GoalStatus.MET if fig >= g.minimum else GoalStatus.NOT_MET)
        rows.append({"goal": g.name, "description": g.description, "figure": fig, "minimum": g.minimum,
                     "unit": g.unit, "status": status.value})
    return rows


def _time_task(task, clock) -> float:
    from fwca_fdm.campaign.tasks import run_task

    c0 = clock()
    cols = run_task(task)
    elapsed = clock() - c0
    return len(cols["encounter"]) / elapsed


def campaign_part(*, rounds: int, fdm_encounters: int = FDM_CAMPAIGN_ENCOUNTERS,
                  kinematic_encounters: int = KINEMATIC_CAMPAIGN_ENCOUNTERS, clock=time.process_time,
                  progress=None) -> dict:
    """Encounter-runs per CPU second of the bundled campaign's task, FDM and kinematic, interleaved rounds.

    Parameters
    ----------
    rounds : int
    fdm_encounters, kinematic_encounters : int
        The first encounters of the campaign's chunk 0 flown per round.
    clock : callable, s
        CPU clock of this process.

    Returns
    -------
    part : dict
        Per model: encounters, variants, runs per round, samples and their median.
    """
    from fwca_fdm.campaign.config import load_campaign
    from fwca_fdm.campaign.tasks import ChunkTask

    tasks = {}
    for model, count in (("fdm", fdm_encounters), ("kinematic", kinematic_encounters)):
        cfg = load_campaign(CAMPAIGN, {"models": [model]})
        tasks[model] = (cfg, ChunkTask(cfg, 0, min(count, cfg.chunk_size(0))))
    samples = {m: [] for m in tasks}
    for r in range(rounds):
        for model, (_, task) in tasks.items():
            samples[model].append(_time_task(task, clock))
        if progress is not None:
            progress("campaign", r + 1, rounds)
    out = {"campaign": CAMPAIGN, "rounds": rounds,
           "unit": "encounter-runs (encounter x variant, nominal included) per CPU second of this process; "
                   "sampling, scenarios, flying and records of one chunk (shards not written)"}
    for model, (cfg, task) in tasks.items():
        out[model] = {"encounters": task.count, "variants": list(cfg.variants),
                      "runs_per_round": task.count * len(cfg.variants),
                      "samples": [round(x, 2) for x in samples[model]],
                      "median_runs_per_cpu_s": round(statistics.median(samples[model]), 2)}
    return out
