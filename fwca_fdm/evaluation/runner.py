"""Run scenarios and write their results (used by the CLI and the reports)."""
from __future__ import annotations

from pathlib import Path

from fwca_fdm.evaluation.acmi import write_acmi
from fwca_fdm.evaluation.metrics import (
    check_expectations,
    check_validation,
    compute_metrics,
)
from fwca_fdm.law.interface import Law
from fwca_fdm.law.registry import LAWS
from fwca_fdm.output import output_transaction
from fwca_fdm.scenario.spec import Scenario
from fwca_fdm.sim import run_scenario
from fwca_fdm.sim.result import RunResult, write_json


def run_and_measure(scenario: Scenario, model: str, variant: Law, *, progress=None):
    """Fly one scenario; return ``(result, metrics)``."""
    result = run_scenario(scenario, model, variant, progress=progress)
    return result, compute_metrics(result)


def write_run(result: RunResult, metrics: dict, out_dir: Path, *, fmt: str = "csv", acmi: bool = False,
              force: bool = False) -> Path:
    """Write time series (``csv`` or ``npz``), ``metrics.json`` and (``acmi``) ``replay.acmi`` into ``out_dir``.

    Written all at once through :func:`fwca_fdm.output.output_transaction`
    (command ``run``): files there that ``fwca run`` did not write stay.
    """
    with output_transaction(out_dir, "run", force=force) as tmp:
        if fmt == "npz":
            result.to_npz(tmp / "timeseries.npz")
        else:
            result.to_csv(tmp)
        write_json(metrics, tmp / "metrics.json")
        if acmi:
            write_acmi(result, tmp / "replay.acmi")
    return Path(out_dir)


def _fmt(x, spec: str = ".2f") -> str:
    """A number formatted, or ``n/a`` for a missing (None) or non-numeric value."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return "n/a"
    return format(x, spec)


def summary_lines(metrics: dict, scenario: Scenario | None = None) -> list:
    """A short human summary of one run; missing metrics print as ``n/a``."""
    m = metrics
    p = m.get("params") or {}
    reason = m.get("status_reason")
    lines = [f"{m.get('scenario')}  model={m.get('model')}  variant={m.get('variant')}  "
             f"status={m.get('status')}" + (f" ({reason})" if reason else "")]
    if m.get("flown_s") is not None and not m.get("completed", True):
        lines.append(f"  run stopped early after {_fmt(m['flown_s'], '.2f')} s")
    r_safe = p.get("r_safe_m")
    two_rs = f"{2 * r_safe:g}" if isinstance(r_safe, (int, float)) else "n/a"
    if m.get("min_separation_m") is not None:
        pair = m.get("min_separation_pair") or []
        nmac = (m.get("judge") or {}).get("nmac_m")
        bar = f"NMAC bar {_fmt(nmac, 'g')} m" if nmac is not None else f"2 R_s = {two_rs} m"
        verdict = "COLLISION (< NMAC bar)" if m.get("collision") else "no collision"
        lines.append(f"  min separation {_fmt(m['min_separation_m'])} m between {' and '.join(pair) or 'n/a'} "
                     f"at t = {_fmt(m.get('time_of_min_separation_s'))} s  [{bar}] -> {verdict}")
        if m.get("collision"):
            lines.append(f"  time below 2 R_s: {_fmt(m.get('time_below_2rs_s'))} s")
    else:
        lines.append("  min separation n/a")
    lines.append(f"  R_c bound eq. (21): {_fmt(m.get('r_c_bound_m'))} m; flying R_c^i = "
                 f"{_fmt(p.get('r_conflict_in_m'), 'g')} m, R_c^o = {_fmt(p.get('r_conflict_out_m'), 'g')} m")
    for uid, u in (m.get("uav") or {}).items():
        sat = u.get("saturation_fraction")
        line = (f"  {uid}: danger {_fmt(u.get('danger_time_s'), '.1f')} s, {u.get('mode_switches', 'n/a')} switches, "
                f"saturated {_fmt(100 * sat if isinstance(sat, (int, float)) else None, '.0f')} %, "
                f"max deviation {_fmt(u.get('max_deviation_m'), '.1f')} m, "
                f"extra path {_fmt(u.get('extra_path_length_m'), '.1f')} m")
        if "max_bank_deg" in u:
            line += (f", bank max {_fmt(u.get('max_bank_deg'), '.0f')} deg, "
                     f"alt dev {_fmt(u.get('altitude_dev_max_m'), '.1f')} m, "
                     f"speed dev {_fmt(u.get('airspeed_dev_max_mps'), '.1f')} m/s")
        lines.append(line)
    if scenario is not None:
        key = (m.get("variant"), m.get("model"))
        if key in scenario.regression:
            failures = check_expectations(m, scenario.regression[key])
            lines.append("  regression pins: " + ("all pass" if not failures else "; ".join(failures)))
        law = LAWS.get(m.get("variant"))
        if m.get("uav"):
            for c in check_validation(m, scenario.validation, scenario.params.omega_max_rps,
                                      avoidance=getattr(law, "avoidance", True)):
                verdict = "holds" if c["holds"] else ("not measured" if c["holds"] is None else "DOES NOT HOLD")
                lines.append(f"  validation {c['check']} ({c['source']}): {verdict} — {c['criterion']}; "
                             f"measured {c['measured']}")
    return lines
