"""``fwca bench``: every speed figure of the harness in one run (ratios, medians).

Parts (select with ``parts``):

* ``fdm``: aircraft-steps/s of (a) the bare airframe, (b) the airframe with
  the in-FDM autopilot, (c) one whole scenario through the Simulator
  (``fwca run --model fdm``) and (d) a lockstep chunk of two-UAV encounters
  (:mod:`fwca_fdm.sim.lockstep_fdm`), interleaved over rounds on the same
  aircraft; ratios of medians. Load and trim are excluded.
* ``kinematic``: encounters/s of ``run_batch(..., "kinematic", ...)`` on one
  core, on a generated homogeneous batch of two-UAV, 60-s encounters.
* ``dense``: step time (detect + law + integrate, and metrics) and peak
  memory of dense-airspace runs at several N, each in a fresh process.
* ``bluesky``: BlueSky's state-based detector beside fwca's detection on the
  same states (skipped with a note when ``bluesky-simulator`` is absent).
* ``campaign``: encounter-runs per CPU second of the bundled pairwise
  campaign's task, FDM and kinematic (:mod:`fwca_fdm.bench.goals`).

``goals`` (always): each speed goal with its figure from this run and
met / not met / not measured (:func:`fwca_fdm.bench.goals.goal_table`).

The machine is shared: only ratios measured in the same run mean anything.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from fwca_fdm.bench.goals import campaign_part, goal_table
from fwca_fdm.errors import InputError
from fwca_fdm.jsbsim.config import AircraftError, load_aircraft_config

#: Parts ``fwca bench --parts`` accepts, in run order.
PARTS: tuple = ("fdm", "kinematic", "dense", "bluesky", "campaign")
#: Default dense sizes.
DENSE_SIZES: tuple = (100, 1000, 5000)
#: Largest N for BlueSky's O(N^2) Python detector by default (5,000 takes ~5 GB and tens of seconds).
BLUESKY_PYTHON_MAX_N = 1000
#: Bounds on the benchmark's own arguments (docs/scenarios.md, "Command bounds", is checked against them).
ROUNDS = (1, 50)
STEPS = (1_000, 10_000_000)
CHUNK_ENCOUNTERS = (1, 1000)
MAX_DENSE_N = 20_000


class DualClock:
    """A ``clock`` for the FDM benchmarks: returns CPU time and records wall time of the same calls.

    The benchmarks read their clock at the start and at the end of the timed
    loop, so the last two readings of each kind give the same run's CPU and
    wall durations (and the wall-clock rate = CPU rate x CPU time / wall time).
    """

    def __init__(self):
        self.wall: list = []
        self.cpu: list = []

    def __call__(self) -> float:
        self.wall.append(time.perf_counter())
        self.cpu.append(time.process_time())
        return self.cpu[-1]

    def cpu_over_wall(self) -> float:
        """CPU time / wall time of the last timed interval."""
        return (self.cpu[-1] - self.cpu[-2]) / (self.wall[-1] - self.wall[-2])


def bench_single_scenario(scenario_name: str = "paper_three_uav", variant: str = "combined", *,
                          clock=time.perf_counter) -> float:
    """Aircraft-steps/s of one whole FDM scenario through the Simulator (broadcast, guidance, law, logging).

    Set-up (load and trim) is excluded: only :meth:`Simulator.run` is timed.
    """
    from fwca_fdm.law.registry import get_law as get_variant
    from fwca_fdm.scenario.files import load_scenario
    from fwca_fdm.sim.base import Simulator
    from fwca_fdm.sim.jsbsim_backend import FdmBackend

    sc = load_scenario(scenario_name)
    from fwca_fdm.sim.flown import flown_params

    v = get_variant(variant)
    backend = FdmBackend(sc, flown_params(sc, v))
    sim = Simulator(sc, backend, v)
    t0 = clock()
    sim.run()
    elapsed = clock() - t0
    return sim.k * backend.steps_per_period * sc.n / elapsed


def bench_fdm_chunk(n_encounters: int = 40, duration_s: float = 20.0, variant: str = "combined",
                    seed: int = 0, *, clock=time.perf_counter) -> float:
    """Aircraft-steps/s of a lockstep chunk of two-UAV FDM encounters (set-up excluded)."""
    from fwca_fdm.law.registry import get_law as get_variant
    from fwca_fdm.scenario.generate import random_encounter
    from fwca_fdm.scenario.parse import parse_scenario
    from fwca_fdm.sim.lockstep_fdm import LockstepFdmChunk

    rng = np.random.default_rng(seed)
    scs = [parse_scenario(random_encounter(rng, n_uav=2, name=f"bench_{k}", duration_s=duration_s))
           for k in range(n_encounters)]
    chunk = LockstepFdmChunk(scs, get_variant(variant))
    try:
        t0 = clock()
        chunk.run()
        elapsed = clock() - t0
        steps = sum(int(chunk.flown_periods[e]) * b.steps_per_period * len(b.aircraft)
                    for e, b in enumerate(chunk.backends))
    finally:
        chunk.close()
    return steps / elapsed


def fdm_part(*, aircraft: str, rounds: int, n_steps: int, scenario: str, chunk_encounters: int,
             progress=None) -> dict:
    """Interleaved rounds of (a) bare and (b) autopilot (stepped in alternating slices), (c) single scenario,
    (d) lockstep chunk."""
    from fwca_fdm.jsbsim.bench_fdm import bench_bare_and_autopilot

    samples = {"a_bare": [], "b_autopilot": [], "c_single": [], "d_chunk": []}
    wall = {k: [] for k in samples}
    for r in range(rounds):
        # (a) and (b) in alternating slices: their ratio is the autopilot's cost, not the load's.
        for key, (cpu_rate, wall_rate) in bench_bare_and_autopilot(aircraft, n_steps).items():
            samples[key].append(cpu_rate)
            wall[key].append(wall_rate)
        for key, fn in (("c_single", lambda c: bench_single_scenario(scenario, clock=c)),
                        ("d_chunk", lambda c: bench_fdm_chunk(chunk_encounters, clock=c))):
            clock = DualClock()
            rate = fn(clock)
            samples[key].append(rate)
            wall[key].append(rate * clock.cpu_over_wall())
        if progress is not None:
            progress("fdm", r + 1, rounds)

    def ratios(med):
        return {
            "single_over_bare": round(med["c_single"] / med["a_bare"], 3),
            "single_over_autopilot": round(med["c_single"] / med["b_autopilot"], 3),
            "chunk_over_bare": round(med["d_chunk"] / med["a_bare"], 3),
            "chunk_over_autopilot": round(med["d_chunk"] / med["b_autopilot"], 3),
            "autopilot_over_bare": round(med["b_autopilot"] / med["a_bare"], 3),
        }

    med = {k: statistics.median(v) for k, v in samples.items()}
    med_wall = {k: statistics.median(v) for k, v in wall.items()}
    return {
        "aircraft": aircraft, "scenario": scenario, "rounds": rounds,
        "unit": "aircraft-steps per CPU second of the process (wall-clock figures in *_wall)",
        "chunk": {"encounters": chunk_encounters, "uav_per_encounter": 2, "duration_s": 20.0},
        "median": {k: round(v) for k, v in med.items()},
        "samples": {k: [round(x) for x in v] for k, v in samples.items()},
        "ratio": ratios(med),
        "median_wall": {k: round(v) for k, v in med_wall.items()},
        "ratio_wall": ratios(med_wall),
    }


def kinematic_part(*, budget_s: float = 20.0, max_encounters: int = 4096, duration_s: float = 60.0,
                   seed: int = 0, progress=None, clock=time.perf_counter) -> dict:
    """Encounters/s of ``run_batch(..., "kinematic", ...)`` in this process (one core).

    Chunks grow by 4x from 4 encounters until one takes a quarter of
    ``budget_s`` or ``max_encounters`` is reached; the last chunk's rate is
    the figure (a vectorised implementation needs large chunks). ``clock`` (s) is the
    timer (tests pass a fake one: the stopping rule must not depend on the machine's speed).
    """
    from fwca_fdm.law.registry import get_law as get_variant
    from fwca_fdm.scenario.generate import random_encounter
    from fwca_fdm.scenario.parse import parse_scenario
    from fwca_fdm.sim.batch import run_batch

    rng = np.random.default_rng(seed)
    v = get_variant("combined")
    size, runs = 4, []
    while True:
        scs = [parse_scenario(random_encounter(rng, n_uav=2, name=f"k{k}", duration_s=duration_s))
               for k in range(size)]
        t0 = clock()
        run_batch(scs, "kinematic", v)
        elapsed = clock() - t0
        runs.append({"encounters": size, "seconds": round(elapsed, 3), "per_s": round(size / elapsed, 1)})
        if progress is not None:
            progress("kinematic", len(runs), 0)
        if elapsed > budget_s / 4.0 or size * 4 > max_encounters:
            break
        size *= 4
    return {"encounters_per_s_per_core": runs[-1]["per_s"], "uav_per_encounter": 2, "duration_s": duration_s,
            "control_period_s": 0.1, "variant": "combined", "chunks": runs}


def dense_part(sizes, *, duration_s: float, seed: int, progress=None) -> dict:
    """Dense runs in fresh processes (peak RSS per run)."""
    from fwca_fdm.bench.dense import in_subprocess

    out = []
    for k, n in enumerate(sizes):
        out.append(in_subprocess("dense", n, duration_s, seed))
        if progress is not None:
            progress("dense", k + 1, len(sizes))
    return {"duration_s": duration_s, "variant": "combined", "density_per_km2": 16.0, "runs": out,
            "goal": {"n": 5000, "core_step_ms": 10.0, "peak_mb": 2048}}


def bluesky_part(sizes, *, seed: int, python_max_n: int, progress=None) -> dict:
    """BlueSky's detectors beside fwca's detection on the same (initial) states of the dense scenarios."""
    import importlib.util

    from fwca_fdm.bench.dense import in_subprocess

    if importlib.util.find_spec("bluesky") is None:
        return {"available": False, "note": "bluesky-simulator not installed (pip install bluesky-simulator); "
                                            "skipped"}
    out = []
    for k, n in enumerate(sizes):
        rec = {"n": n, "c": in_subprocess("bluesky", n, seed, "c")}
        if n <= python_max_n:
            rec["python"] = in_subprocess("bluesky", n, seed, "python")
        else:
            rec["python"] = {"skipped": f"N > {python_max_n} (--bluesky-python-max-n)"}
        out.append(rec)
        if progress is not None:
            progress("bluesky", k + 1, len(sizes))
    return {"available": True, "protected_zone_m": 30.0, "lookahead_s": 1e9, "runs": out,
            "note": "BlueSky: StateBased.detect (python, O(N^2) numpy) and cstatebased.detect (C++), all pairs; "
                    "fwca: k-d tree pairs within R_d + Theorem 1. Agreement on pairs within R_d."}


def check_rounds(rounds: int) -> None:
    """Refuse a ``--rounds`` outside :data:`ROUNDS` (the suite's and ``--mpc``'s)."""
    if not ROUNDS[0] <= rounds <= ROUNDS[1]:
        raise InputError(f"must be in [{ROUNDS[0]}, {ROUNDS[1]}], got {rounds}", key="rounds")


def run_suite(parts=PARTS, *, aircraft: str = "fwca_uav", rounds: int = 3, n_steps: int = 60_000,
              scenario: str = "paper_three_uav", chunk_encounters: int = 40, dense_sizes=DENSE_SIZES,
              dense_duration_s: float = 60.0, seed: int = 0, bluesky_python_max_n: int = BLUESKY_PYTHON_MAX_N,
              kinematic_budget_s: float = 20.0, progress=None) -> dict:
    """Run the selected parts; return one JSON-ready dict.

    Raises
    ------
    InputError
        Unknown part or out-of-range argument.
    """
    parts = tuple(parts)
    for p in parts:
        if p not in PARTS:
            raise InputError(f"unknown part {p!r} (known: {', '.join(PARTS)})", key="parts")
    check_rounds(rounds)
    if not STEPS[0] <= n_steps <= STEPS[1]:
        raise InputError(f"must be in [{STEPS[0]}, {STEPS[1]}], got {n_steps}", key="steps")
    if not CHUNK_ENCOUNTERS[0] <= chunk_encounters <= CHUNK_ENCOUNTERS[1]:
        raise InputError(f"must be in [{CHUNK_ENCOUNTERS[0]}, {CHUNK_ENCOUNTERS[1]}], got {chunk_encounters}",
                         key="chunk_encounters")
    for n in dense_sizes:
        if not 2 <= n <= MAX_DENSE_N:
            raise InputError(f"dense sizes must be in [2, {MAX_DENSE_N}], got {n}", key="dense_sizes")
    if not 0.01 <= kinematic_budget_s <= 3600.0:
        raise InputError(f"must be in [0.01, 3600] s, got {kinematic_budget_s}", key="kinematic_budget_s")
    if not 1 <= bluesky_python_max_n <= MAX_DENSE_N:
        raise InputError(f"must be in [1, {MAX_DENSE_N}], got {bluesky_python_max_n}", key="bluesky_python_max_n")
    if not 1.0 <= dense_duration_s <= 600.0:
        raise InputError(f"must be in [1, 600] s, got {dense_duration_s}", key="dense_duration_s")
    if "fdm" in parts:
        try:
            load_aircraft_config(aircraft)
        except AircraftError as exc:
            raise InputError(str(exc), key="aircraft") from None
    out: dict = {"parts": list(parts)}
    t0 = time.perf_counter()
    if "fdm" in parts:
        out["fdm"] = fdm_part(aircraft=aircraft, rounds=rounds, n_steps=n_steps, scenario=scenario,
                              chunk_encounters=chunk_encounters, progress=progress)
    if "kinematic" in parts:
        out["kinematic"] = kinematic_part(budget_s=kinematic_budget_s, seed=seed, progress=progress)
    if "dense" in parts:
        out["dense"] = dense_part(dense_sizes, duration_s=dense_duration_s, seed=seed, progress=progress)
    if "bluesky" in parts:
        out["bluesky"] = bluesky_part(dense_sizes, seed=seed, python_max_n=bluesky_python_max_n, progress=progress)
    if "campaign" in parts:
        out["campaign"] = campaign_part(rounds=rounds, progress=progress)
    out["goals"] = goal_table(out)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out
