"""``hover-gs sweep``: a mission over a grid of settings and seeds, in parallel (docs/sweeps.md)."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="fly a mission over a grid of parameters and seeds in parallel; CSV, markdown table and plot",
        description="Fly MISSION (a mission file or shipped name, or a sweep definition missions/sweeps/*.toml) "
        "once per grid point and seed, in lockstep, in parallel worker processes (or on a Dask cluster). "
        "Writes sweep.csv (one row per run: the set values, the seed, the run's metrics.json flattened), "
        "sweep.md (per grid point: median and worst over the seeds) and sweep.png.",
    )
    p.add_argument("mission", nargs="?", metavar="MISSION", help="mission file or shipped name, or a sweep .toml")
    p.add_argument("--spec", metavar="FILE", help="a sweep definition (missions/sweeps/NAME.toml or a path)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=V1,V2",
                   help="an axis of the grid: a law parameter (k1), a setting (link_profile, delay_compensation, "
                   "alloc_direction, estimator, fidelity, duration), a path (initial.vx, vehicle.motor.time_constant_s) "
                   "or phase[i].NAME; repeat for more axes (their cartesian product)")
    p.add_argument("--seeds", metavar="LIST", help="seeds, e.g. 1-10 or 1,3,5 (default: the mission's)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: one per core)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="run on a Dask distributed scheduler, e.g. tcp://10.0.0.5:8786 (pip install "
                   "'hovercraft-gs[cluster]')")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="--cluster: give up reaching the scheduler after S seconds (default 10)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/<date-time>-sweep-<name>)")
    p.add_argument("--keep-runs", action="store_true", help="keep each run's folder (trace, tlog, metrics) "
                   "under DIR/runs/")
    p.add_argument("--metric", dest="metric_keys", action="append", default=[], metavar="KEY",
                   help="a sweep.md column (a sweep.csv key, e.g. summary.settling_time_s); repeatable")
    p.add_argument("--no-plots", action="store_true", help="no sweep.png")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import UserError
    from ..sweep.run import run_sweep, say, sweep_for_mission
    from ..sweep.spec import is_spec, load_spec

    spec = args.spec
    if spec is None and args.mission and is_spec(args.mission):
        spec = args.mission
    elif spec is not None and args.mission:
        raise UserError("give either MISSION or --spec FILE, not both")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers: must be >= 1, got {args.workers}")
    if args.workers is not None and args.cluster:
        raise UserError("--workers: not with --cluster (the cluster's workers run the grid)")
    from . import finite_seconds

    finite_seconds(args.connect_timeout, "--connect-timeout")
    if spec is not None:
        sweep = load_spec(spec, extra_sets=args.sets, seeds=args.seeds)
    elif args.mission:
        sweep = sweep_for_mission(args.mission, args.sets, args.seeds)
    else:
        raise UserError("give a MISSION (file or shipped name) or --spec FILE")
    if args.metric_keys:
        sweep.metrics = list(args.metric_keys)
    quiet = args.quiet or not sys.stderr.isatty()
    res = run_sweep(sweep, out=args.out, workers=args.workers, cluster=args.cluster, keep_runs=args.keep_runs,
                    quiet=quiet, plots=not args.no_plots, connect_timeout_s=args.connect_timeout)
    if not args.quiet:
        n = len(res["results"])
        where = f"cluster {args.cluster}" if args.cluster else f"{res['workers']} worker(s)"
        say(f"{n} runs on {where} in {res['wall_s']:.1f} s wall -> {res['out']}/sweep.csv, sweep.md"
            + ("" if args.no_plots else ", sweep.png"))
    for r in res["failed"][:5]:
        print(f"hover-gs: sweep: run {r['run']} (point {r['point']}, seed {r['seed']}) failed: {r['error']}",
              file=sys.stderr)
    return 1 if res["failed"] else 0
