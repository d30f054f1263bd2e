"""Two-UAV encounter sweep: ``sweep.md``, ``sweep.json`` and heat maps of what
:func:`fwca_fdm.experiments.sweep.fly_sweep` flew."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fwca_fdm.output import output_transaction
from fwca_fdm.report import plots
from fwca_fdm.sim.result import write_json


def value_grid(cells: list, angles, offsets, variant: str, model: str, ratio: float) -> np.ndarray:
    """Minimum separation, m, shape (A, O); NaN where missing."""
    idx_a = {float(a): i for i, a in enumerate(angles)}
    idx_o = {float(o): j for j, o in enumerate(offsets)}
    out = np.full((len(angles), len(offsets)), np.nan)
    for c in cells:
        if c["variant"] == variant and c["model"] == model and c["speed_ratio"] == ratio \
                and c["min_separation_m"] is not None:
            out[idx_a[c["angle_deg"]], idx_o[c["offset_m"]]] = c["min_separation_m"]
    return out


def sweep_markdown(table: list, figures: list, settings: dict) -> str:
    """Text of ``sweep.md``."""
    s = settings
    lines = ["# Two-UAV encounter sweep", "",
             f"Encounter angles {', '.join(f'{a:g}' for a in s['angles_deg'])} deg (0 = same heading, 180 = "
             f"head-on); offsets {', '.join(f'{o:g}' for o in s['offsets_m'])} m (signed miss distance at the "
             f"nominal closest approach); speed ratios {', '.join(f'{r:g}' for r in s['speed_ratios'])}. "
             f"Collision = minimum separation below the NMAC bar {s['two_rs_m']:g} m (default 2 R_s, the same for "
             "every variant). UAVs start at least "
             f"R_d + 100 m apart and at least 500 m from the crossing; each run lasts until 40 s after the "
             "nominal closest approach. Cells without relative motion (angle 0, ratio 1) are skipped.", "",
             f"Models: {', '.join(s['models'])}. Variants: {', '.join(f'`{v}`' for v in s['variants'])}.", "",
             "## Where each variant fails", "",
             "| variant | model | speed ratio | cells | collisions | fraction | worst cell (angle, offset: min sep) "
             "| angles with a collision (deg) | failed runs |",
             "|---|---|---:|---:|---:|---:|---|---|---:|"]
    for r in table:
        w = r["worst"]
        worst = "n/a" if w is None else f"{w['angle_deg']:g} deg, {w['offset_m']:g} m: {w['min_separation_m']:.2f} m"
        frac = "n/a" if r["collision_fraction"] is None else f"{100 * r['collision_fraction']:.0f} %"
        lines.append(f"| `{r['variant']}` | {r['model']} | {r['speed_ratio']:g} | {r['n_cells']} | "
                     f"{r['n_collision']} | {frac} | {worst} | {r['collision_angles'] or '-'} | {r['n_failed']} |")
    lines += ["", "## Heat maps of minimum separation", ""]
    lines += [f"![{cap}]({name})\n" for cap, name in figures]
    return "\n".join(lines).rstrip() + "\n"


def write_sweep(out: Path, summary: dict, *, force: bool = False) -> Path:
    """Write ``sweep.md``, ``sweep.json`` and heat maps of ``summary`` into ``out`` all at once.

    ``out`` follows the output contract (:mod:`fwca_fdm.output`, command ``sweep``).
    """
    settings, table, cells = summary["settings"], summary["table"], summary["cells"]
    angles, offsets = np.asarray(settings["angles_deg"]), np.asarray(settings["offsets_m"])
    ratios = settings["speed_ratios"]
    variants, models, two_rs = settings["variants"], settings["models"], settings["two_rs_m"]
    with output_transaction(out, "sweep", force=force) as tmp:
        figures = []
        for v in variants:
            for r in ratios:
                vals = {m: value_grid(cells, angles, offsets, v, m, r) for m in models}
                panels = [(f"{m}: min separation", vals[m], False) for m in models]
                if "kinematic" in vals and "fdm" in vals:
                    panels.append(("FDM - kinematic", vals["fdm"] - vals["kinematic"], True))
                name = f"heatmap_{v}_r{r:g}.png"
                plots.plot_heatmaps(angles, offsets, panels, tmp / name, two_rs_m=two_rs,
                                    title=f"{v}, speed ratio {r:g}")
                figures.append((f"{v}, speed ratio {r:g}", name))
        (tmp / "sweep.md").write_text(sweep_markdown(table, figures, settings), encoding="utf-8")
        write_json(summary, tmp / "sweep.json")
    return Path(out) / "sweep.md"
