"""Stepping-cost benchmarks for the JSBSim backend.

``bench_bare`` steps a copy of the model with the ``<system file=
"fwca_autopilot"/>`` line removed (true bare airframe: a disabled system
would still evaluate all its components).  ``bench_autopilot`` steps the
normal model with the autopilot enabled, writing one heading-rate command
every 12 steps through a cached property node, in a bare Python loop.
Both start from the same level trim.  Timing uses ``time.perf_counter``.
``bench_bare_and_autopilot`` steps the two in alternating slices (what
``fwca bench`` uses: on a shared machine the load then falls on both alike).
"""
from __future__ import annotations

import time

from fwca_fdm.jsbsim import properties as P
from fwca_fdm.jsbsim.config import load_aircraft_config
from fwca_fdm.jsbsim.model_files import _model_root, make_model_copy, new_fdm
from fwca_fdm.jsbsim.trim import apply_gains, arm_autopilot, trim_level

_STEPS_PER_COMMAND = 12


def _trimmed(config, *, with_autopilot: bool):
    root = None
    if not with_autopilot:
        root = make_model_copy(_model_root(config), config.model, with_autopilot=False)
    fdm = new_fdm(config, 120.0, root=root)
    trim_level(fdm, config, lat_deg=47.0, lon_deg=8.0, h_m=config.cruise_altitude_m, heading_rad=0.0,
               speed_mps=config.cruise_speed_mps)
    return fdm


def bench_bare(aircraft: str, n_steps: int, *, clock=time.perf_counter) -> float:
    """Steps/s of the airframe alone (model copy without the autopilot system).

    Parameters
    ----------
    aircraft : str
    n_steps : int
    clock : callable, s
        Timer (``time.process_time`` for CPU time on a shared machine).

    Returns
    -------
    steps_per_s : float
    """
    fdm = _trimmed(load_aircraft_config(aircraft), with_autopilot=False)
    run = fdm.run
    t0 = clock()
    for _ in range(n_steps):
        run()
    return n_steps / (clock() - t0)


def bench_autopilot(aircraft: str, n_steps: int, *, clock=time.perf_counter) -> float:
    """Steps/s with the in-FDM autopilot, one command written every 12 steps.

    Parameters
    ----------
    aircraft : str
    n_steps : int
    clock : callable, s
        Timer (``time.process_time`` for CPU time on a shared machine).

    Returns
    -------
    steps_per_s : float
    """
    config = load_aircraft_config(aircraft)
    fdm = _trimmed(config, with_autopilot=True)
    apply_gains(fdm, config.gains)
    arm_autopilot(fdm, altitude_ref_m=fdm[P.POS_H_SL_M], speed_ref_mps=config.cruise_speed_mps)
    set_cmd = fdm.get_property_manager().get_node(P.AP_PSI_DOT_CMD_RPS).set_double_value
    run = fdm.run
    w = config.omega_max_rps
    n_cmd = max(1, n_steps // _STEPS_PER_COMMAND)
    t0 = clock()
    for k in range(n_cmd):
        # Square wave of turn reversals every 5 s keeps the loops busy.
        set_cmd(w if (k // 50) % 2 == 0 else -w)
        for _ in range(_STEPS_PER_COMMAND):
            run()
    return n_cmd * _STEPS_PER_COMMAND / (clock() - t0)


#: FDM steps each of the paired models flies before the other takes its turn.
PAIR_SLICE_STEPS = 25 * _STEPS_PER_COMMAND


def bench_bare_and_autopilot(aircraft: str, n_steps: int) -> dict:
    """:func:`bench_bare` and :func:`bench_autopilot` stepped in alternating slices, in one process.

    Both models are trimmed first; then each flies ``PAIR_SLICE_STEPS``
    steps in turn until both have flown ``n_steps``, so a load change on a
    shared machine falls on both rates alike (their ratio is what matters).

    Returns
    -------
    rates : dict
        ``{"a_bare": (cpu, wall), "b_autopilot": (cpu, wall)}``, aircraft-steps
        per CPU second and per wall-clock second.
    """
    config = load_aircraft_config(aircraft)
    bare = _trimmed(config, with_autopilot=False)
    ap = _trimmed(config, with_autopilot=True)
    apply_gains(ap, config.gains)
    arm_autopilot(ap, altitude_ref_m=ap[P.POS_H_SL_M], speed_ref_mps=config.cruise_speed_mps)
    set_cmd = ap.get_property_manager().get_node(P.AP_PSI_DOT_CMD_RPS).set_double_value
    w = config.omega_max_rps
    n_slices = max(1, n_steps // PAIR_SLICE_STEPS)
    cpu = {"a_bare": 0.0, "b_autopilot": 0.0}
    wall = dict(cpu)
    k = 0
    for _ in range(n_slices):
        run = bare.run
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(PAIR_SLICE_STEPS):
            run()
        cpu["a_bare"] += time.process_time() - c0
        wall["a_bare"] += time.perf_counter() - w0
        run = ap.run
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(PAIR_SLICE_STEPS // _STEPS_PER_COMMAND):
            # the same square wave of turn reversals as bench_autopilot
            set_cmd(w if (k // 50) % 2 == 0 else -w)
            k += 1
            for _ in range(_STEPS_PER_COMMAND):
                run()
        cpu["b_autopilot"] += time.process_time() - c0
        wall["b_autopilot"] += time.perf_counter() - w0
    steps = n_slices * PAIR_SLICE_STEPS
    return {key: (steps / cpu[key], steps / wall[key]) for key in cpu}


def bench_harness(aircraft: str, n_steps: int) -> float:
    """Steps/s through :class:`JSBSimAircraft` (command, run_steps(12), state())."""
    from fwca_fdm.jsbsim.aircraft import JSBSimAircraft
    from fwca_fdm.jsbsim.frames import GeodeticFrame

    config = load_aircraft_config(aircraft)
    ac = JSBSimAircraft(config, GeodeticFrame(), north_m=0.0, east_m=0.0, altitude_m=config.cruise_altitude_m,
                        heading_rad=0.0, speed_mps=config.cruise_speed_mps)
    w = config.omega_max_rps
    h = config.cruise_altitude_m
    v = config.cruise_speed_mps
    n_cmd = max(1, n_steps // _STEPS_PER_COMMAND)
    t0 = time.perf_counter()
    for k in range(n_cmd):
        ac.command(w if (k // 50) % 2 == 0 else -w, h, v)
        ac.run_steps(_STEPS_PER_COMMAND)
        ac.state()
    return n_cmd * _STEPS_PER_COMMAND / (time.perf_counter() - t0)


if __name__ == "__main__":  # pragma: no cover - manual benchmark
    import sys

    name = sys.argv[1] if len(sys.argv) > 1 else "fwca_uav"
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 240_000
    b = bench_bare(name, n)
    a = bench_autopilot(name, n)
    c = bench_harness(name, n)
    print(f"{name}: bare {b:,.0f} steps/s, autopilot {a:,.0f} steps/s, harness {c:,.0f} steps/s, "
          f"harness/autopilot {c / a:.3f}, autopilot/bare {a / b:.3f}")
