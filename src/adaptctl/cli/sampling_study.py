"""``adaptctl sampling-study SCENARIO --eps ... --Ts ...``: the sampled-data loop's tracking
error against the continuous-time loop's, over a grid of sampling periods; resumable."""

from __future__ import annotations

import sys
from pathlib import Path

from adaptctl.cli._common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, SCENARIO_HELP,
                                  RowProgress, add_quiet, add_set, floats, note,
                                  reports_compiles, subparser, write_png)


def add_parser(sub) -> None:
    p = subparser(sub, "sampling-study", "sweep the sampling period Ts for a few eps: "
                  "tracking error of the sampled-data loop against the continuous-time one "
                  "(docs/sampled_data.md)")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--eps", required=True, help="comma-separated eps values")
    p.add_argument("--Ts", required=True, help="comma-separated sampling periods [s]")
    p.add_argument("--last", type=float, default=10.0,
                   help="the error window: the last LAST seconds of the horizon (default 10)")
    add_set(p)
    p.add_argument("--out", metavar="DIR", help="default results/SCENARIO-sampling; a study "
                   "there with the same settings is resumed, one with other settings refused")
    p.add_argument("--plot", action="store_true", help="also write DIR/sampling.png")
    add_quiet(p)
    p.set_defaults(func=run)


@reports_compiles
def run(args) -> int:
    from adaptctl import io
    from adaptctl.scenarios import get, parse_assignments
    from adaptctl.studies import plot_sampling_study, sampling_study

    sc = get(args.scenario)
    eps = floats(args.eps, "eps")
    Ts = floats(args.Ts, "Ts")
    overrides = parse_assignments(args.set)
    sc.resolve(overrides)
    out = io.prepare_output_dir(Path(args.out) if args.out
                                else Path("results") / f"{sc.name}-sampling")
    done = []

    rows_seen = RowProgress("sampling study", args.quiet)

    def progress(k, total, row):
        done.append(row)
        if not args.quiet:
            rows_seen(k, total, f"eps = {row['eps']:g}, Ts = {row['Ts']:g} (Ts/eps = "
                  f"{row['Ts_over_eps']:.3g}): rms e = {row['rms_e']:.3g} (continuous "
                  f"{row['rms_e_cont']:.3g}), max |e| = {row['max_abs_e']:.3g} "
                  f"({row['status']}, {row['wall_s']:.2f} s)")

    with io.DirectoryLock(out, "sampling study"):
        if not args.quiet:
            print(f"{sc.name}: {len(eps)} x {len(Ts)} sampled-data runs and {len(eps)} "
                  f"continuous-time runs -> {out}/sampling.csv, runs.parquet/ (resumes if "
                  "interrupted)", file=sys.stderr)
        try:
            st = sampling_study(sc, eps, Ts, overrides=overrides, last=args.last,
                                out_dir=out, progress=progress, note=note)
        except KeyboardInterrupt:
            rows_seen.close()
            print(f"interrupted: {out}/sampling.csv keeps every finished row ({len(done)} in "
                  "this call); run the same command again to resume", file=sys.stderr)
            return EXIT_INTERRUPTED
        rows_seen.close()
        for e in sorted({r["eps"] for r in st.rows}):
            on = st.onset(e)
            rows = sorted((x for x in st.rows if x["eps"] == e), key=lambda x: x["Ts"])
            print(f"eps = {e:g}: rms e over the last {args.last:g} s, continuous "
                  f"{rows[0]['rms_e_cont']:.3g}; sampled " + ", ".join(
                      f"Ts {r['Ts']:g}: {r['rms_e']:.3g}" for r in rows)
                  + ("; above twice the continuous from Ts = "
                     f"{on:g} (Ts/eps = {on / e:.3g})" if on == on else
                     "; within twice the continuous on the whole grid"))
        if args.plot:
            write_png(lambda: plot_sampling_study(st), out / "sampling.png")
        print(f"wrote {out}/sampling.csv, sampling.json" + (", sampling.png" if args.plot
                                                             else ""))
        bad = [r for r in st.rows if r["status"] != "ok"]
        if bad:
            print(f"error: {len(bad)} run(s) stopped early (status column of sampling.csv), "
                  f"e.g. eps = {bad[0]['eps']:g}, Ts = {bad[0]['Ts']:g}: {bad[0]['status']}",
                  file=sys.stderr)
            return EXIT_FAILED
    return EXIT_OK
