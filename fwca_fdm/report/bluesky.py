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
    "the plugin sets the bank of |omega| (bank limit and leg bank) and the set-point psi + omega dt, so "
    "each step turns by exactly omega dt, as in eq. (1); BlueSky's own turns at its bank limit are only "
    "those of its route following.",
    "**Update timing (the largest effect on the first closest approach).** The ASAS interval is the "
    "law's T (0.1 s, two BlueSky steps), but BlueSky's ASAS timer fires on every second step from the "
    "second, so the law decides on the states at 0.05, 0.15, ... s: fwca's grid shifted by T/2. Where a "
    "run's separation depends on the instant the law first sees a neighbour inside R_c^i, that phase moves "
    "it by up to a few metres in fwca's own model too (columns *fwca at T/2* and *over grid phases*).",
    "**Multi-UAV tangles.** With the printed law in ring_8, UAVs stay latched in danger mode after the "
    "collision, pairs flying on together inside R_c^o with the straight buffer command; such a tangle "
    "amplifies any small difference, so its path deviation differs widely between the simulators.",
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
                "| scenario | variant | min sep fwca | min sep BlueSky | diff | fwca at T/2 | fwca over grid phases "
                "| verdict fwca | verdict BlueSky | max dev fwca | max dev BlueSky |",
                "|---|---|---:|---:|---:|---:|---:|---|---|---:|---:|"]
        for r in rows:
            a, b = r["fwca"], r["bluesky"]
            diff = b["min_separation_m"] - a["min_separation_m"]
            ph = r["fwca_phases_min_separation_m"]
            out.append(f"| {r['scenario']} | {r['variant']} | {_f(a['min_separation_m'])} | "
                       f"{_f(b['min_separation_m'])} | {diff:+.2f} | {_f(ph[2])} | {_f(min(ph))}..{_f(max(ph))} | "
                       f"{_yn(a['nmac'])} | "
                       f"{_yn(b['nmac'])} | {_f(a['max_deviation_m'])} | {_f(b['max_deviation_m'])} |")
        out += ["", "*fwca over grid phases*: fwca's own minimum separation when its control grid starts 0, T/4, "
                "T/2 or 3T/4 later on the same approach; *fwca at T/2*: at BlueSky's phase (its ASAS timer has "
                "the law decide on the states at 0.05, 0.15, ... s). What remains of the difference there is "
                "BlueSky's Euler step."]
        out.append("")
    out += ["## NMAC-verdict agreement", "",
            "| set / variant | runs | same verdict | rate | NMAC fwca | NMAC BlueSky | fwca phase-sensitive |",
            "|---|---:|---:|---:|---:|---:|---:|"]
    for key, a in summary["agreement"].items():
        out.append(f"| {key} | {a['runs']} | {a['agree']} | {a['agree'] / a['runs']:.3f} | {a['nmac_fwca']} | "
                   f"{a['nmac_bluesky']} | {a['phase_sensitive']} |")
    out += ["", "*fwca phase-sensitive*: runs whose NMAC verdict in fwca itself changes with the phase of its "
            "control grid (the bar lies inside its range over the four phases)."]
    if s.get("encounters"):
        out += ["", f"Encounters: the first {s['encounters']} of chunk {s['chunk']} of campaign `{s['campaign']}` "
                "(unweighted counts; the campaign's importance weights are not applied)."]
    out += ["", "## Where the NMAC verdicts disagree", ""]
    dis = summary["disagreements"]
    if dis:
        out += ["| scenario | variant | min sep fwca | min sep BlueSky | bar | fwca over grid phases "
                "| fwca phase-sensitive |", "|---|---|---:|---:|---:|---:|---|"]
        out += [f"| {r['scenario']} | {r['variant']} | {_f(r['fwca']['min_separation_m'])} | "
                f"{_f(r['bluesky']['min_separation_m'])} | {r['nmac_m']:g} | "
                f"{_f(min(r['fwca_phases_min_separation_m']))}..{_f(max(r['fwca_phases_min_separation_m']))} | "
                f"{'yes' if r['phase_sensitive'] else 'no'} |" for r in dis]
    else:
        out.append("None.")
    enc = [r for r in summary["rows"] if r["kind"] == "encounter"]
    if enc:
        d = sorted(abs(r["bluesky"]["min_separation_m"] - r["fwca"]["min_separation_m"]) for r in enc)
        inside = sum(r["bluesky_within_fwca_phases"] for r in enc)
        out += ["", f"|min sep BlueSky - fwca| over the {len(enc)} encounter runs: median {d[len(d) // 2]:.3f} m, "
                f"max {d[-1]:.3f} m; BlueSky's value lies within fwca's range over the grid phases (+-1 cm) "
                f"in {inside} of them."]
    out += ["", "## Why they differ", ""] + [f"- {t}" for t in DIFFERENCES] + [""]
    return "\n".join(out)
