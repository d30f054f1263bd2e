"""`fwca bench` goals: the table is present and computed from the figures measured. No timing is asserted."""
import itertools
import json

import pytest

import fwca_fdm.bench.suite as suite
from fwca_fdm.bench.goals import GOALS, GoalStatus, campaign_part, goal_table
from fwca_fdm.cli.main import main


def _fake_results(autopilot, chunk, single, fdm_rate, kin_rate):
    return {"fdm": {"ratio": {"autopilot_over_bare": autopilot, "chunk_over_bare": chunk, "single_over_bare": single}},
            "campaign": {"fdm": {"median_runs_per_cpu_s": fdm_rate}, "kinematic": {"median_runs_per_cpu_s": kin_rate}}}


def _by_name(rows):
    return {r["goal"]: r for r in rows}


def test_goal_table_met_and_not_met_from_the_figures():
    rows = _by_name(goal_table(_fake_results(0.9, 0.69, 0.5, 14.9, 30_000.0)))
    assert set(rows) == {g.name for g in GOALS}
    assert rows["autopilot_over_bare"]["figure"] == 0.9 and rows["autopilot_over_bare"]["status"] == "met"
    assert rows["chunk_over_bare"]["status"] == "not met"  # 0.69 < 0.7
    assert rows["single_over_bare"]["status"] == "met"  # the goal itself counts as met
    assert rows["fdm_campaign_runs_per_cpu_s"]["figure"] == 14.9
    assert rows["fdm_campaign_runs_per_cpu_s"]["status"] == "not met"
    assert rows["kinematic_campaign_runs_per_cpu_s"]["status"] == "met"
    assert {r["minimum"] for r in rows.values()} == {0.85, 0.7, 0.5, 15.0, 25_000.0}


def test_goal_table_parts_not_run_are_not_measured():
    rows = _by_name(goal_table({"fdm": {"ratio": {"autopilot_over_bare": 0.5}}}))
    assert rows["autopilot_over_bare"]["status"] == GoalStatus.NOT_MET.value
    for name in ("chunk_over_bare", "single_over_bare", "fdm_campaign_runs_per_cpu_s",
                 "kinematic_campaign_runs_per_cpu_s"):
        assert rows[name]["figure"] is None and rows[name]["status"] == "not measured"


def _ticking_clock(step_s):
    counter = itertools.count()
    return lambda: next(counter) * step_s


@pytest.mark.fdm
@pytest.mark.parametrize("step_s, fdm_status, kin_status", [(1e-4, "met", "met"), (0.5, "not met", "not met")])
def test_campaign_rates_come_from_the_clock(step_s, fdm_status, kin_status):
    part = campaign_part(rounds=1, fdm_encounters=1, kinematic_encounters=10, clock=_ticking_clock(step_s))
    for model, count in (("fdm", 1), ("kinematic", 10)):
        p = part[model]
        assert p["variants"][0] == "none" and p["runs_per_round"] == count * len(p["variants"])
        # one clock reading before and one after each task: elapsed = one tick
        assert p["median_runs_per_cpu_s"] == pytest.approx(p["runs_per_round"] / step_s, rel=1e-6)
    rows = _by_name(goal_table({"campaign": part}))
    assert rows["fdm_campaign_runs_per_cpu_s"]["status"] == fdm_status
    assert rows["kinematic_campaign_runs_per_cpu_s"]["status"] == kin_status


def test_bench_json_carries_the_goal_table(capsys, monkeypatch):
    fake = _fake_results(0.86, 0.4, 0.3, 20.0, 1_000.0)
    monkeypatch.setattr(suite, "fdm_part", lambda **kw: fake["fdm"])
    monkeypatch.setattr(suite, "campaign_part", lambda **kw: fake["campaign"])
    assert main(["bench", "--json", "--parts", "fdm,campaign", "--rounds", "1"]) == 0
    res = json.loads(capsys.readouterr().out)
    rows = _by_name(res["goals"])
    assert [rows[g.name]["status"] for g in GOALS] == ["met", "not met", "not met", "met", "not met"]
    assert rows["chunk_over_bare"]["figure"] == 0.4


def test_bench_text_lists_the_goals(capsys, monkeypatch):
    monkeypatch.setattr(suite, "fdm_part", lambda **kw: {"ratio": {"autopilot_over_bare": 0.9}})
    monkeypatch.setattr(suite, "kinematic_part", lambda **kw: {"encounters_per_s_per_core": 1.0, "duration_s": 60.0})
    assert main(["bench", "--parts", "kinematic", "--kinematic-budget-s", "0.01"]) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.strip().startswith(tuple(g.name for g in GOALS))]
    assert len(lines) == len(GOALS) and all(ln.rstrip().endswith("not measured") for ln in lines)
