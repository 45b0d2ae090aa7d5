"""``adaptctl observer-study SCENARIO --observer ... --eps ... --noise ...``: each observer's
estimation error, peaking, tracking and control smoothness against eps and the measurement
noise, with the fitted trade-off and best eps (``docs/observers.md``); resumable."""

from __future__ import annotations

import sys
from pathlib import Path

from adaptctl.cli._common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, SCENARIO_HELP,
                                  RowProgress, add_quiet, add_set, floats, note,
                                  reports_compiles, subparser, write_png)
from adaptctl.errors import ParameterError


def add_parser(sub) -> None:
    p = subparser(sub, "observer-study", "the observers against eps and the noise level: "
                  "estimation error, peaking, tracking, the fitted best eps "
                  "(docs/observers.md)")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--observer", default="standard",
                   help="comma-separated observer names (adaptctl params SCENARIO lists "
                   "them; default standard)")
    p.add_argument("--eps", required=True, help="comma-separated eps values")
    p.add_argument("--noise", default="0", help="comma-separated noise standard deviations "
                   "on y (default 0)")
    p.add_argument("--t-skip", type=float, default=None, metavar="S",
                   help="the transient's end [s]: errors after it, peaks before it (default "
                   "half the horizon)")
    add_set(p)
    p.add_argument("--out", metavar="DIR", help="default results/SCENARIO-observers; a study "
                   "there with the same settings is resumed, one with other settings refused")
    p.add_argument("--plot", action="store_true", help="also write DIR/observer_tradeoff.png "
                   "and DIR/observer_peaking.png")
    add_quiet(p)
    p.set_defaults(func=run)


@reports_compiles
def run(args) -> int:
    from adaptctl.scenarios import get, parse_assignments
    from adaptctl.studies.observers import observer_study, plot_observer_study

    sc = get(args.scenario)
    observers = [o.strip() for o in args.observer.split(",") if o.strip()]
    eps = floats(args.eps, "eps")
    noise = floats(args.noise, "noise")
    overrides = parse_assignments(args.set)
    if "observer" in overrides:
        raise ParameterError("give the observers with --observer, not --set observer=...")
    sc.resolve(overrides)
    # created by the study once the values are checked: a refused call leaves no folder
    out = Path(args.out) if args.out else Path("results") / f"{sc.name}-observers"
    rows_seen = RowProgress("observer study", args.quiet)
    done = []

    def progress(k, total, row):
        done.append(row)
        if not args.quiet:
            rows_seen(k, total, f"{row['observer']}, eps = {row['eps']:g}, noise = "
                      f"{row['noise_std']:g}: rms e = {row['rms_e']:.3g}, peak of the last "
                      f"estimate {max(v for k2, v in row.items() if k2.startswith('peak_')):.3g}"
                      f" ({row['status']}, {row['wall_s']:.2f} s)")

    if not args.quiet:
        print(f"{sc.name}: {len(observers)} observer(s) x {len(eps)} eps x {len(noise)} noise "
              f"levels -> {out}/observer_study.csv, observer_fit.csv (resumes if "
              "interrupted)", file=sys.stderr)
    try:
        st = observer_study(sc, observers, eps, noise, t_skip=args.t_skip, overrides=overrides,
                            out_dir=out, progress=progress, note=note)
    except KeyboardInterrupt:
        rows_seen.close()
        print(f"interrupted: {out} keeps every finished row ({len(done)} in this call); run "
              "the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    rows_seen.close()
    n = st.n
    for o in observers:
        peaks = [p for p in st.peaks if p["observer"] == o]
        print(f"{o}: peak of e_hat_i ~ (1/eps)^slope, slopes " + ", ".join(
            f"{p['slope']:.2f}" for p in peaks))
        fl = [f for f in st.fits if f["observer"] == o and f["derivative"] == n]
        if fl:
            f0 = fl[0]
            print(f"  rms(e_hat_{n} - e_{n}) ~ {f0['a']:.3g} eps + {f0['b']:.3g} noise / "
                  f"eps^{n - 1} (fit within {100 * f0['max_rel_residual']:.0f} %); measured "
                  f"where noise dominates: noise / eps^{f0['noise_exponent']:.2f}")
        for f in fl:
            best = f["best_eps"]
            where = (f"{best:.3g}" if 0 < best < float("inf") else
                     "none (no noise: the error falls as eps falls)" if best > 0 else
                     "below any eps (the eps term vanishes)")
            print(f"  noise {f['noise']:g}: best eps of the model {where}; measured on the "
                  f"grid {f['grid_best_eps']:g}")
    written = ["observer_study.csv", "observer_fit.csv", "observer_peaks.csv",
               "observer_study.json"]
    if args.plot:
        figs = plot_observer_study(st)
        write_png(lambda: figs[0], out / "observer_tradeoff.png")
        write_png(lambda: figs[1], out / "observer_peaking.png")
        written += ["observer_tradeoff.png", "observer_peaking.png"]
    print(f"wrote {out}/" + ", ".join(written))
    bad = [r for r in st.rows if r["status"] != "ok"]
    if bad:
        print(f"error: {len(bad)} run(s) stopped early (status column), e.g. "
              f"{bad[0]['observer']} at eps = {bad[0]['eps']:g}: {bad[0]['status']}",
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
