"""``adaptctl study SCENARIO --eps ... [--d ...]``: the eps study of Khalil's slides 22, 25
and 47 (mean-square tracking error, the output- against state-feedback gap); resumable."""

from __future__ import annotations

import sys
from pathlib import Path

from adaptctl.cli._common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, SCENARIO_HELP,
                                  WORKERS_HELP, RowProgress, add_quiet, add_set, floats, note,
                                  reports_compiles, subparser, write_png)


def add_parser(sub) -> None:
    p = subparser(sub, "study", "sweep eps (and a disturbance bound d): mean-square "
                  "tracking error and the output- vs state-feedback gap (slides 22, 25, 47)")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--eps", required=True, help="comma-separated eps values")
    p.add_argument("--d", default="0", help="comma-separated disturbance bounds (default 0)")
    p.add_argument("--t-skip", type=float, default=None,
                   help="start of the error window [s] (default 20%% of the horizon)")
    add_set(p)
    p.add_argument("--out", metavar="DIR", help="default results/SCENARIO-study; a study "
                   "there with the same settings is resumed, one with other settings refused")
    p.add_argument("--plot", action="store_true", help="also write DIR/study.png")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="W", help=WORKERS_HELP)
    g.add_argument("--dask", metavar="ADDRESS", help="run the output-feedback points on the "
                   "Dask cluster whose scheduler is at ADDRESS (tcp://host:port)")
    add_quiet(p)
    p.set_defaults(func=run)


@reports_compiles
def run(args) -> int:
    from adaptctl import io
    from adaptctl.scenarios import get, parse_assignments
    from adaptctl.studies import epsilon_study, plot_epsilon_study

    sc = get(args.scenario)
    eps = floats(args.eps, "eps")
    ds = floats(args.d, "d")
    overrides = parse_assignments(args.set)
    sc.resolve(overrides)
    out = io.prepare_output_dir(Path(args.out) if args.out else Path("results") / f"{sc.name}-study")
    done = []

    rows_seen = RowProgress("study", args.quiet)

    def progress(k, total, row):
        done.append(row)
        if not args.quiet:
            rows_seen(k, total, f"eps = {row['eps']:g}, d = {row['d']:g}: mean e^2 = "
                  f"{row['mse']:.3g}, sup|y_of - y_sf| = {row['sup_dev_y']:.3g} "
                  f"({row['status']}, {row['wall_s']:.1f} s)")

    with io.DirectoryLock(out, "study"):
        if not args.quiet:
            print(f"{sc.name}: {len(eps)} x {len(ds)} output-feedback runs and {len(ds)} "
                  f"state-feedback runs -> {out}/study.csv, runs.parquet/ (resumes if "
                  "interrupted)",
                  file=sys.stderr)
        try:
            st = epsilon_study(sc, eps, ds, overrides=overrides, t_skip=args.t_skip,
                               out_dir=out, progress=progress, note=note,
                               workers=args.workers, dask=args.dask)
        except KeyboardInterrupt:
            rows_seen.close()
            print(f"interrupted: {out}/study.csv keeps every finished row ({len(done)} in "
                  "this call); run the same command again to resume", file=sys.stderr)
            return EXIT_INTERRUPTED
        rows_seen.close()
        for d in sorted({r["d"] for r in st.rows}):
            print(f"d = {d:g}: slopes vs log(eps): mean e^2 {st.slope(d):.2f}, sup|y_of - y_sf| "
                  f"{st.slope(d, 'sup_dev_y'):.2f}; mean e^2 "
                  + ", ".join(f"eps {r['eps']:g}: {r['mse']:.3g}"
                              for r in sorted((x for x in st.rows if x["d"] == d),
                                              key=lambda x: x["eps"])))
        if args.plot:
            write_png(lambda: plot_epsilon_study(st), out / "study.png")
        print(f"wrote {out}/study.csv, study.json, runs.parquet/" + (", study.png" if args.plot else ""))
        bad = [r for r in st.rows if r["status"] != "ok"]
        if bad:  # as adaptctl sweep: the table is written, the exit status says not all ran
            print(f"error: {len(bad)} of {len(st.rows)} runs stopped early (status column), "
                  f"e.g. eps = {bad[0]['eps']:g}, d = {bad[0]['d']:g}: {bad[0]['status']}",
                  file=sys.stderr)
            return EXIT_FAILED
    return EXIT_OK
