"""Command line of ``fwca compare``, ``fwca report`` and ``fwca sweep`` (argument parsing only)."""
from __future__ import annotations

from pathlib import Path

from fwca_fdm.errors import InputError

#: largest --jobs
MAX_JOBS = 64
#: names at the top of a report folder besides the scenario folders: its own files, the autopilot
#: report and the other commands' outputs it links (a scenario folder must not take one;
#: tests/test_faults.py checks this list against a report)
REPORT_TOP_NAMES = ("index.md", "summary.json", "claims_separation_vs_angle.png", "baselines_comparison.png",
                    "autopilot", "sweep", "campaigns", "campaign_runs", "sensitivity", "agents")
FORCE_HELP = ("write into a non-empty folder that is not this command's output; files of the same names "
              "are replaced, no other file is ever deleted")


def _jobs(args) -> int:
    if not 1 <= args.jobs <= MAX_JOBS:
        raise InputError(f"must be in 1..{MAX_JOBS}, got {args.jobs}", key="jobs")
    return args.jobs


def cmd_compare(args) -> int:
    from fwca_fdm.cli.pipeline import compare, resolve_models, resolve_variants
    from fwca_fdm.pathnames import safe_component
    from fwca_fdm.scenario.files import load_scenario

    scenario = load_scenario(args.scenario)
    variants = resolve_variants(args.variant, ("paper", "combined"))
    models = resolve_models(args.models)
    out = Path(args.out) if args.out else Path("out") / safe_component(f"compare_{scenario.name}", max_len=128)
    path = compare(scenario, variants, models, out, jobs=_jobs(args), acmi=args.acmi, force=args.force)
    print(f"written: {path}")
    return 0


def cmd_report(args) -> int:
    from fwca_fdm.cli.pipeline import build_report, resolve_models, resolve_variants
    from fwca_fdm.law.registry import LAWS
    from fwca_fdm.pathnames import safe_component
    from fwca_fdm.scenario.files import bundled_scenarios, load_scenario

    specs = args.scenarios if args.scenarios else bundled_scenarios()
    scenarios, seen = [], {}
    for spec in specs:  # every scenario is validated before anything runs or is written
        sc = load_scenario(spec)
        if sc.name in seen:
            if Path(seen[sc.name]).resolve() != Path(sc.source).resolve():
                raise InputError(f"scenario name {sc.name!r} is also the name of {seen[sc.name]}; "
                                 "names must be unique in a report", key="name", file=sc.source)
            continue
        seen[sc.name] = sc.source
        if safe_component(sc.name).lower() in REPORT_TOP_NAMES:
            raise InputError(f"scenario name {sc.name!r} is taken by the report's own {sc.name!r}; rename the "
                             "scenario", key="name", file=sc.source)
        scenarios.append(sc)
    variants = resolve_variants(args.variants, tuple(LAWS))
    models = resolve_models(args.models)
    summary = build_report(scenarios, variants, models, Path(args.out), jobs=_jobs(args), claims=args.claims, force=args.force)
    for c in (summary["claims"] or {}).get("claims", []):
        for r in c["rows"]:
            frac = "n/a" if r["fraction_held"] is None else f"{100 * r['fraction_held']:.0f} %"
            print(f"claim {c['key']:9s} {r['variant']:18s} {r['model']:9s}: held in {r['n_held']}/{r['n_members']}"
                  f" ({frac}), min separation median {r['min_separation_m']['median']} m")
    print(f"written: {Path(args.out) / 'index.md'}")
    return 0


def cmd_sweep(args) -> int:
    from fwca_fdm.cli.pipeline import resolve_models, resolve_variants, run_sweep
    from fwca_fdm.experiments.sweep import DEFAULT_VARIANTS

    variants = resolve_variants(args.variants, DEFAULT_VARIANTS)
    models = resolve_models(args.models)
    summary = run_sweep(variants, models, Path(args.out), n_angles=args.angles, n_offsets=args.offsets,
                        max_offset_m=args.max_offset_m, speed_ratios=args.speed_ratios,
                        min_angle_deg=args.min_angle_deg, jobs=_jobs(args), force=args.force)
    for r in summary["table"]:
        frac = "n/a" if r["collision_fraction"] is None else f"{100 * r['collision_fraction']:.0f} %"
        print(f"{r['variant']:14s} {r['model']:9s} ratio {r['speed_ratio']:g}: collisions {r['n_collision']}"
              f"/{r['n_cells']} ({frac})")
    print(f"written: {Path(args.out) / 'sweep.md'}")
    return 0


def add_parsers(sub) -> None:
    """Add ``compare``, ``report`` and ``sweep`` to the ``fwca`` subparsers."""
    from fwca_fdm.law.registry import LAWS

    models_help = "models to run (default: kinematic fdm; kinematic only if the FDM backend is missing)"
    p = sub.add_parser("compare", help="one scenario in both models, side by side, with figures")
    p.add_argument("scenario", help="scenario file, or the name of a bundled scenario")
    p.add_argument("--variant", action="append", metavar="NAME",
                   help=f"variant or baseline (repeatable; default paper and combined); one of: {', '.join(LAWS)}")
    p.add_argument("--models", nargs="+", metavar="MODEL", help=models_help)
    p.add_argument("--out", help="output folder (default out/compare_<scenario>)")
    p.add_argument("--acmi", action="store_true", help="also write replay.acmi (Tacview) with every run")
    p.add_argument("--jobs", type=int, default=2, help=f"worker processes (1..{MAX_JOBS}, default 2)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("report", help="every bundled scenario x variant x model: reports/index.md")
    p.add_argument("--out", default="reports", help="report folder (default reports)")
    p.add_argument("--variants", nargs="+", metavar="NAME", help="variants and baselines (default: all)")
    p.add_argument("--models", nargs="+", metavar="MODEL", help=models_help)
    p.add_argument("--scenarios", nargs="+", metavar="SCENARIO",
                   help="scenario files or bundled names (default: all bundled)")
    p.add_argument("--claims", choices=("full", "small", "off"), default="full",
                   help="judge the paper's claims over families of reconstructions: full (default), small "
                        "(a few members each, quick look), off")
    p.add_argument("--jobs", type=int, default=2, help=f"worker processes (1..{MAX_JOBS}, default 2)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("sweep", help="two-UAV encounters over encounter angle x miss offset")
    p.add_argument("--variants", nargs="+", metavar="NAME",
                   help="variants or baselines, e.g. mvp vo (default: paper combined)")
    p.add_argument("--models", nargs="+", metavar="MODEL", help=models_help)
    p.add_argument("--angles", type=int, default=7, help="number of encounter angles (default 7)")
    p.add_argument("--min-angle-deg", type=float, default=30.0,
                   help="smallest encounter angle, deg (default 30; 0 = same heading needs a speed ratio != 1)")
    p.add_argument("--offsets", type=int, default=7, help="number of offsets (default 7)")
    p.add_argument("--max-offset-m", type=float, default=60.0, help="offsets span -M..M m (default 60)")
    p.add_argument("--speed-ratios", type=float, nargs="+", default=[1.0], metavar="R",
                   help="speed ratios V_B / V_A (default 1)")
    p.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    p.add_argument("--jobs", type=int, default=2, help=f"worker processes (1..{MAX_JOBS}, default 2)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_sweep)
