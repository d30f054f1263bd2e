"""Dense-airspace measurements, each in a fresh process so peak memory is the run's own.

``python -m fwca_fdm.bench.dense dense N DURATION SEED`` flies a generated dense
scenario on the dense path and prints one JSON line (step times, peak RSS);
``python -m fwca_fdm.bench.dense bluesky N SEED IMPL`` times BlueSky's
state-based conflict detector (``bluesky-simulator``, optional) and fwca's
detection on the same states (the scenario's initial states).
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import resource
import subprocess
import sys
import time
import types

import numpy as np

from fwca_fdm.procs import die_with_parent


def _rss_peak_mb() -> float:
    # Linux reports ru_maxrss in KiB.
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _rss_now_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 2**20


def dense_run(n: int, duration_s: float, seed: int, variant: str = "combined") -> dict:
    """Fly one dense scenario of ``n`` UAVs; step-time medians (ms) and memory (MB)."""
    from fwca_fdm.law.registry import get_law as get_variant
    from fwca_fdm.scenario.dense import dense_scenario
    from fwca_fdm.scenario.parse import parse_scenario
    from fwca_fdm.sim.dense import DenseSimulator

    sc = parse_scenario(dense_scenario(n, seed=seed, duration_s=duration_s), dense=True)
    base_mb = _rss_now_mb()
    sim = DenseSimulator(sc, get_variant(variant))
    t0 = time.perf_counter()
    res = sim.run()
    wall = time.perf_counter() - t0
    st = res.step_times_s
    core = st["detect"] + st["law"] + st["integrate"]
    med = {k: round(1e3 * float(np.median(v)), 3) for k, v in st.items()}
    med["core"] = round(1e3 * float(np.median(core)), 3)
    med["total"] = round(1e3 * float(np.median(core + st["track"])), 3)
    cpu = res.step_cpu_s
    core_cpu = cpu["detect"] + cpu["law"] + cpu["integrate"]
    med_cpu = {k: round(1e3 * float(np.median(v)), 3) for k, v in cpu.items()}
    med_cpu["core"] = round(1e3 * float(np.median(core_cpu)), 3)
    med_cpu["total"] = round(1e3 * float(np.median(core_cpu + cpu["track"])), 3)
    return {"n": n, "duration_s": duration_s, "steps": int(len(core)), "wall_s": round(wall, 2),
            "step_ms_median": med, "step_ms_p90_core": round(1e3 * float(np.percentile(core, 90)), 3),
            "step_cpu_ms_median": med_cpu,
            "peak_rss_mb": round(_rss_peak_mb(), 1), "rss_before_run_mb": round(base_mb, 1),
            "rss_after_run_mb": round(_rss_now_mb(), 1),
            "max_neighbour_pairs": int(res.max_pairs), "pairs_within_r_detect": int(len(res.pair_i)),
            "min_separation_m": round(float(res.min_separation_m), 3),
            "collision_pairs": int(np.count_nonzero(res.pair_min_separation_m < 2.0 * res.params.r_safe_m))}


def fwca_detect(pos_m, vel_mps, params):
    """fwca's detection on one set of states: k-d tree pairs within R_d, then Theorem 1 per pair.

    Returns
    -------
    pairs : ndarray of int, shape (C, 2)
        Conflicting pairs ``(i, j)``, ``i < j``.
    """
    from scipy.spatial import cKDTree

    from fwca_fdm.law.geometry import non_conflicting

    pairs = cKDTree(pos_m).query_pairs(params.r_detect_m, output_type="ndarray")
    p_rel = pos_m[pairs[:, 0]] - pos_m[pairs[:, 1]]
    v_rel = vel_mps[pairs[:, 0]] - vel_mps[pairs[:, 1]]
    return pairs[~non_conflicting(p_rel, v_rel, params.r_safe_m)]


def bluesky_compare(n: int, seed: int, impl: str = "python", repeats: int = 3) -> dict:
    """Time BlueSky's state-based detector and fwca's detection on the same states.

    ``impl``: ``"python"`` (``StateBased.detect``, O(n^2) numpy) or ``"c"``
    (``cstatebased.detect``). Protected zone 2 R_s, no look-ahead limit (as
    Theorem 1); agreement is counted on pairs within R_d, where both apply.
    """
    from scipy.spatial import cKDTree

    from fwca_fdm.jsbsim.frames import GeodeticFrame
    from fwca_fdm.law.params import LawParams
    from fwca_fdm.scenario.dense import dense_scenario
    from fwca_fdm.scenario.parse import parse_scenario

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # BlueSky prints its plugin chatter on import
            from bluesky.traffic.asas import statebased
            try:
                from bluesky.traffic.asas import cstatebased
            except ImportError:
                cstatebased = None
    except ImportError as exc:
        return {"n": n, "available": False, "note": f"bluesky-simulator not importable: {exc}"}
    if impl == "c" and cstatebased is None:
        return {"n": n, "available": False, "note": "bluesky cstatebased extension not built"}
    sc = parse_scenario(dense_scenario(n, seed=seed, duration_s=60.0), dense=True)
    params: LawParams = sc.params
    pos = sc.positions_m()
    psi = sc.headings_rad()
    vel = sc.speeds_mps()[:, None] * np.stack([np.cos(psi), np.sin(psi)], -1)
    frame = GeodeticFrame(sc.fdm.origin_lat_deg, sc.fdm.origin_lon_deg)
    lat, lon, _ = frame.ned_to_geodetic(pos[:, 0], pos[:, 1], np.zeros(n))
    own = types.SimpleNamespace(ntraf=n, lat=np.asarray(lat), lon=np.asarray(lon), trk=np.degrees(psi) % 360.0,
                                gs=sc.speeds_mps(), alt=np.full(n, 100.0), vs=np.zeros(n),
                                id=list(sc.ids))
    rpz, hpz, look = np.full(n, 2.0 * params.r_safe_m), np.full(n, 1e4), np.full(n, 1e9)
    detect = (lambda: statebased.StateBased.detect(None, own, own, rpz, hpz, look)) if impl == "python" \
        else (lambda: cstatebased.detect(own, own, rpz, hpz, look))
    t_bs, t_fw = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = detect()
        t_bs.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        mine = fwca_detect(pos, vel, params)
        t_fw.append(time.perf_counter() - t0)
    index = {uid: k for k, uid in enumerate(sc.ids)}
    theirs = {(min(index[a], index[b]), max(index[a], index[b])) for a, b in out[0]}
    close = {(int(i), int(j)) for i, j in cKDTree(pos).query_pairs(params.r_detect_m, output_type="ndarray")}
    theirs_rd = theirs & close
    ours = {(int(i), int(j)) for i, j in mine}
    union = theirs_rd | ours
    bs_ms, fw_ms = 1e3 * float(np.median(t_bs)), 1e3 * float(np.median(t_fw))
    return {"n": n, "available": True, "impl": impl, "bluesky_ms": round(bs_ms, 3), "fwca_detect_ms": round(fw_ms, 3),
            "ratio_bluesky_over_fwca": round(bs_ms / fw_ms, 1) if fw_ms > 0 else None,
            "conflict_pairs_bluesky_within_rd": len(theirs_rd), "conflict_pairs_fwca": len(ours),
            "agreement": round(len(theirs_rd & ours) / len(union), 4) if union else 1.0,
            "peak_rss_mb": round(_rss_peak_mb(), 1)}


def in_subprocess(*args, timeout_s: float = 600.0) -> dict:
    """Run ``python -m fwca_fdm.bench.dense ARGS`` and return its JSON (or an error record)."""
    cmd = [sys.executable, "-m", "fwca_fdm.bench.dense", *map(str, args)]
    parent = os.getpid()
    try:
        # a kill -9 of `fwca bench` takes the child with it (PR_SET_PDEATHSIG, kept across exec)
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                             preexec_fn=lambda: die_with_parent(parent))
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout_s:g} s", "args": list(map(str, args))}
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": tail, "args": list(map(str, args))}
    return json.loads(lines[-1])


def main(argv: list) -> int:
    """Worker entry point (used by :func:`in_subprocess`)."""
    kind = argv[0]
    if kind == "dense":
        rec = dense_run(int(argv[1]), float(argv[2]), int(argv[3]))
    elif kind == "bluesky":
        rec = bluesky_compare(int(argv[1]), int(argv[2]), argv[3])
    else:
        raise SystemExit(f"unknown worker {kind!r}")
    print(json.dumps(rec, sort_keys=True))
    return 0


if __name__ == "__main__":  # pragma: no cover - subprocess entry
    sys.exit(main(sys.argv[1:]))
