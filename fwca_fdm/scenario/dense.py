"""Dense-airspace scenarios: thousands of UAVs at a uniform traffic density (``fwca generate --dense N``).

UAVs start uniformly at random in a square sized for the requested density,
at least ``DENSE_MIN_START_FACTOR * R_s`` apart, on random headings, each
with a straight reference path along its initial heading long enough for the
whole run. Seeded: the same arguments give the same file, byte for byte.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from fwca_fdm.errors import InputError
from fwca_fdm.law.params import LawParams
from fwca_fdm.output import output_transaction
from fwca_fdm.scenario.parse import parse_scenario
from fwca_fdm.scenario.tomlw import dumps

#: Largest UAV count ``fwca generate --dense`` accepts (work and file size are bounded before starting).
DENSE_MAX_UAVS = 20_000
#: Smallest UAV count of a dense scenario.
DENSE_MIN_UAVS = 2
#: Default traffic density, UAVs per km^2: about 2 neighbours within the paper's R_d = 200 m.
DENSE_DEFAULT_DENSITY_PER_KM2 = 16.0
#: Accepted density range, UAVs per km^2 (the upper end packs UAVs ~50 m apart).
DENSE_DENSITY_RANGE_PER_KM2 = (0.01, 400.0)
#: Accepted duration range, s.
DENSE_DURATION_RANGE_S = (1.0, 3600.0)
#: Starts are at least this many R_s apart (the scenario schema requires more than 2 R_s).
DENSE_MIN_START_FACTOR = 2.5


def _check_range(value, lo, hi, key):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not lo <= value <= hi:
        raise InputError(f"must be in [{lo:g}, {hi:g}], got {value!r}", key=key)


def dense_scenario(n_uav: int, *, seed: int = 0, density_per_km2: float = DENSE_DEFAULT_DENSITY_PER_KM2,
                   duration_s: float = 60.0, params: LawParams | None = None) -> dict:
    """A dense scenario as a dict (the TOML structure).

    Parameters
    ----------
    n_uav : int
        Number of UAVs, ``DENSE_MIN_UAVS..DENSE_MAX_UAVS``.
    seed : int
        Random seed (>= 0).
    density_per_km2 : float, 1/km^2
        Mean traffic density.
    duration_s : float, s
    params : LawParams or None
        Speed and R_s used for the layout (default: the paper's).

    Returns
    -------
    data : dict
    """
    if isinstance(n_uav, bool) or not isinstance(n_uav, int) or not DENSE_MIN_UAVS <= n_uav <= DENSE_MAX_UAVS:
        raise InputError(f"must be an integer in [{DENSE_MIN_UAVS}, {DENSE_MAX_UAVS}], got {n_uav!r}", key="dense")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"must be a non-negative integer, got {seed!r}", key="seed")
    _check_range(density_per_km2, *DENSE_DENSITY_RANGE_PER_KM2, "density_per_km2")
    _check_range(duration_s, *DENSE_DURATION_RANGE_S, "duration_s")
    params = params if params is not None else LawParams()
    rng = np.random.default_rng(seed)
    side_m = math.sqrt(n_uav / density_per_km2) * 1000.0
    pos = rng.uniform(-side_m / 2.0, side_m / 2.0, (n_uav, 2))
    min_d = DENSE_MIN_START_FACTOR * params.r_safe_m
    for _ in range(100):
        close = cKDTree(pos).query_pairs(min_d, output_type="ndarray")
        if len(close) == 0:
            break
        # Redraw the higher index of each close pair (deterministic given the seed).
        redo = np.unique(close.max(axis=1))
        pos[redo] = rng.uniform(-side_m / 2.0, side_m / 2.0, (len(redo), 2))
    else:
        raise InputError(f"cannot place {n_uav} UAVs {min_d:g} m apart at {density_per_km2:g}/km^2",
                         key="density_per_km2")
    pos = np.round(pos, 3)
    heading = rng.uniform(0.0, 360.0, n_uav).round(4)
    length = params.speed_mps * duration_s * 1.2 + 1000.0
    h = np.radians(heading)
    end = np.round(pos + length * np.stack([np.cos(h), np.sin(h)], axis=-1), 3)
    width = len(str(n_uav))
    uavs = [{"id": f"U{k + 1:0{width}d}", "position_m": [float(pos[k, 0]), float(pos[k, 1])],
             "heading_deg": float(heading[k]), "altitude_m": 100.0,
             "path_m": [[float(pos[k, 0]), float(pos[k, 1])], [float(end[k, 0]), float(end[k, 1])]]}
            for k in range(n_uav)]
    return {"name": f"dense_{n_uav}_s{seed}",
            "description": (f"dense airspace: {n_uav} UAVs, uniform density {density_per_km2:g}/km^2 in a "
                            f"{side_m / 1000.0:.2f} km square, random headings, straight paths "
                            f"(fwca generate --dense, seed {seed})"),
            "duration_s": float(duration_s), "seed": seed, "uav": uavs}


def write_dense(out_dir: Path, n_uav: int, *, seed: int = 0,
                density_per_km2: float = DENSE_DEFAULT_DENSITY_PER_KM2, duration_s: float = 60.0,
                force: bool = False) -> Path:
    """Write one dense scenario as ``<out_dir>/dense_<N>_s<seed>.toml``; return its path.

    Through the output contract (command ``generate``, as ``fwca generate`` without
    ``--dense``): a folder that is not generate's own output is refused unless ``force``.

    Raises
    ------
    InputError
        Bad argument, a foreign folder, or the file exists already (never overwritten).
    """
    data = dense_scenario(n_uav, seed=seed, density_per_km2=density_per_km2, duration_s=duration_s)
    parse_scenario(data, name=data["name"])  # what we write must load
    out_dir = Path(out_dir)  # output_transaction refuses a foreign folder before writing
    path = out_dir / f"{data['name']}.toml"
    if path.exists():
        raise InputError("exists already; not overwritten", file=str(path))
    with output_transaction(out_dir, "generate", force=force) as tmp:
        (tmp / path.name).write_text(dumps(data), encoding="utf-8")
    return path
