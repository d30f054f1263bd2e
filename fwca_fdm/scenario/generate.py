"""Seeded random encounter generator (``fwca generate``)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fwca_fdm.errors import InputError
from fwca_fdm.law.params import LawParams
from fwca_fdm.output import check_output_dir, output_transaction
from fwca_fdm.scenario.parse import parse_scenario
from fwca_fdm.scenario.tomlw import dumps

#: argument bounds of ``fwca generate`` (docs/scenarios.md, "Command bounds")
MAX_COUNT = 10_000
N_UAV = (2, 50)
RADIUS_M = (100.0, 50_000.0)
MAX_SEED = 1_000_000


def check_generate_args(*, count: int, n_uav: int, seed: int, radius_m: float, spread_m: float) -> None:
    """Refuse out-of-range ``fwca generate`` arguments (key = the option name).

    Raises
    ------
    InputError
    """
    def bad(key, msg):
        raise InputError(msg, key=key)

    if not 1 <= count <= MAX_COUNT:
        bad("count", f"must be in 1..{MAX_COUNT}, got {count}")
    if not N_UAV[0] <= n_uav <= N_UAV[1]:
        bad("n-uav", f"must be in {N_UAV[0]}..{N_UAV[1]}, got {n_uav}")
    if not 0 <= seed <= MAX_SEED:
        bad("seed", f"must be in 0..{MAX_SEED}, got {seed}")
    if not RADIUS_M[0] <= radius_m <= RADIUS_M[1]:  # false for NaN too
        bad("radius-m", f"must be in [{RADIUS_M[0]:g}, {RADIUS_M[1]:g}] m, got {radius_m}")
    if not 0.0 <= spread_m <= radius_m:
        bad("spread-m", f"must be in [0, radius-m = {radius_m:g}] m, got {spread_m}")


def random_encounter(rng: np.random.Generator, *, n_uav: int, name: str, radius_m: float = 500.0,
                     spread_m: float = 40.0, params: LawParams = LawParams(),
                     duration_s: float | None = None) -> dict:
    """One random encounter as a scenario dict.

    UAVs start ``radius_m`` (+-20 %) from the origin on random bearings and fly
    straight reference paths through random aim points within ``spread_m`` of
    it, timed to arrive together: a conflict in most draws.

    Parameters
    ----------
    rng : numpy.random.Generator
    n_uav : int
    name : str
    radius_m, spread_m : float, m
    params : LawParams
    duration_s : float or None, s
        Default: time to the centre and as long again, plus 20 s.
    """
    if not N_UAV[0] <= n_uav <= N_UAV[1]:
        raise InputError(f"must be in {N_UAV[0]}..{N_UAV[1]}, got {n_uav}", key="n-uav")
    v = params.speed_mps
    for _ in range(1000):
        bearings = rng.uniform(0.0, 2.0 * math.pi, n_uav)
        ranges = radius_m * rng.uniform(0.8, 1.2, n_uav)
        aims = rng.normal(0.0, spread_m / 2.0, (n_uav, 2))
        # Start each UAV on its bearing so that it reaches its aim point at t = radius / v.
        start = aims + ranges[:, None] * np.stack([np.cos(bearings), np.sin(bearings)], -1)
        d = np.linalg.norm(start[:, None] - start[None], axis=-1) + np.eye(n_uav) * 1e9
        if d.min() > 4.0 * params.r_safe_m:
            break
    else:  # pragma: no cover - only for absurd inputs
        raise InputError("could not place UAVs apart; reduce --n-uav or raise --radius-m", key="n-uav")
    uavs = []
    for i in range(n_uav):
        heading = (aims[i] - start[i]) / np.linalg.norm(aims[i] - start[i])
        end = start[i] + heading * (2.0 * ranges[i] + 1000.0)
        uavs.append({
            "id": f"U{i + 1}",
            "position_m": [round(float(x), 3) for x in start[i]],
            "heading_deg": round(math.degrees(math.atan2(heading[1], heading[0])) % 360.0, 4),
            "altitude_m": 100.0,
            "path_m": [[round(float(x), 3) for x in start[i]], [round(float(x), 3) for x in end]],
        })
    dur = duration_s if duration_s is not None else round(2.0 * radius_m * 1.2 / v + 20.0, 1)
    return {"name": name,
            "description": f"random {n_uav}-UAV encounter (fwca generate, radius {radius_m:g} m, "
                           f"aim spread {spread_m:g} m)",
            "duration_s": float(dur), "uav": uavs}


def write_encounters(out_dir: Path, *, count: int, n_uav: int, seed: int, radius_m: float,
                     spread_m: float, force: bool = False) -> list:
    """Write ``count`` random encounters as TOML files; return their paths.

    All files or none: they are written through
    :func:`fwca_fdm.output.output_transaction` (command ``generate``), after
    the arguments and the output folder are checked.
    """
    check_generate_args(count=count, n_uav=n_uav, seed=seed, radius_m=radius_m, spread_m=spread_m)
    out_dir = check_output_dir(out_dir, "generate", force=force)
    rng = np.random.default_rng(seed)
    names = []
    with output_transaction(out_dir, "generate", force=force) as tmp:
        for k in range(count):
            name = f"random_s{seed}_{k:03d}"
            data = random_encounter(rng, n_uav=n_uav, name=name, radius_m=radius_m, spread_m=spread_m)
            try:
                parse_scenario(data, name=name)  # what we write must load
            except InputError as exc:
                raise exc.at(file=f"generated scenario {name}") from None
            (tmp / f"{name}.toml").write_text(dumps(data), encoding="utf-8")
            names.append(name)
    return [out_dir / f"{n}.toml" for n in names]
