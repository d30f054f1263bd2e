"""Command line: parses arguments and calls the core. No physics here."""
from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path

from fwca_fdm.cli import campaign, reports, sensitivity
from fwca_fdm.cli.reports import FORCE_HELP
from fwca_fdm.errors import InputError
from fwca_fdm.sim.result import dumps_strict


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        raise InputError(message, key=self.prog.split()[-1] if " " in self.prog else None)


def _progress_bar(total: int, desc: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", disable=not enabled, leave=False, file=sys.stderr)


def _int_in(value: int, lo: int, hi: int, key: str) -> int:
    if not lo <= value <= hi:
        raise InputError(f"must be in {lo}..{hi}, got {value}", key=key)
    return value


def _float_in(value: float, lo: float, hi: float, key: str) -> float:
    if not lo <= value <= hi:  # also false for NaN
        raise InputError(f"must be in [{lo:g}, {hi:g}], got {value}", key=key)
    return value


def cmd_run(args) -> int:
    from fwca_fdm.evaluation.runner import run_and_measure, summary_lines, write_run
    from fwca_fdm.law.registry import get_law
    from fwca_fdm.output import check_output_dir, safe_component
    from fwca_fdm.scenario.schema import load_scenario

    scenario = load_scenario(args.scenario, dense=args.dense)
    if args.transport or args.clock or args.guidance:
        from fwca_fdm.scenario.overrides import override

        scenario = override(scenario, transport=args.transport, clock=args.clock, guidance=args.guidance)
    variant = get_law(args.variant)
    if args.model not in ("kinematic", "fdm"):  # argparse choices; kept for callers of cmd_run
        raise InputError(f"unknown model {args.model!r}", key="model")
    out = Path(args.out) if args.out else Path("out") / safe_component(
        f"{scenario.name}_{args.model}_{variant.name}", max_len=128)
    check_output_dir(out, "run", force=args.force)
    show = sys.stderr.isatty() and not args.json
    bar = _progress_bar(int(round(scenario.duration_s / scenario.params.control_period_s)),
                        f"{scenario.name} {args.model}", show)
    from fwca_fdm.sim.dense import DenseOptions, run_dense, use_dense

    if use_dense(scenario, args.model, args.dense):
        log = None if args.log_interval_s is not None and args.log_interval_s < 0 else args.log_interval_s
        try:
            options = DenseOptions(log_interval_s=log)
            result = run_dense(scenario, variant, options, progress=lambda k, n: bar.update(1))
        finally:
            bar.close()
        result.write(out, force=args.force)
        summary = result.summary()
        if args.json:
            print(dumps_strict(summary))
        else:
            print(f"{summary['scenario']}  dense path, {summary['n_uav']} UAVs  variant={summary['variant']}  "
                  f"status={summary['status']}")
            print(f"  min separation {summary['min_separation_m']} m, {summary['collision_pairs']} pairs below "
                  f"2 R_s, {summary['uavs_in_danger']} UAVs entered danger mode; "
                  f"median step {summary['step_ms']['median_core']} ms (detect + law + integrate)")
            print(f"  written: {out}/")
        return 0
    try:
        result, metrics = run_and_measure(scenario, args.model, variant,
                                          progress=lambda k, n: bar.update(1))
    finally:
        bar.close()
    write_run(result, metrics, out, fmt=args.format, acmi=args.acmi, force=args.force)
    if args.json:
        print(dumps_strict(metrics))
    else:
        print("\n".join(summary_lines(metrics, scenario)))
        print(f"  written: {out}/")
    return 0


def cmd_list(args) -> int:
    from fwca_fdm.law.registry import LAWS, laws_of_kind
    from fwca_fdm.scenario.schema import bundled_scenarios, load_scenario

    print("Bundled scenarios:")
    for path in bundled_scenarios():
        sc = load_scenario(path)
        print(f"  {sc.name:18s} {sc.n} UAV, {sc.duration_s:g} s  {sc.description[:80]}")
    for kind, heading in (("variant", "Variants of the paper's law"), ("baseline", "Baselines (docs/baselines.md)")):
        print(f"{heading}:")
        for name in laws_of_kind(kind):
            print(f"  {name:14s} {LAWS[name].summary}")
    return 0


def cmd_generate(args) -> int:
    from fwca_fdm.scenario.generate import write_encounters

    if args.dense is not None:
        from fwca_fdm.scenario.dense import write_dense

        print(write_dense(Path(args.out), args.dense, seed=args.seed, density_per_km2=args.density_per_km2,
                          duration_s=args.duration_s, force=args.force))
        return 0
    paths = write_encounters(Path(args.out), count=args.count, n_uav=args.n_uav, seed=args.seed,
                             radius_m=args.radius_m, spread_m=args.spread_m, force=args.force)
    for p in paths:
        print(p)
    return 0


def cmd_autopilot(args) -> int:
    from fwca_fdm.jsbsim.aircraft import AircraftError
    from fwca_fdm.jsbsim.autopilot_design import write_autopilot_report
    from fwca_fdm.output import check_output_dir, output_transaction

    out = Path(args.out)
    check_output_dir(out, "autopilot", force=args.force)
    try:
        with output_transaction(out, "autopilot", force=args.force) as tmp:
            rep = write_autopilot_report(args.aircraft, tmp)
    except AircraftError as exc:
        raise InputError(str(exc), key="aircraft") from None
    print(f"autopilot report for {args.aircraft} written to {out}/")
    if isinstance(rep, dict):

        print(dumps_strict(rep)[:2000] if args.json else "")
    return 0


def _csv(text: str, conv, key: str) -> tuple:
    try:
        return tuple(conv(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError(f"must be a comma-separated list, got {text!r}", key=key) from None


def cmd_bench(args) -> int:
    if args.mpc:
        from fwca_fdm.report.agents import mpc_solve_times

        res = mpc_solve_times(args.mpc_scenario, rounds=args.rounds)
        if args.json:
            print(dumps_strict(res))
        else:
            print(f"MPC solve time per UAV per period ({res['scenario']}, N = {res['horizon_steps']}, "
                  f"{res['samples']} solves, median of {res['rounds']} rounds):")
            print(f"  wall clock  median {res['median_ms']:.3f} ms  p95 {res['p95_ms']:.3f} ms  max {res['max_ms']:.3f} ms")
            print(f"  thread CPU  median {res['cpu_median_ms']:.3f} ms  p95 {res['cpu_p95_ms']:.3f} ms  "
                  f"max {res['cpu_max_ms']:.3f} ms  (goal p95 <= {res['goal_ms']:g} ms: "
                  f"{'met' if res['cpu_p95_ms'] <= res['goal_ms'] else 'NOT met'})")
        return 0
    from fwca_fdm.bench.suite import run_suite

    parts = _csv(args.parts, str.strip, "--parts")
    show = sys.stderr.isatty()
    bar = _progress_bar(0, "bench", show)
    try:
        res = run_suite(parts, aircraft=args.aircraft, rounds=args.rounds, n_steps=args.steps,
                        chunk_encounters=args.chunk_encounters,
                        dense_sizes=_csv(args.dense_sizes, int, "--dense-sizes"),
                        dense_duration_s=args.dense_duration_s, bluesky_python_max_n=args.bluesky_python_max_n,
                        kinematic_budget_s=args.kinematic_budget_s,
                        progress=lambda part, k, n: bar.set_description(f"bench {part} {k}/{n or '?'}"))
    finally:
        bar.close()
    if args.json:

        print(dumps_strict(res))
        return 0
    for line in _bench_lines(res):
        print(line)
    return 0


def _bench_lines(res: dict) -> list:
    lines = []
    if "fdm" in res:
        f = res["fdm"]
        m, r = f["median"], f["ratio"]
        lines += [f"FDM stepping, {f['aircraft']}, median of {f['rounds']} interleaved rounds ({f['unit']}):",
                  f"  (a) bare model            {m['a_bare']:>10,}",
                  f"  (b) model + autopilot     {m['b_autopilot']:>10,}   (b)/(a) = {r['autopilot_over_bare']:.3f}",
                  f"  (c) one scenario ({f['scenario']}) {m['c_single']:>10,}   (c)/(a) = {r['single_over_bare']:.3f}"
                  f" (goal 0.65), (c)/(b) = {r['single_over_autopilot']:.3f}",
                  f"  (d) lockstep chunk ({f['chunk']['encounters']} x 2 UAV) {m['d_chunk']:>10,}   "
                  f"(d)/(a) = {r['chunk_over_bare']:.3f} (goal 0.8), (d)/(b) = {r['chunk_over_autopilot']:.3f}"]
    if "kinematic" in res:
        k = res["kinematic"]
        lines.append(f"Kinematic campaign: {k['encounters_per_s_per_core']:,} encounters/s per core "
                     f"(2 UAV, {k['duration_s']:g} s; goal {k['goal']:,})")
    if "dense" in res:
        lines.append(f"Dense airspace ({res['dense']['duration_s']:g} s, combined):")
        for d in res["dense"]["runs"]:
            if "error" in d:
                lines.append(f"  {d['args']}: {d['error']}")
                continue
            s, c = d["step_ms_median"], d["step_cpu_ms_median"]
            lines.append(f"  N = {d['n']:>6,}: detect + law + integrate {s['core']:.2f} ms wall, {c['core']:.2f} ms CPU "
                         f"(detect {c['detect']:.2f}, law {c['law']:.2f}, integrate {c['integrate']:.2f}), "
                         f"metrics {c['track']:.2f} ms CPU, peak RSS {d['peak_rss_mb']:.0f} MB")
    if "bluesky" in res:
        b = res["bluesky"]
        if not b["available"]:
            lines.append(f"BlueSky: {b['note']}")
        for rec in b.get("runs", []):
            for impl in ("python", "c"):
                x = rec.get(impl, {})
                if x.get("available"):
                    lines.append(f"  BlueSky {impl:6s} N = {rec['n']:>6,}: {x['bluesky_ms']:.1f} ms vs fwca "
                                 f"{x['fwca_detect_ms']:.2f} ms ({x['ratio_bluesky_over_fwca']}x), "
                                 f"agreement {100 * x['agreement']:.1f} %")
    return lines


#: argument bounds of ``fwca bench`` (docs/scenarios.md, "Command bounds")
MAX_BENCH_ROUNDS = 100
MAX_BENCH_STEPS = 10_000_000


def _add_parsers(sub) -> None:
    from fwca_fdm.law.registry import LAWS

    p = sub.add_parser("run", help="fly one scenario with one model and variant (or baseline)")
    p.add_argument("scenario", help="scenario file, or the name of a bundled scenario")
    p.add_argument("--model", choices=["kinematic", "fdm"], default="kinematic")
    p.add_argument("--variant", default="paper", help=f"variant or baseline, one of: {', '.join(LAWS)}")
    p.add_argument("--out", help="output folder (default out/<scenario>_<model>_<variant>)")
    p.add_argument("--format", choices=["csv", "npz"], default="csv", help="time-series format")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.add_argument("--acmi", action="store_true",
                   help="also write replay.acmi (Tacview ACMI 2.2) into the output folder")
    p.add_argument("--transport", choices=["inprocess", "udp"],
                   help="override [comms] transport (udp: one agent per UAV on 127.0.0.1)")
    p.add_argument("--clock", choices=["lockstep", "realtime"],
                   help="override [comms] clock of the UDP agents (implies --transport udp)")
    p.add_argument("--guidance", choices=["l1", "mpc"], help="override [guidance] kind")
    dense = p.add_mutually_exclusive_group()
    dense.add_argument("--dense", dest="dense", action="store_true", default=None,
                       help="sparse neighbour pairs and streaming metrics (kinematic; automatic above "
                            "200 UAVs)")
    dense.add_argument("--no-dense", dest="dense", action="store_false", help="never take the dense path")
    p.add_argument("--log-interval-s", type=float, default=1.0,
                   help="dense path: trajectory log interval, s (0 = every 10 ms sample, -1 = off)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("list", help="list bundled scenarios and variants")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("generate", help="write seeded random encounter scenarios")
    p.add_argument("--out", required=True, help="folder for the TOML files")
    p.add_argument("--count", type=int, default=10, help="number of scenarios (1..10000)")
    p.add_argument("--n-uav", type=int, default=2, help="UAVs per scenario (2..50)")
    p.add_argument("--seed", type=int, default=0, help="random seed (0..1000000)")
    p.add_argument("--radius-m", type=float, default=500.0, help="start distance from the centre, m (100..50000)")
    p.add_argument("--spread-m", type=float, default=40.0, help="aim-point spread, m (0..radius)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--dense", type=int, metavar="N",
                   help="write one dense-airspace scenario of N UAVs instead (uniform density, random headings)")
    p.add_argument("--density-per-km2", type=float, default=16.0, help="--dense: UAVs per km^2")
    p.add_argument("--duration-s", type=float, default=60.0, help="--dense: duration, s")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("autopilot", help="design check of the FDM autopilot -> reports/autopilot")
    p.add_argument("--aircraft", default="fwca_uav")
    p.add_argument("--out", default="reports/autopilot")
    p.add_argument("--json", action="store_true")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_autopilot)

    p = sub.add_parser("bench", help="speed: FDM ratios to bare stepping, kinematic campaign, dense airspace, "
                                     "BlueSky")
    p.add_argument("--parts", default="fdm,kinematic,dense,bluesky",
                   help="comma-separated subset of fdm,kinematic,dense,bluesky")
    p.add_argument("--aircraft", default="fwca_uav")
    p.add_argument("--rounds", type=int, default=3, help="interleaved FDM rounds (medians)")
    p.add_argument("--steps", type=int, default=60_000, help="FDM steps per (a)/(b) sample")
    p.add_argument("--chunk-encounters", type=int, default=40, help="two-UAV encounters in the lockstep chunk")
    p.add_argument("--dense-sizes", default="100,1000,5000", help="comma-separated UAV counts")
    p.add_argument("--dense-duration-s", type=float, default=60.0)
    p.add_argument("--bluesky-python-max-n", type=int, default=1000,
                   help="largest N for BlueSky's O(N^2) Python detector (its C++ one runs at every N)")
    p.add_argument("--kinematic-budget-s", type=float, default=20.0,
                   help="time budget of the kinematic campaign measurement (chunks grow 4x until a quarter of it)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--mpc", action="store_true", help="measure the MPC solve time per UAV per period instead")
    p.add_argument("--mpc-scenario", default="paper_three_uav", help="scenario flown for --mpc (kinematic)")
    p.set_defaults(func=cmd_bench)

    from fwca_fdm.cli import agents as agents_cli
    agents_cli.add_parsers(sub)
    from fwca_fdm.cli import bluesky as bluesky_cli
    bluesky_cli.add_parsers(sub)

    reports.add_parsers(sub)
    campaign.add_parsers(sub)
    sensitivity.add_parsers(sub)


def build_parser() -> argparse.ArgumentParser:
    """The ``fwca`` argument parser."""
    parser = _Parser(prog="fwca", description="Evaluate an emergency collision-avoidance law "
                     "for fixed-wing UAVs in a kinematic model and in JSBSim.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_parsers(sub)
    return parser


class _Terminated(Exception):
    """SIGTERM, turned into an exception so that temporary output is cleaned up."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def main(argv: list | None = None) -> int:
    """Entry point: exit 0 on a completed (or failed) run, 2 on bad input, 1 on an internal
    failure, 130 on Ctrl-C, 143 on SIGTERM, 141 when stdout is closed early."""
    import signal
    import threading

    old_term = None
    if threading.current_thread() is threading.main_thread():
        old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except _Terminated:
        print("fwca: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:
        # the reader went away (`fwca list | head`): as a tool killed by SIGPIPE, quietly
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    except InputError as exc:
        print(f"fwca: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fwca: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence
        print(f"fwca: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("FWCA_DEBUG"):
            traceback.print_exc()
        return 1
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
