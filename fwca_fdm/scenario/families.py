"""Generated encounter families: the sweep's two-UAV cell and the claims' two- and three-UAV families.

Each generator returns scenario dicts for :func:`fwca_fdm.scenario.parse.parse_scenario`.
The claims' families (``docs/claims.md``): the paper gives no coordinates for Fig. 4 and
Fig. 5, so each claim is judged over a documented family of reconstructions.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwca_fdm.law.params import LawParams


def encounter_geometry(angle_deg: float, offset_m: float, speed_ratio: float, params: LawParams, *,
                       approach_m: float = 500.0, start_margin_m: float = 100.0):
    """Start states of a two-UAV encounter.

    Parameters
    ----------
    angle_deg : float, deg
        Heading of B relative to A.
    offset_m : float, m
        Signed miss distance at the nominal closest approach.
    speed_ratio : float
        V_B / V_A.
    params : LawParams
    approach_m : float, m
        Minimum distance of A from the crossing at the start.
    start_margin_m : float, m
        Start separation is at least R_d + this.

    Returns
    -------
    geometry : dict or None
        ``pos_a, pos_b`` (m, [north, east]), ``psi_b_rad``, ``v_a, v_b`` (m/s),
        ``t_c_s``; None when there is no encounter (zero relative velocity).
    """
    v_a = params.speed_mps
    v_b = v_a * speed_ratio
    psi_b = math.radians(angle_deg)
    ua = np.array([1.0, 0.0])
    ub = np.array([math.cos(psi_b), math.sin(psi_b)])
    v_rel = v_b * ub - v_a * ua
    speed_rel = float(np.linalg.norm(v_rel))
    if speed_rel < 1e-6:
        return None
    normal = np.array([-v_rel[1], v_rel[0]]) / speed_rel
    t_c = max(approach_m / v_a, (params.r_detect_m + start_margin_m + abs(offset_m)) / speed_rel)
    cpa_b = offset_m * normal
    return {"pos_a": -v_a * t_c * ua, "pos_b": cpa_b - v_b * t_c * ub, "psi_b_rad": psi_b,
            "v_a": v_a, "v_b": v_b, "t_c_s": t_c, "dir_a": ua, "dir_b": ub}


def encounter_dict(angle_deg: float, offset_m: float, speed_ratio: float = 1.0, *,
                   params: LawParams | None = None, recovery_s: float = 40.0) -> dict | None:
    """Scenario dict (for :func:`~fwca_fdm.scenario.parse.parse_scenario`) of one encounter, or None."""
    params = LawParams() if params is None else params
    g = encounter_geometry(angle_deg, offset_m, speed_ratio, params)
    if g is None:
        return None
    duration = g["t_c_s"] + recovery_s
    uavs = []
    for uid, pos, d, v, psi in (("A", g["pos_a"], g["dir_a"], g["v_a"], 0.0),
                                ("B", g["pos_b"], g["dir_b"], g["v_b"], g["psi_b_rad"])):
        end = pos + d * v * (duration + 200.0 / v)
        uavs.append({"id": uid, "position_m": [float(pos[0]), float(pos[1])], "heading_deg": math.degrees(psi),
                     "altitude_m": 100.0, "speed_mps": float(v),
                     "path_m": [[float(pos[0]), float(pos[1])], [float(end[0]), float(end[1])]]})
    return {"name": f"sweep_a{angle_deg:g}_o{offset_m:g}_r{speed_ratio:g}",
            "description": f"sweep cell: angle {angle_deg:g} deg, offset {offset_m:g} m, speed ratio {speed_ratio:g}",
            "duration_s": float(round(duration, 1)),
            "params": {f: getattr(params, f) for f in ("speed_mps", "omega_max_rps", "r_safe_m", "r_detect_m",
                                                       "r_conflict_in_m", "r_conflict_out_m", "control_period_s")},
            "uav": uavs}


THREE_UAV_SEED = 20240
#: three-UAV perturbations (uniform): bearing of B and C from their symmetric places (deg),
#: arrival-time spread of B and C relative to A (s), lateral offset of every path from the common point (m)
THREE_UAV_BEARING_DEG, THREE_UAV_SPREAD_S, THREE_UAV_LATERAL_M = 30.0, 2.0, 10.0
THREE_UAV_RANGE_M, THREE_UAV_DURATION_S = 500.0, 80.0


@dataclass(frozen=True)
class FamilySizes:
    """How large the families are, per model.

    Attributes
    ----------
    two_uav_kinematic, two_uav_fdm : dict
        ``angles_deg`` (crossing angles, deg), ``offsets_m`` (signed nominal miss, m),
        ``spreads_s`` (B arrives this much later, s); the grid is their product.
    three_uav_kinematic, three_uav_fdm : int
        Members: the symmetric reconstruction, then seeded perturbations (the FDM
        flies the first of the kinematic list).
    """

    two_uav_kinematic: dict
    two_uav_fdm: dict
    three_uav_kinematic: int
    three_uav_fdm: int


#: the report's families: the FDM grid is coarser so ``fwca report`` stays within minutes on 2 cores
FULL_SIZES = FamilySizes(
    two_uav_kinematic={"angles_deg": tuple(range(30, 181, 15)), "offsets_m": (-15.0, 0.0, 15.0),
                       "spreads_s": (0.0, 1.5)},
    two_uav_fdm={"angles_deg": tuple(range(30, 181, 30)), "offsets_m": (0.0, 15.0), "spreads_s": (0.0,)},
    three_uav_kinematic=40, three_uav_fdm=10)
#: a few members per family (tests, quick looks): not enough to judge a claim
SMALL_SIZES = FamilySizes(
    two_uav_kinematic={"angles_deg": (90, 180), "offsets_m": (0.0,), "spreads_s": (0.0,)},
    two_uav_fdm={"angles_deg": (90, 180), "offsets_m": (0.0,), "spreads_s": (0.0,)},
    three_uav_kinematic=2, three_uav_fdm=1)
SIZES = {"full": FULL_SIZES, "small": SMALL_SIZES}


@dataclass(frozen=True)
class Member:
    """One reconstruction: its label (the family's coordinates) and its scenario dict."""

    label: dict
    scenario: dict


def _params_dict(params: LawParams) -> dict:
    return {f: getattr(params, f) for f in ("speed_mps", "omega_max_rps", "r_safe_m", "r_detect_m",
                                            "r_conflict_in_m", "r_conflict_out_m", "control_period_s")}


def two_uav_member(angle_deg: float, offset_m: float, spread_s: float, params: LawParams) -> Member:
    """Two-UAV encounter: B crosses A's path at ``angle_deg``, misses by ``offset_m``, arrives ``spread_s`` late.

    Built on :func:`encounter_dict` (both UAVs reach the
    nominal closest approach together); B then starts ``v spread_s`` further
    back along its own path.
    """
    data = encounter_dict(float(angle_deg), float(offset_m), 1.0, params=params)
    b = data["uav"][1]
    psi = math.radians(b["heading_deg"])
    back = b["speed_mps"] * spread_s
    start = [b["position_m"][0] - back * math.cos(psi), b["position_m"][1] - back * math.sin(psi)]
    b["position_m"] = start
    b["path_m"] = [start, b["path_m"][1]]
    data["duration_s"] = float(round(data["duration_s"] + spread_s, 1))
    data["name"] = f"fam2_a{angle_deg:g}_o{offset_m:g}_s{spread_s:g}"
    data["description"] = (f"two-UAV family: crossing {angle_deg:g} deg, offset {offset_m:g} m, "
                           f"B {spread_s:g} s late")
    return Member({"angle_deg": float(angle_deg), "offset_m": float(offset_m), "spread_s": float(spread_s)}, data)


def two_uav_family(grid: dict, params: LawParams) -> list:
    """Every member of a two-UAV grid (``angles_deg`` x ``offsets_m`` x ``spreads_s``)."""
    return [two_uav_member(a, o, s, params) for a in grid["angles_deg"] for o in grid["offsets_m"]
            for s in grid["spreads_s"]]


def three_uav_member(bearings_deg, spreads_s, laterals_m, params: LawParams, name: str) -> Member:
    """Three UAVs converging on the origin from ``THREE_UAV_RANGE_M`` (+ v * spread).

    Parameters
    ----------
    bearings_deg : sequence of 3 float, deg
        Bearing of each start point from the origin (0, 120, 240 = the symmetric reconstruction).
    spreads_s : sequence of 3 float, s
        Arrival delay at the common point.
    laterals_m : sequence of 3 float, m
        Signed lateral offset of each straight path from the origin (positive: passes to its right).
    """
    v = params.speed_mps
    uavs = []
    for uid, brg, sp, lat in zip("ABC", bearings_deg, spreads_s, laterals_m, strict=True):
        b = math.radians(brg)
        out = np.array([math.cos(b), math.sin(b)])
        heading = out * -1.0
        right = np.array([-heading[1], heading[0]])  # right-turn direction of the heading (psi + pi/2)
        d = THREE_UAV_RANGE_M + v * sp
        start = out * d + right * lat
        end = start + heading * (d + 1250.0)
        uavs.append({"id": uid, "position_m": [float(start[0]), float(start[1])],
                     "heading_deg": float(math.degrees(math.atan2(heading[1], heading[0]))),
                     "altitude_m": 100.0, "path_m": [[float(start[0]), float(start[1])],
                                                     [float(end[0]), float(end[1])]]})
    label = {"bearings_deg": [round(float(x), 3) for x in bearings_deg],
             "spreads_s": [round(float(x), 3) for x in spreads_s],
             "laterals_m": [round(float(x), 3) for x in laterals_m]}
    return Member(label, {"name": name, "description": f"three-UAV family member {label}",
                          "duration_s": THREE_UAV_DURATION_S, "params": _params_dict(params), "uav": uavs})


def three_uav_family(n: int, params: LawParams, *, seed: int = THREE_UAV_SEED) -> list:
    """The symmetric reconstruction, then ``n - 1`` seeded asymmetric perturbations of it."""
    rng = np.random.default_rng(seed)
    out = [three_uav_member((0.0, 120.0, 240.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), params, "fam3_000")]
    for k in range(1, n):
        db = rng.uniform(-THREE_UAV_BEARING_DEG, THREE_UAV_BEARING_DEG, 2)
        sp = rng.uniform(-THREE_UAV_SPREAD_S, THREE_UAV_SPREAD_S, 2)
        lat = rng.uniform(-THREE_UAV_LATERAL_M, THREE_UAV_LATERAL_M, 3)
        out.append(three_uav_member((0.0, 120.0 + db[0], 240.0 + db[1]), (0.0, sp[0], sp[1]), lat, params,
                                    f"fam3_{k:03d}"))
    return out


def unavoided_min_cpa_m(data: dict) -> float:
    """Smallest straight-line closest approach over all pairs, from the start states (no avoidance), m.

    Taken over ``t >= 0``; every family path is one straight segment from the start.
    """
    pos = np.array([u["position_m"] for u in data["uav"]], dtype=float)
    speed = data.get("params", {}).get("speed_mps", 19.0)
    vel = np.array([[math.cos(math.radians(u["heading_deg"])), math.sin(math.radians(u["heading_deg"]))]
                    for u in data["uav"]]) * np.array([u.get("speed_mps", speed) for u in data["uav"]])[:, None]
    best = math.inf
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            p, w = pos[i] - pos[j], vel[i] - vel[j]
            ww = float(w @ w)
            t = 0.0 if ww == 0.0 else max(0.0, -float(p @ w) / ww)
            best = min(best, float(np.linalg.norm(p + w * t)))
    return best


def family_members(family: str, model: str, params: LawParams, sizes: FamilySizes = FULL_SIZES) -> list:
    """Members of a family for a model (FDM: the coarser grid / the first members)."""
    if family == "two_uav":
        return two_uav_family(sizes.two_uav_fdm if model == "fdm" else sizes.two_uav_kinematic, params)
    return three_uav_family(sizes.three_uav_fdm if model == "fdm" else sizes.three_uav_kinematic, params)


def family_description(family: str, model: str, sizes: FamilySizes = FULL_SIZES) -> str:
    """One line describing a family as flown in a model."""
    if family == "two_uav":
        g = sizes.two_uav_fdm if model == "fdm" else sizes.two_uav_kinematic
        return (f"crossing {', '.join(f'{a:g}' for a in g['angles_deg'])} deg"
                f" x offsets {', '.join(f'{o:g}' for o in g['offsets_m'])} m"
                f" x B late by {', '.join(f'{s:g}' for s in g['spreads_s'])} s")
    n = sizes.three_uav_fdm if model == "fdm" else sizes.three_uav_kinematic
    return (f"symmetric + {n - 1} seeded perturbations (bearings +-{THREE_UAV_BEARING_DEG:g} deg, arrival "
            f"+-{THREE_UAV_SPREAD_S:g} s, lateral +-{THREE_UAV_LATERAL_M:g} m)")
