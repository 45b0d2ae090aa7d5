"""``adaptctl sweep SCENARIO``: grids and Monte Carlo draws over a scenario's parameters, one
row per run in ``DIR/runs.parquet``, on the local cores or a Dask cluster; resumable."""

from __future__ import annotations

import math
import sys

from adaptctl.cli._common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, WORKERS_HELP,
                                  add_component, add_force, add_quiet, add_set, add_strict,
                                  check_start, components, reports_compiles, subparser)
from adaptctl.errors import ParameterError


def add_parser(sub) -> None:
    p = subparser(sub, "sweep", "grids and Monte Carlo draws over a scenario's parameters "
                  "on the local cores or a Dask cluster: one row per run in "
                  "DIR/runs.parquet, resumable (docs/sweeps.md)")
    p.add_argument("scenario", metavar="SCENARIO",
                   help="a scenario name (see `adaptctl list`) or a scenario file FILE.toml")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="sweep NAME over these values (repeatable: a cartesian product, the "
                   "last --grid varying fastest)")
    p.add_argument("--random", action="append", default=[],
                   metavar="NAME=uniform(lo,hi)|normal(mu,sigma)",
                   help="draw NAME from this distribution, n times per grid point "
                   "(repeatable)")
    p.add_argument("-n", type=int, default=None, metavar="N",
                   help="draws per grid point (default 1)")
    p.add_argument("--seed", type=int, default=0, help="run r draws from "
                   "numpy.random.default_rng([seed, r]) (default 0)")
    p.add_argument("--feedback", choices=("output", "state"), default="output",
                   help="output feedback (default) or the state-feedback comparison mode")
    add_set(p, "fix a scenario parameter for every run (repeatable)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="write DIR/study.json and DIR/runs.parquet/ (part files)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="W", help=WORKERS_HELP)
    g.add_argument("--dask", metavar="ADDRESS",
                   help="run on the Dask cluster whose scheduler is at ADDRESS "
                   "(tcp://host:port)")
    p.add_argument("--resume", action="store_true",
                   help="continue the study in DIR: only the missing runs are done; a "
                   "changed definition is refused")
    p.add_argument("--keep-runs", metavar="R1,R2,...", help="also write the trajectories "
                   "of these runs to DIR/trajectories/run-NNNNNN.csv")
    p.add_argument("--keep-worst", type=int, default=0, metavar="K", help="also write the "
                   "trajectories of the K runs with the largest |--by| metric")
    p.add_argument("--by", default="rms_error_last_10s", metavar="METRIC",
                   help="the metric column that ranks the worst runs (default "
                   "rms_error_last_10s)")
    add_component(p)
    add_force(p)
    add_strict(p)
    add_quiet(p)
    p.set_defaults(func=run)


@reports_compiles
def run(args) -> int:
    """Exit 0 if every run is ok, 1 if some diverged or were invalid (the table is written),
    130 on Ctrl-C (the finished runs are written); bad input raises
    :class:`ParameterError` (exit 2)."""
    from adaptctl.scenarios import get, parse_assignments
    from adaptctl.studies.sweep import SweepInterrupted, sweep
    from adaptctl.studies.sweep_store import PARTS

    def note(text):
        if not args.quiet:
            print(f"note: {text}", file=sys.stderr)

    scenario = args.scenario
    comps = components(args.component)
    if comps:
        scenario = get(args.scenario).with_components(**comps)
    # the base point (defaults and --set); the swept values are not checked run by run
    sc = get(scenario) if isinstance(scenario, str) else scenario
    check_start(sc.build(parse_assignments(args.set), args.feedback)[0], args.strict)
    try:
        res = sweep(scenario, grid=args.grid, random=args.random, n=args.n,
                    seed=args.seed, feedback=args.feedback,
                    overrides=parse_assignments(args.set), out_dir=args.out,
                    resume=args.resume, workers=args.workers, dask=args.dask,
                    progress=not args.quiet, note=note,
                    keep_runs=run_list(args.keep_runs), keep_worst=args.keep_worst,
                    by=args.by)
    except SweepInterrupted as exc:
        r = exc.result
        print(f"interrupted: {r.out}/{PARTS} keeps {r.table.num_rows} of "
              f"{r.definition.n_runs} runs; run the same command with --resume to finish",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    nfail = res.failures
    rate = res.new_runs / res.wall_time if res.wall_time > 0 else math.nan
    print(f"wrote {res.out}/study.json, {PARTS}: {res.table.num_rows} runs "
          f"({res.new_runs} new, {rate:.0f} runs/s on {res.backend}), {nfail} not ok")
    if nfail:
        st = res.table.column("status").to_pylist()
        i = next(i for i, s in enumerate(st) if s != "ok")
        print(f"error: {nfail} run(s) stopped early or were invalid (status column), e.g. run "
              f"{res.table.column('run')[i].as_py()}: {st[i]}: "
              f"{res.table.column('message')[i].as_py()}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def run_list(text: str | None) -> list[int]:
    """``--keep-runs 0,17,512`` -> [0, 17, 512]."""
    if not text:
        return []
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"--keep-runs expects comma-separated run indices, got {text!r}",
                             hint="e.g. --keep-runs 0,17,512") from None
