"""Command line of ``fwca agents`` (argument parsing only)."""
from __future__ import annotations

import math
from pathlib import Path

from fwca_fdm.cli.reports import FORCE_HELP
from fwca_fdm.errors import InputError


def cmd_agents(args) -> int:
    from fwca_fdm.cli.pipeline import build_agents_report, resolve_variants

    if not 1 <= args.rounds <= 20:
        raise InputError(f"must be in [1, 20], got {args.rounds}", key="rounds")
    if not (math.isfinite(args.realtime_s) and 1.0 <= args.realtime_s <= 120.0):
        raise InputError(f"must be in [1, 120] s, got {args.realtime_s}", key="realtime-s")
    summary = build_agents_report(Path(args.out), scenarios=args.scenarios or None,
                                  realtime_scenarios=args.realtime, realtime_duration_s=args.realtime_s,
                                  with_fdm=not args.no_fdm, solve_rounds=args.rounds,
                                  variants=tuple(resolve_variants(args.variants, ("paper", "combined"))),
                                  force=args.force)
    st = summary["solve_times"]
    print(f"MPC solve time: median {st['median_ms']:.3f} ms, p95 {st['p95_ms']:.3f} ms per UAV per period")
    eq = sum(r["equal"] for r in summary["transport"])
    print(f"lockstep UDP equal to in-process on {eq} of {len(summary['transport'])} runs")
    print(f"written: {Path(args.out) / 'index.md'}")
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("agents", help="L1 vs MPC and in-process vs UDP agents report")
    p.add_argument("scenarios", nargs="*", help="scenario files or bundled names (default: all bundled)")
    p.add_argument("--out", default="out/agents", help="output folder")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--realtime-s", type=float, default=10.0,
                   help="wall-clock length of each real-time run, s (1..120)")
    p.add_argument("--no-fdm", action="store_true", help="kinematic model only")
    p.add_argument("--realtime", nargs="+", default=["paper_two_uav", "paper_three_uav"],
                   help="scenarios flown in real time (shortened, see docs/guidance.md)")
    p.add_argument("--variants", nargs="+", help="law variants of the L1-vs-MPC table (default: paper combined)")
    p.add_argument("--rounds", type=int, default=3, help="rounds of the MPC solve-time measurement")
    p.set_defaults(func=cmd_agents)
