"""``adaptctl sliding-study``: the sliding paper's comparisons on the flexible-joint robot
(relay against k tanh, constant against adaptive gains, k_o against k_c, lambda, vartheta);
resumable."""

from __future__ import annotations

import sys
from pathlib import Path

from adaptctl.cli._common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, RowProgress,
                                  add_quiet, note, reports_compiles, subparser, write_png)


def add_parser(sub) -> None:
    p = subparser(sub, "sliding-study", "the sliding paper's comparisons on the flexible-"
                  "joint robot: relay against k tanh, constant against adaptive gains, "
                  "k_o against k_c (Remark 4.1), lambda and vartheta (docs/sliding.md)")
    p.add_argument("--scenario", action="append", choices=("sliding-flexjoint-nominal",
                   "sliding-flexjoint-uncertain"), help="run only this scenario (repeatable; "
                   "default both)")
    p.add_argument("--out", metavar="DIR", help="default results/sliding-study; a study "
                   "there with the same rows is resumed (DIR/SCENARIO/runs.parquet/)")
    p.add_argument("--plot", action="store_true", help="also write DIR/sliding_study.png")
    add_quiet(p)
    p.set_defaults(func=run)


@reports_compiles
def run(args) -> int:
    from adaptctl import io
    from adaptctl.studies.sliding import SCENARIOS, plot_sliding_study, sliding_study

    names = tuple(args.scenario) if args.scenario else SCENARIOS
    out = io.prepare_output_dir(Path(args.out) if args.out
                                else Path("results") / "sliding-study")
    done: list[dict] = []

    rows_seen = RowProgress("sliding study", args.quiet)

    def progress(k, total, row):
        done.append(row)
        if not args.quiet:
            extra = (f"max |e| [5, 10] s = {row['max_abs_e_5_10s']:.3g}, du/dt sign changes "
                     f"{row['sign_changes_per_s']:.3g}/s" if row["status"] == "ok"
                     else row["status"])
            rows_seen(k, total, f"{row['scenario']}: {row['change']}: {extra} "
                      f"({row['wall_s']:.2f} s)")

    with io.DirectoryLock(out, "sliding study"):
        try:
            rows = sliding_study(names, out_dir=out, progress=progress, note=note)
        except KeyboardInterrupt:
            rows_seen.close()
            print(f"interrupted: {out}/sliding_study.csv keeps every finished row ({len(done)} "
                  "in this call); run the same command again to resume", file=sys.stderr)
            return EXIT_INTERRUPTED
        rows_seen.close()
        if args.plot:
            write_png(lambda: plot_sliding_study(rows), out / "sliding_study.png")
        print(f"wrote {out}/sliding_study.csv" + (", sliding_study.png" if args.plot else ""))
        bad = [r for r in rows if r["status"] != "ok"]
        if bad:
            print(f"error: {len(bad)} run(s) stopped early, e.g. {bad[0]['scenario']} "
                  f"{bad[0]['change']}: {bad[0]['status']}", file=sys.stderr)
            return EXIT_FAILED
    return EXIT_OK
