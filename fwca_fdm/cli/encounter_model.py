"""``fwca encounter-model``: show a Bayesian-network encounter model, or sample tracks from it."""
from __future__ import annotations

from pathlib import Path

from fwca_fdm.cli.reports import FORCE_HELP
from fwca_fdm.errors import InputError

#: bounds of the command's arguments (docs/encounter_models.md)
MAX_SAMPLE = 10_000
MAX_DURATION_S = 3600
MAX_SEED = 2**32 - 1
#: cap on tracks x samples per track (memory and disk)
MAX_POINTS = 20_000_000


def _bounded(value, lo, hi, key: str):
    if not lo <= value <= hi:  # also false for NaN
        raise InputError(f"must be in {lo}..{hi}, got {value:g}", key=key)
    return value


def _summary(model) -> dict:
    variables = []
    for i, (label, q) in enumerate(zip(model.initial.labels, model.quantities)):
        edges = model.edges_si[i]
        variables.append({"label": label, "quantity": q.name.lower(), "bins": model.initial.bins[i],
                          "parents": [model.initial.labels[p] for p in model.initial.parents[i]],
                          "unit": q.si_unit, "file_unit": q.file_unit,
                          "edges_si": None if edges is None else [float(x) for x in edges],
                          "resample_rate_per_s": model.resample_rate_per_s[i]})
    return {"model": model.name, "path": model.path, "tracks_counted": int(model.initial.counts[0].sum()),
            "variables": variables,
            "transition_parents": {model.transition.labels[j]: [model.transition.labels[p]
                                                                for p in model.transition.parents[j]]
                                   for _, j in model.temporal_map}}


def cmd_encounter_model(args) -> int:
    import numpy as np

    from fwca_fdm.output import check_output_dir, output_transaction
    from fwca_fdm.pathnames import safe_component
    from fwca_fdm.scenario.encounter_model.reader import read_model
    from fwca_fdm.scenario.encounter_model.sampler import ZeroBin, sample_intruder_tracks, substeps_of
    from fwca_fdm.scenario.encounter_model.tables import DirichletPrior
    from fwca_fdm.scenario.encounter_model.tracks_csv import write_tracks_csv
    from fwca_fdm.sim.result import dumps_strict

    if args.sample is not None:
        _bounded(args.sample, 1, MAX_SAMPLE, "--sample")
    _bounded(args.duration_s, 1, MAX_DURATION_S, "--duration-s")
    if args.duration_s != int(args.duration_s):
        raise InputError(f"must be a whole number of seconds, got {args.duration_s}", key="--duration-s")
    try:
        substeps = substeps_of(args.dt_s)
    except InputError as exc:
        raise InputError(exc.problem, key="--dt-s") from None
    _bounded(args.seed, 0, MAX_SEED, "--seed")
    if args.sample is not None and args.sample * (int(args.duration_s) * substeps + 1) > MAX_POINTS:
        raise InputError(f"--sample x (duration / dt + 1) is above {MAX_POINTS:,} points; sample fewer or shorter "
                         "tracks", key="--sample")
    if args.sample is None and (args.out or args.force):
        raise InputError("only with --sample (without it the command writes nothing)",
                         key="--out" if args.out else "--force")
    model = read_model(args.model)
    if args.sample is None:
        summary = _summary(model)
        if args.json:
            print(dumps_strict(summary))
            return 0
        print(f"{model.name}: {summary['tracks_counted']:,} counted states ({model.path})")
        for v in summary["variables"]:
            edges = "categorical" if v["edges_si"] is None else \
                f"{v['edges_si'][0]:g} .. {v['edges_si'][-1]:g} {v['unit']}"
            print(f"  {v['label']:10s} {v['bins']} bins  {edges:28s} resample {v['resample_rate_per_s']:g}/s  "
                  f"parents: {', '.join(v['parents']) or '-'}")
        return 0
    out = Path(args.out) if args.out else Path("out") / safe_component(f"encounter_model_{model.name}", max_len=128)
    check_output_dir(out, "encounter_model", force=args.force)
    tracks = sample_intruder_tracks(model, args.sample, int(args.duration_s), args.dt_s,
                                    np.random.default_rng(args.seed), prior=DirichletPrior(args.prior),
                                    zero_bin=ZeroBin(args.zero_bin))
    with output_transaction(out, "encounter_model", force=args.force) as tmp:
        write_tracks_csv(model, tracks, tmp)
    rejected = int(tracks.attempts.sum()) - len(tracks)
    if args.json:
        print(dumps_strict({"model": model.name, "tracks": len(tracks), "duration_s": int(args.duration_s),
                            "dt_s": args.dt_s, "seed": args.seed, "rejected_draws": rejected, "out": str(out)}))
        return 0
    print(f"{len(tracks)} tracks of {int(args.duration_s)} s from {model.name} (seed {args.seed}, "
          f"{rejected} rejected draws) written to {out}/")
    return 0


def add_parsers(sub) -> None:
    """Register ``encounter-model``."""
    p = sub.add_parser("encounter-model", help="show an MIT LL Bayesian-network encounter model, or sample "
                                               "tracks from it (docs/encounter_models.md)")
    p.add_argument("model", help="model file, or the name of a bundled model (e.g. uncor_1200only_fwse_v1p2)")
    p.add_argument("--sample", type=int, metavar="N", help=f"sample N tracks (1..{MAX_SAMPLE}) and write them as CSV")
    p.add_argument("--duration-s", type=float, default=120.0, help=f"track length, whole seconds (1..{MAX_DURATION_S})")
    p.add_argument("--dt-s", type=float, default=1.0, help="integration step, s (1 s / dt a whole number, >= 0.001)")
    p.add_argument("--seed", type=int, default=0, help=f"random seed (0..{MAX_SEED})")
    p.add_argument("--prior", choices=["bde", "one", "none"], default="bde",
                   help="Dirichlet prior added to the counts: 1/(r q) per cell, 1 per cell, or none")
    p.add_argument("--zero-bin", choices=["zero", "uniform"], default="zero",
                   help="value of a rate in the bin straddling 0: exactly 0 (reference) or uniform")
    p.add_argument("--out", help="output folder (default out/encounter_model_<model>)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object (the model, or what was written)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_encounter_model)
