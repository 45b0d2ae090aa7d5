"""Command line: ``adaptctl list`` and ``adaptctl run SCENARIO``.

    adaptctl list
    adaptctl run SCENARIO [--feedback output|state] [--set NAME=VALUE ...] [--out DIR] [--plot]
    adaptctl params SCENARIO
    adaptctl design SCENARIO [--set NAME=VALUE ...] [--out DIR]
    adaptctl study SCENARIO --eps E1,E2,... [--d D1,D2,...] [--t-skip S] [--out DIR] [--plot]

``run`` writes ``DIR/trajectory.csv`` (columns ``t, y, yr, u, theta_hat.<name>...,
e_hat.1..n``), ``DIR/summary.json`` and, with ``--plot``, ``DIR/figure.png``. If the
run stops early (non-finite state, bound exceeded) the partial trajectory is still
written and the exit status is 1. Bad input exits with status 2 and a message.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from adaptctl.errors import AdaptctlError


def _cmd_list(args) -> int:
    from adaptctl.scenarios import summaries

    table = summaries()
    w = max(len(n) for n in table)
    for name, summary in table.items():
        print(f"{name:<{w}}  {summary}")
    return 0


def _cmd_params(args) -> int:
    from adaptctl.scenarios import get
    from adaptctl.scenarios.base import TAGS

    sc = get(args.scenario)
    print(f"{sc.name}: {sc.summary}\n  source: {sc.citation}\n")
    w = max(len(p.name) for p in sc.params)
    for p in sc.params:
        extra = f" (one of {', '.join(p.choices)})" if p.choices else ""
        print(f"  {p.name:<{w}} = {p.default!s:<8} [{p.tag}: {TAGS.get(p.tag, p.tag)}] {p.doc}{extra}")
    return 0


def _cmd_run(args) -> int:
    from adaptctl import io
    from adaptctl.scenarios import get, parse_assignments, summarize

    sc = get(args.scenario)
    overrides = parse_assignments(args.set)
    if not args.quiet:
        print(f"{sc.name} ({args.feedback} feedback): {sc.summary}", file=sys.stderr)
        print("  compiling / loading kernels, then simulating ...", file=sys.stderr)

    def progress(t, tf):
        if not args.quiet and tf > 0:
            print(f"\r  t = {t:8.3f} / {tf:g} s", end="", file=sys.stderr, flush=True)

    res, setup, values = sc.run(overrides, args.feedback, progress=progress)
    if not args.quiet:
        print("", file=sys.stderr)
    summary = summarize(res, setup, values)
    summary["scenario"] = sc.name
    summary["citation"] = sc.citation
    out = Path(args.out) if args.out else (Path("results") / sc.name if args.plot else None)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        io.write_trajectory(res, out / "trajectory.csv")
        io.write_summary(summary, out / "summary.json")
        if args.plot and sc.figure is not None:
            import matplotlib

            matplotlib.use("Agg")
            fig = sc.figure(res, setup, values)
            fig.savefig(out / "figure.png", dpi=110)
        print(f"wrote {out}/trajectory.csv, summary.json" + (", figure.png" if args.plot else ""))
    est = ", ".join(f"{k}_hat = {v:.5g} (true {summary['true_parameters'][k]:g})"
                    for k, v in summary["final_estimates"].items())
    print(f"{res.message}: {est}; last 10 s: rms e = {summary['rms_error_last_10s']:.3g}, "
          f"max |e| = {summary['max_error_last_10s']:.3g}; max |u| = {summary['max_abs_u']:.4g}; "
          f"simulation {1e3 * res.wall_time:.1f} ms")
    if not res.ok:
        print(f"error: the run stopped early: {res.message}", file=sys.stderr)
        return 1
    return 0


def _cmd_design(args) -> int:
    from adaptctl.analysis.design_cache import reporting_to
    from adaptctl.scenarios import get, parse_assignments

    sc = get(args.scenario)
    if not args.quiet:
        print(f"{sc.name}: computing the design (sets, zero dynamics, saturation maxima) ...",
              file=sys.stderr)
    with reporting_to(None if args.quiet else
                      lambda msg: print(f"  {msg}", file=sys.stderr, flush=True)):
        rep = sc.design_report(parse_assignments(args.set))
    text = rep.to_text()
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "design.json").write_text(rep.to_json() + "\n")
        (out / "design.txt").write_text(text + "\n")
        print(f"wrote {out}/design.json, design.txt")
    return 0


def _floats(text: str, name: str) -> list[float]:
    from adaptctl.errors import ParameterError

    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"--{name} expects comma-separated numbers, got {text!r}",
                             hint=f"e.g. --{name} 0.02,0.01,0.005") from None


def _cmd_study(args) -> int:
    from adaptctl.scenarios import get, parse_assignments
    from adaptctl.studies import epsilon_study, plot_epsilon_study

    sc = get(args.scenario)
    eps = _floats(args.eps, "eps")
    ds = _floats(args.d, "d")
    out = Path(args.out) if args.out else Path("results") / f"{sc.name}-study"

    def progress(k, total, row):
        if not args.quiet:
            print(f"  [{k}/{total}] eps = {row['eps']:g}, d = {row['d']:g}: mean e^2 = "
                  f"{row['mse']:.3g}, sup|y_of - y_sf| = {row['sup_dev_y']:.3g} "
                  f"({row['status']}, {row['wall_s']:.1f} s)", file=sys.stderr)

    if not args.quiet:
        print(f"{sc.name}: {len(eps)} x {len(ds)} output-feedback runs and {len(ds)} "
              f"state-feedback runs -> {out}/study.csv (resumes if interrupted)", file=sys.stderr)
    st = epsilon_study(sc, eps, ds, overrides=parse_assignments(args.set), t_skip=args.t_skip,
                       out_dir=out, progress=progress)
    for d in sorted({r["d"] for r in st.rows}):
        print(f"d = {d:g}: slopes vs log(eps): mean e^2 {st.slope(d):.2f}, sup|y_of - y_sf| "
              f"{st.slope(d, 'sup_dev_y'):.2f}; mean e^2 "
              + ", ".join(f"eps {r['eps']:g}: {r['mse']:.3g}"
                          for r in sorted((x for x in st.rows if x["d"] == d),
                                          key=lambda x: x["eps"])))
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        plot_epsilon_study(st).savefig(out / "study.png", dpi=110)
    print(f"wrote {out}/study.csv, study.json" + (", study.png" if args.plot else ""))
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="adaptctl", description="Adaptive output-feedback "
                                 "control with high-gain observers: run the documents' examples.")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list the scenarios")
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("params", help="list a scenario's parameters, defaults and sources")
    p.add_argument("scenario")
    p.set_defaults(func=_cmd_params)
    p = sub.add_parser("run", help="run a scenario")
    p.add_argument("scenario")
    p.add_argument("--feedback", choices=("output", "state"), default="output",
                   help="output feedback (high-gain observer; default) or the explicit "
                   "state-feedback comparison mode")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a scenario parameter (repeatable); see `adaptctl params`")
    p.add_argument("--out", metavar="DIR", help="write trajectory.csv and summary.json here")
    p.add_argument("--plot", action="store_true", help="also write DIR/figure.png")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("design", help="compute and print a scenario's design: K, P, the sets, "
                       "c1..c4, the zero-dynamics bound, the saturation levels, excitation; "
                       "beside the printed values")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--out", metavar="DIR", help="write design.json and design.txt here")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_design)
    p = sub.add_parser("study", help="sweep eps (and a disturbance bound d): mean-square "
                       "tracking error and the output- vs state-feedback gap (slides 22, 25, 47)")
    p.add_argument("scenario")
    p.add_argument("--eps", required=True, help="comma-separated eps values")
    p.add_argument("--d", default="0", help="comma-separated disturbance bounds (default 0)")
    p.add_argument("--t-skip", type=float, default=None,
                   help="start of the error window [s] (default 20%% of the horizon)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--out", metavar="DIR", help="default results/SCENARIO-study")
    p.add_argument("--plot", action="store_true", help="also write DIR/study.png")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_study)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except AdaptctlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
