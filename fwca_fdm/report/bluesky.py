"""Render the cross-simulator check (``fwca bluesky-check``) as markdown; no running here."""
from __future__ import annotations

#: why BlueSky and fwca's kinematic model differ, in the order they matter (docs/bluesky.md)
DIFFERENCES = (
    "**Safe-mode path following.** fwca flies L1 guidance back onto the reference line; the plugin hands "
    "safe mode to BlueSky's own route following (LNAV: direct to the active waypoint, fly-by turns at the "
    "bank limit), which after a resolution flies straight to the next waypoint instead of rejoining the "
    "line. This moves the path deviation (either way: BlueSky aims at the waypoint, not back onto the line) "
    "and the geometry of any later encounter, not the first closest approach. fwca's paths extend past "
    "their last waypoint; the exported route has one more waypoint on that extension, or BlueSky's LNAV "
    "would stop at the last one and hold the avoidance track.",
    "**Integration.** fwca integrates eq. (1) exactly (a constant-rate arc per control period, separation "
    "logged at 100 Hz); BlueSky steps heading then position with forward Euler at its step (0.05 s by "
    "default), so a turning aircraft's position leads by about half a step of heading change "
    "(omega dt / 2 = 0.015 rad at 0.6 rad/s); over a 3 s manoeuvre that is a few decimetres to a metre.",
    "**Turn dynamics.** BlueSky turns at g tan(bank) / V toward a heading set-point with an instant bank; "
    "the plugin sets the bank of |omega| and the set-point psi + omega dt, so it flies the commanded rate "
    "for the ASAS interval; the last step of each interval is clipped at the set-point.",
    "**Update timing.** The ASAS interval is set to the law's T (0.1 s, two BlueSky steps); BlueSky "
    "runs the resolution after its autopilot and before moving the aircraft, on the state at the start "
    "of the step, as fwca does at the start of each control period.",
    "**Frame.** Flown at the equator, where BlueSky's flat earth and the local north/east frame agree "
    "to 1e-8; the law sees each neighbour at BlueSky's own flat-earth offset.",
)


def _f(x: float) -> str:
    return "inf" if x == float("inf") else f"{x:.2f}"


def _yn(b: bool) -> str:
    return "NMAC" if b else "kept"


def render(summary: dict, *, settings: dict) -> str:
    """The check's markdown page.

    Parameters
    ----------
    summary : dict
        :func:`fwca_fdm.bluesky.check.summary` output.
    settings : dict
        What was flown: ``bluesky_version``, ``sim_dt_s``, ``campaign``, ``encounters``, ``chunk``,
        ``variants``.

    Returns
    -------
    text : str
    """
    s = settings
    out = ["# Cross-simulator check: BlueSky (plugin `RESO FWCA`) vs fwca's kinematic model", "",
           f"BlueSky {s['bluesky_version']} headless, step {s['sim_dt_s']} s, ASAS interval = the law's T; "
           f"fwca kinematic model (eq. 1, exact arcs). Variants: {', '.join(s['variants'])}. "
           "Min separation in m over all pairs (refined between samples); NMAC below the scenario's "
           "`[judge] nmac_m`; deviation = largest cross-track distance of any UAV from its path, m.", ""]
    rows = [r for r in summary["rows"] if r["kind"] == "scenario"]
    if rows:
        out += ["## Bundled scenarios", "",
                "| scenario | variant | min sep fwca | min sep BlueSky | diff | verdict fwca | verdict BlueSky "
                "| max dev fwca | max dev BlueSky |",
                "|---|---|---:|---:|---:|---|---|---:|---:|"]
        for r in rows:
            a, b = r["fwca"], r["bluesky"]
            diff = b["min_separation_m"] - a["min_separation_m"]
            out.append(f"| {r['scenario']} | {r['variant']} | {_f(a['min_separation_m'])} | "
                       f"{_f(b['min_separation_m'])} | {diff:+.2f} | {_yn(a['nmac'])} | {_yn(b['nmac'])} | "
                       f"{_f(a['max_deviation_m'])} | {_f(b['max_deviation_m'])} |")
        out.append("")
    out += ["## NMAC-verdict agreement", "",
            "| set / variant | runs | same verdict | rate | NMAC fwca | NMAC BlueSky |", "|---|---:|---:|---:|---:|---:|"]
    for key, a in summary["agreement"].items():
        out.append(f"| {key} | {a['runs']} | {a['agree']} | {a['agree'] / a['runs']:.3f} | {a['nmac_fwca']} | "
                   f"{a['nmac_bluesky']} |")
    if s.get("encounters"):
        out += ["", f"Encounters: the first {s['encounters']} of chunk {s['chunk']} of campaign `{s['campaign']}` "
                "(unweighted counts; the campaign's importance weights are not applied)."]
    out += ["", "## Where the NMAC verdicts disagree", ""]
    dis = summary["disagreements"]
    if dis:
        out += ["| scenario | variant | min sep fwca | min sep BlueSky | bar |", "|---|---|---:|---:|---:|"]
        out += [f"| {r['scenario']} | {r['variant']} | {_f(r['fwca']['min_separation_m'])} | "
                f"{_f(r['bluesky']['min_separation_m'])} | {r['nmac_m']:g} |" for r in dis]
    else:
        out.append("None.")
    enc = [r for r in summary["rows"] if r["kind"] == "encounter"]
    if enc:
        d = sorted(abs(r["bluesky"]["min_separation_m"] - r["fwca"]["min_separation_m"]) for r in enc)
        out += ["", f"|min sep BlueSky - fwca| over the {len(enc)} encounter runs: median {d[len(d) // 2]:.3f} m, "
                f"max {d[-1]:.3f} m."]
    out += ["", "## Why they differ", ""] + [f"- {t}" for t in DIFFERENCES] + [""]
    return "\n".join(out)
