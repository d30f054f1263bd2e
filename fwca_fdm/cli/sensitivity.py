"""Command line of ``fwca sensitivity`` (argument parsing only)."""
from __future__ import annotations

from pathlib import Path

from fwca_fdm.cli.reports import FORCE_HELP, MAX_JOBS
from fwca_fdm.errors import InputError


def cmd_sensitivity(args) -> int:
    from fwca_fdm.cli.pipeline import run_sensitivity

    if not 1 <= args.jobs <= MAX_JOBS:
        raise InputError(f"must be in 1..{MAX_JOBS}, got {args.jobs}", key="jobs")
    if not 1 <= args.seeds <= 100:
        raise InputError(f"must be in 1..100, got {args.seeds}", key="seeds")
    if len(args.envelope_angles) > 37 or not all(0.0 <= a <= 180.0 for a in args.envelope_angles):
        raise InputError("at most 37 angles, each in [0, 180] deg", key="envelope-angles")
    res = run_sensitivity(Path(args.out), scenarios=args.scenarios, variants=args.variants, level=args.level,
                          envelope_angles_deg=args.envelope_angles, seeds=args.seeds, jobs=args.jobs,
                          force=args.force)
    for v, rows in res["summary"].items():
        for label, c in rows.items():
            s = c["shift_m"]
            mean = "n/a" if s["mean"] is None else f"{s['mean']:+.2f} m"
            gap = "n/a" if c["gap_m"]["mean"] is None else f"{c['gap_m']['mean']:.2f} m"
            print(f"{v:12s} {label:11s} shift {mean:>9s}  gap {gap:>8s}  failed {c['failed']}")
    print(f"written: {Path(args.out) / 'sensitivity.md'}")
    return 0


def add_parsers(sub) -> None:
    """Add ``sensitivity`` to the ``fwca`` subparsers."""
    from fwca_fdm.experiments.sensitivity import DEFAULT_ENVELOPE_ANGLES_DEG

    p = sub.add_parser("sensitivity", help="FDM realism effects one at a time and together: tornado + table")
    p.add_argument("--level", choices=["nominal", "degraded"], default="nominal",
                   help="realism level of the switched-on effects (default nominal)")
    p.add_argument("--scenarios", nargs="+", metavar="SCENARIO",
                   help="scenario files or bundled names (default: all bundled)")
    p.add_argument("--variants", nargs="+", metavar="NAME",
                   help="variants (default: paper, combined and any mended*)")
    p.add_argument("--envelope-angles", type=float, nargs="*", default=list(DEFAULT_ENVELOPE_ANGLES_DEG),
                   metavar="DEG", help="zero-offset encounters at these angles (default 60 120 180; none: empty)")
    p.add_argument("--seeds", type=int, default=1,
                   help="noise realisations per scenario, seeds seed..seed+N-1 (default 1)")
    p.add_argument("--out", default="out/sensitivity", help="output folder (default out/sensitivity)")
    p.add_argument("--jobs", type=int, default=2, help=f"worker processes (1..{MAX_JOBS}, default 2)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_sensitivity)
