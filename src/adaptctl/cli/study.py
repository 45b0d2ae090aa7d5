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


#: (column, what it measures, the lecture's statement) for the orders in eps
ORDERS_IN_EPS = (
    ("sup_dev_y_after", "sup|y_of - y_sf| over [t_skip, T]", "-> 0 as eps -> 0 (slide 25)"),
    ("sup_dev_y", "sup|y_of - y_sf| over [0, T]", "-> 0 as eps -> 0 (slide 25)"),
    ("eta_after", "sup|eta| over [t_skip, T]", "O(eps) after the peaking (slides 23-24)"),
    ("mse", "mean e^2 over [t_skip, T]", "O(eps) (slides 22, 29)"),
    ("mse_all", "mean e^2 over [0, T]", "O(eps) + V(0)/T (slides 22, 29)"),
    ("T1", "T1, the last time saturated", "finite (slide 29)"),
)
#: the same for the orders in d (at the smallest eps)
ORDERS_IN_D = (
    ("mse", "mean e^2 over [t_skip, T]", "O(eps + d) (slide 47)"),
    ("ball_e", "sup|e| over the last quarter", "O(sqrt(d)) under PE (slide 47)"),
    ("ball_theta", "sup|theta~| over the last quarter", "O(sqrt(d)) under PE (slide 47)"),
)


def theorem_table(st) -> str:
    """The study's measured orders, ``T1``, ``eta`` and rates beside the lecture's
    statements, as printed by ``adaptctl study`` (one block per ``d``)."""
    ts = st.settings["t_skip"]
    lines = []
    ds = sorted({r["d"] for r in st.rows})
    for d in ds:
        rows = sorted((x for x in st.rows if x["d"] == d), key=lambda x: x["eps"])
        lines.append(f"d = {d:g} (t_skip = {ts:g} s, T = {st.settings['T']:g} s); orders in "
                     "eps, fitted only where the quantity increases with eps:")
        for key, what, claim in ORDERS_IN_EPS:
            lines.append(f"  {what:<36} slope {st.order(key, d)}   lecture: {claim}")
        lines.append(f"  {'eps':>9} {'T1 [s]':>9} {'eta_after':>10} {'rate of e [1/s]':>20} "
                     f"{'rate of theta~ [1/s]':>21}")
        for r in rows:
            lines.append(f"  {r['eps']:>9.3g} {_num(r['T1'], '.4g'):>9} "
                         f"{_num(r['eta_after'], '.3g'):>10} "
                         f"{_rate(r['rate_e'], r['rate_e_ci']):>20} "
                         f"{_rate(r['rate_theta'], r['rate_theta_ci']):>21}")
        sf = st.settings.get("state_feedback", {}).get(d)
        if sf:
            lines.append(f"  {'state fb':>9} {_num(sf['T1'], '.4g'):>9} {'-':>10} "
                         f"{_rate(sf['rate_e'], sf['rate_e_ci']):>20} "
                         f"{_rate(sf['rate_theta'], sf['rate_theta_ci']):>21}")
    if sum(d > 0 for d in ds) >= 2:
        eps = min(r["eps"] for r in st.rows)
        lines.append(f"orders in d at eps = {eps:g}, over d > 0 where the quantity increases:")
        for key, what, claim in ORDERS_IN_D:
            lines.append(f"  {what:<36} slope {st.d_order(key, eps)}   lecture: {claim}")
    if st.settings.get("dt_save"):
        lines.append(f"(T1 and every sup are read on the save grid, dt_save = "
                     f"{st.settings['dt_save']:g} s: a T1 of one or two dt_save is at the "
                     "grid's resolution)")
    lines.append("(T1: the last save time with a saturation active; rates: fits to the "
                 "envelope sup_{s>=t}|.| from t_skip, +- the 95 % interval; *: the interval "
                 "holds 0, no decay measured, as with d > 0; docs/general-design.md)")
    return "\n".join(lines)


def _num(v: float, spec: str) -> str:
    """``v`` formatted, or ``n/a`` where the loop cannot give it (NaN: no saturation, no
    observer)."""
    return "n/a" if v != v else format(v, spec)


def _rate(rate: float, ci: float) -> str:
    """``rate +- ci``, starred where the interval holds 0 (no decay measured)."""
    if rate != rate:
        return "n/a"
    if not ci > 0 or abs(rate) <= ci:
        return f"{rate + 0.0:.2g} +- {ci:.2g}*"  # + 0.0: no "-0"
    return f"{rate:.3g} +- {ci:.2g}"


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
        print(theorem_table(st))
        if args.plot:
            write_png(lambda: plot_epsilon_study(st), out / "study.png")
        print(f"wrote {out}/study.csv, study.json, state_feedback.json, runs.parquet/"
              + (", study.png" if args.plot else ""))
        bad = [r for r in st.rows if r["status"] != "ok"]
        if bad:  # as adaptctl sweep: the table is written, the exit status says not all ran
            print(f"error: {len(bad)} of {len(st.rows)} runs stopped early (status column), "
                  f"e.g. eps = {bad[0]['eps']:g}, d = {bad[0]['d']:g}: {bad[0]['status']}",
                  file=sys.stderr)
            return EXIT_FAILED
    return EXIT_OK
