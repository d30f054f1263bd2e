"""Plan, run and resume a campaign; write ``summary.json``, ``timings.json`` and the report.

The results are a pure function of the configuration: chunk ``i`` is drawn
from ``(seed, i)``, shards already on disk are reused, and with
``until_rel_ci`` the stopping point is the first chunk count (in chunk order)
whose statistics meet the target, whatever order the executor finished the
chunks in. Wall-clock figures go to ``timings.json`` only.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwca_fdm.campaign import report
from fwca_fdm.campaign.config import CampaignConfig
from fwca_fdm.campaign.executors import PoolExecutor, make_executor
from fwca_fdm.campaign.stats import meets_rel_ci, rel_half_widths, summarise
from fwca_fdm.campaign.store import CampaignStore, ShardState, atomic_write_json
from fwca_fdm.campaign.tasks import COLUMNS, plan, timed_task
from fwca_fdm.errors import InputError

#: --until-rel-ci range
REL_CI_RANGE = (0.001, 1.0)


def _concat(parts: list) -> dict:
    return {c: np.concatenate([p[c] for p in parts]) for c in COLUMNS} if parts else {}


def run_campaign(config: CampaignConfig, out: Path, *, executor=None, until_rel_ci: float | None = None,
                 force: bool = False, progress: bool = True, write_report: bool = True) -> dict:
    """Run (or resume) a campaign into ``out``.

    Parameters
    ----------
    config : CampaignConfig
    out : Path
        Campaign folder (see :mod:`fwca_fdm.campaign.store`).
    executor : PoolExecutor or DaskExecutor or None
        Default: a pool on all cores.
    until_rel_ci : float or None
        Stop at the first chunk count where every variant's RR CI half-width
        over RR is at most this (or at the cap).
    force : bool
    progress : bool
        tqdm bar on stderr.
    write_report : bool

    Returns
    -------
    summary : dict
        The content of ``summary.json``.
    """
    if until_rel_ci is not None and not REL_CI_RANGE[0] <= until_rel_ci <= REL_CI_RANGE[1]:
        raise InputError(f"must be in [{REL_CI_RANGE[0]:g}, {REL_CI_RANGE[1]:g}], got {until_rel_ci}",
                         key="until-rel-ci")
    executor = executor if executor is not None else make_executor()
    executor.preflight()  # an unreachable scheduler is refused before --out is created
    store = CampaignStore.open(Path(out), config, force=force)
    try:
        return _run(config, store, executor, until_rel_ci, progress, write_report)
    finally:
        store.close()


def _reusable(config: CampaignConfig, store: CampaignStore, tasks) -> dict:
    """The records of every good shard; a damaged, foreign or non-file one is set aside, one line each."""
    results = {}
    for t in tasks:
        state, detail, columns = store.check_shard(t)
        if state is ShardState.GOOD:
            results[t.index] = columns
        elif state in (ShardState.DAMAGED, ShardState.FOREIGN, ShardState.NOT_A_FILE):
            dest = store.set_aside(t)
            print(f"fwca campaign {config.name}: chunk {t.index}: shard is {state.value} ({detail}); "
                  f"set aside as {dest.relative_to(store.root)}, flying the chunk again", file=sys.stderr)
    return results


def _run(config, store, executor, until_rel_ci, progress, write_report) -> dict:
    out = store.root
    tasks = plan(config)
    results = _reusable(config, store, tasks)
    done = set(results)
    todo = [t for t in tasks if t.index not in done]
    timing = {"chunks_run": 0, "cpu_s": 0.0, "task_wall_s": 0.0}
    t_start = time.perf_counter()
    bar = tqdm(total=len(tasks), initial=len(done), unit="chunk", desc=f"campaign {config.name}",
               file=sys.stderr, disable=not progress, leave=False)
    prefix = 0
    met = False
    flown: set = set()

    def advance() -> bool:
        """Grow the contiguous prefix of finished chunks; True once the target is met."""
        nonlocal prefix
        while prefix < len(tasks) and tasks[prefix].index in done:
            prefix += 1
            if until_rel_ci is not None and _prefix_meets(store, tasks[:prefix], results, config, until_rel_ci):
                return True
        return False

    try:
        if until_rel_ci is not None:
            met = advance()
        if not met and todo:
            for task, (cols, cpu_s, wall_s) in executor.run(timed_task, todo):
                store.write_shard(task, cols)
                results[task.index] = cols
                flown.add(task.index)
                done.add(task.index)
                timing["chunks_run"] += 1
                timing["cpu_s"] += cpu_s
                timing["task_wall_s"] += wall_s
                bar.update(1)
                if until_rel_ci is not None and advance():
                    met = True
                    break
    finally:
        bar.close()
    used = tasks[:prefix] if until_rel_ci is not None else tasks
    if until_rel_ci is None:
        prefix = len(tasks)
    columns = _load(store, used, results)
    stats = summarise(columns, config.models, config.variants, resamples=config.resamples, seed=config.seed,
                      nmac_m=config.judge.nmac_m)
    summary = {"campaign": config.name, "encounters": int(sum(t.count for t in used)), "seed": config.seed,
               "complete": bool(met or (until_rel_ci is None)), "results": stats}
    atomic_write_json(out / "summary.json", summary)
    wall = time.perf_counter() - t_start
    n_runs = sum(t.count for t in tasks if t.index in flown) * len(config.variants) * len(config.models)
    atomic_write_json(out / "timings.json", {
        "executor": repr(executor), "wall_s": round(wall, 3), "chunks_run": timing["chunks_run"],
        "chunks_reused": sum(1 for t in used if t.index not in flown),
        "cpu_s": round(timing["cpu_s"], 3), "task_wall_s": round(timing["task_wall_s"], 3),
        "runs_flown": int(n_runs),
        "encounter_runs_per_cpu_s": round(n_runs / timing["cpu_s"], 1) if timing["cpu_s"] > 0 else None,
    })
    if write_report:
        report.write_report(out, config, columns, summary)
    return summary


def _load(store: CampaignStore, tasks, results: dict) -> dict:
    missing = [t for t in tasks if t.index not in results]
    from_disk = store.read(missing) if missing else {}
    parts = []
    disk_chunks = from_disk.get("chunk") if from_disk else None
    for t in tasks:
        if t.index in results:
            parts.append(results[t.index])
        else:
            sel = disk_chunks == t.index
            parts.append({c: from_disk[c][sel] for c in COLUMNS})
    return _concat(parts)


def _prefix_meets(store, tasks, results, config, target) -> bool:
    """Do the first chunks meet the relative-CI target? (delta method first, then the bootstrap)."""
    columns = _load(store, tasks, results)
    for t in tasks:  # keep what was read so the next check does not read it again
        if t.index not in results:
            sel = columns["chunk"] == t.index
            results[t.index] = {c: columns[c][sel] for c in COLUMNS}
    cheap = rel_half_widths(columns, config.models, config.variants)
    if not cheap or any(not (h <= target) for h in cheap.values()):
        return False
    stats = summarise(columns, config.models, config.variants, resamples=config.resamples, seed=config.seed)
    return meets_rel_ci(stats, target)


__all__ = ["REL_CI_RANGE", "PoolExecutor", "run_campaign"]
