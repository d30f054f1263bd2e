"""Markdown of the paper's section V claims, judged over families of reconstructions.

Renders the summary of :func:`fwca_fdm.experiments.claims.run_claims` (the runs and the
judging live there; the families in :mod:`fwca_fdm.scenario.families`, ``docs/claims.md``).
"""
from __future__ import annotations

import numpy as np


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f} %"


def _m(x) -> str:
    return "n/a" if x is None else f"{x:.2f}"


def claims_table_lines(summary: dict) -> list:
    """Markdown: one table per claim (variant x model rows)."""
    lines = []
    for c in summary["claims"]:
        pv = "" if c["paper_value_m"] is None else f" The paper's number: **{c['paper_value_m']:g} m**."
        lines += [f"### {c['claim']}", "", f"Criterion: {c['criterion']}.{pv}", "",
                  "| variant | model | family | members (excluded) | held | fraction held | min sep: min / p10 / "
                  "median / max (m) | > 2 R_s | below the paper's number | median max deviation (m) | failed |",
                  "|---|---|---|---:|---:|---:|---|---:|---:|---:|---:|"]
        for r in c["rows"]:
            q = r["min_separation_m"]
            lines.append(f"| `{r['variant']}` | {r['model']} | {r['family']} | {r['n_members']} ({r['n_excluded']}) | "
                         f"{r['n_held']} | {_pct(r['fraction_held'])} | {_m(q['min'])} / {_m(q['p10'])} / "
                         f"{_m(q['median'])} / {_m(q['max'])} | {_pct(r['fraction_above_nmac'])} | "
                         f"{_pct(r['fraction_below_paper_value']) if c['paper_value_m'] is not None else '-'} | "
                         f"{_m(r['median_max_deviation_m'])} | {r['n_failed']} |")
        lines.append("")
    return lines


def claims_overview_lines(summary: dict) -> list:
    """Markdown: the compact table ``claim | variant | held per model``, then the families flown."""
    models = list(dict.fromkeys(r["model"] for c in summary["claims"] for r in c["rows"]))
    lines = ["| claim | variant | " + " | ".join(f"held ({m})" for m in models) + " | "
             + " | ".join(f"median min sep ({m}, m)" for m in models) + " |",
             "|---|---|" + "---:|" * (2 * len(models))]
    families = {}
    for c in summary["claims"]:
        for v in dict.fromkeys(r["variant"] for r in c["rows"]):
            rs = {r["model"]: r for r in c["rows"] if r["variant"] == v}
            held = " | ".join(f"{rs[m]['n_held']}/{rs[m]['n_members']} ({_pct(rs[m]['fraction_held'])})"
                              if m in rs else "" for m in models)
            med = " | ".join(_m(rs[m]["min_separation_m"]["median"]) if m in rs else "" for m in models)
            lines.append(f"| {c['key']} | `{v}` | {held} | {med} |")
            for m, r in rs.items():
                families[(c["key"], m)] = r["family"]
    lines.append("")
    lines += [f"- family `{k}` / {m}: {d}" for (k, m), d in families.items()]
    return lines


def angle_curves(summary: dict, model: str, variant: str) -> tuple:
    """Two-UAV family: worst and median min separation per crossing angle.

    Returns
    -------
    angles_deg, worst_m, median_m : ndarray, shape (A,)
        NaN where no member of that angle was flown.
    """
    fam = summary["members"].get(f"two_uav/{model}")
    if fam is None:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    vals = fam["values"].get(variant, {})
    by: dict = {}
    for i, (sep, _dev, _o) in vals.items():
        by.setdefault(fam["labels"][int(i)]["angle_deg"], []).append(sep)
    angles = np.array(sorted({lab["angle_deg"] for lab in fam["labels"]}), dtype=float)
    worst = np.array([min(by[a]) if a in by else np.nan for a in angles])
    med = np.array([float(np.median(by[a])) if a in by else np.nan for a in angles])
    return angles, worst, med
