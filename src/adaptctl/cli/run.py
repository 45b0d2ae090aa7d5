"""``adaptctl run SCENARIO``: one simulation; ``--out DIR`` writes ``trajectory.csv``,
``summary.json`` and, with ``--plot``, ``figure.png``."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from adaptctl import _signals
from adaptctl.cli._common import (EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK,
                                  SCENARIO_HELP, Progress, add_component, add_force, add_quiet,
                                  add_strict, check_start,
                                  add_set, components, output_dir, say, subparser, write_png)
from adaptctl.cli._common import reports_compiles
from adaptctl.errors import AdaptctlError, ParameterError


def add_parser(sub) -> None:
    p = subparser(sub, "run", "run a scenario")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--feedback", choices=("output", "state"), default="output",
                   help="output feedback (high-gain observer; default) or the explicit "
                   "state-feedback comparison mode")
    add_set(p)
    p.add_argument("--out", metavar="DIR", help="write trajectory.csv and summary.json here "
                   "(created if missing; checked before the run starts)")
    p.add_argument("--plot", action="store_true", help="also write DIR/figure.png (needs --out)")
    add_component(p)
    add_force(p)
    add_strict(p)
    add_quiet(p)
    p.set_defaults(func=run)


@reports_compiles
def run(args) -> int:
    from adaptctl.analysis.design_cache import reporting_to
    from adaptctl.scenarios import get, parse_assignments

    sc = get(args.scenario)
    values = sc.resolve(parse_assignments(args.set))
    if args.plot and not args.out:
        raise ParameterError("--plot needs --out DIR: the figure is written beside the "
                             "trajectory, and no default directory is overwritten silently",
                             hint=f"e.g. --out results/{sc.name} --plot")
    with output_dir(args.out, "run") as out:
        if not args.quiet:
            print(f"{sc.name} ({args.feedback} feedback): {sc.summary}", file=sys.stderr)
        with reporting_to(say(args.quiet)):
            # design errors (and a component that does not fill its role) surface here
            setup, values = sc.build(values, args.feedback, **components(args.component))
        if args.strict:  # refused before the run (the loop's signals at t = 0)
            check_start(setup, True)
        if not args.quiet:
            print("  loading or compiling the loop, then simulating ...", file=sys.stderr)
        progress = Progress(args.quiet)
        try:
            res = sc.simulate(setup, progress=progress)
        finally:
            progress.end()
        if not args.strict:  # a warning, from the run's own first row (costs nothing)
            check_start(setup, False, result=res)
        rc = (EXIT_INTERRUPTED if res.status == "interrupted"
              else EXIT_OK if res.ok else EXIT_FAILED)
        # from here to the last data file a Ctrl-C (or SIGTERM) is held back: a run that
        # has finished, or stopped at the first one, is written whole, then the command
        # exits 130 (143); only the figure, drawn after, is given up to a late interrupt
        with _signals.holding() as late:
            summary = summarize(sc, res, setup, values)
            if "metrics_error" in summary and rc == EXIT_OK:
                rc = EXIT_FAILED
            if out is not None:
                try:
                    written = write(out, sc, res, setup, values, summary)
                except AdaptctlError as exc:
                    print(f"error: {exc}", file=sys.stderr)
                    return rc or EXIT_BAD_INPUT
        if out is not None:
            if args.plot and rc != EXIT_INTERRUPTED and not late and sc.figure is not None:
                write_png(lambda: sc.figure(res, setup, values), out / "figure.png")
                written.append("figure.png")
            print(f"wrote {out}/" + ", ".join(written))
        print_line(res, summary)
    if late and rc != EXIT_INTERRUPTED:
        what = ("terminated (SIGTERM)" if signal.SIGTERM in late else "interrupted (Ctrl-C)")
        print(f"{what} while the result was written: " + (
              f"the complete result is in {out}" + (" (no figure)" if args.plot else "")
              if out is not None else "nothing to write (no --out)"), file=sys.stderr)
        return EXIT_INTERRUPTED
    if rc == EXIT_INTERRUPTED:
        print("interrupted (Ctrl-C): " + (f"the partial trajectory is written to {out}"
              if out is not None else "nothing written (no --out)"), file=sys.stderr)
    elif rc == EXIT_FAILED and not res.ok:  # (a failed metric said so itself)
        print(f"error: the run stopped early: {res.message}", file=sys.stderr)
    return rc


def summarize(sc, res, setup, values) -> dict:
    """``summary.json``: the scenario's summary, its name and source, its own metrics."""
    from adaptctl.scenarios import summarize as scenario_summary

    summary = scenario_summary(res, setup, values)
    summary["scenario"] = sc.name
    summary["citation"] = sc.citation
    if getattr(sc, "metrics", None) is not None:  # scenario-specific numbers (chattering, ...)
        try:
            summary.update(sc.metrics(res, setup, values))
        except Exception as exc:  # noqa: BLE001 - a scenario's own metric failed: the run
            # and the common summary are still written, the error said, the exit status 1
            summary["metrics_error"] = f"{type(exc).__name__}: {exc}"
            print(f"error: the scenario's own summary metrics failed ({type(exc).__name__}: "
                  f"{exc}); the trajectory and the common summary are written",
                  file=sys.stderr)
    return summary


def write(out: Path, sc, res, setup, values, summary) -> list[str]:
    """Write the run's data files (each atomically); returns their names."""
    from adaptctl import io

    io.write_trajectory(res, out / "trajectory.csv")
    io.write_summary(summary, out / "summary.json")
    return ["trajectory.csv", "summary.json"]


def print_line(res, summary) -> None:
    """The one-line result on stdout (and the sliding scenarios' second line)."""
    est = ", ".join(f"{k}_hat = {v:.5g} (true {summary['true_parameters'][k]:g})"
                    for k, v in summary["final_estimates"].items())
    t_end = float(res.t[-1]) if res.t.size else 0.0
    # the *_last_10s numbers cover [T - 10, T]: the whole run when it is 10 s or shorter
    window = "last 10 s" if t_end > 10.0 else f"whole run [0, {t_end:g}] s"
    print(f"{res.message}{': ' + est if est else ''}; {window}: rms e = "
          f"{summary['rms_error_last_10s']:.3g}, "
          f"max |e| = {summary['max_error_last_10s']:.3g}; max |u| = {summary['max_abs_u']:.4g}; "
          f"simulation {1e3 * res.wall_time:.1f} ms")
    if summary.get("max_error_5_10s") is not None:  # the sliding scenarios' numbers
        ch = summary.get("chattering_after_1s") or {}
        print(f"max |e| on [5, 10] s = {summary['max_error_5_10s']:.3g}; u range (t > 1 s) = "
              f"[{summary['u_range_after_1s'][0]:.4g}, {summary['u_range_after_1s'][1]:.4g}]; "
              f"du/dt sign changes (1 ms grid, t > 1 s) = "
              f"{ch.get('sign_changes_per_s', float('nan')):.4g}/s")
    if "constant_gain_max_abs_e_last_5s" in summary:  # sliding-flexjoint-adaptive's twin
        mine, theirs = summary["max_abs_e_last_5s"], summary["constant_gain_max_abs_e_last_5s"]
        ratio = summary["adaptive_to_constant_ratio"]
        fmt = lambda v: "n/a" if v is None else f"{v:.3g}"  # noqa: E731
        print(f"max |e| over the last 5 s: adaptive gains {fmt(mine)}, constant gains "
              f"{fmt(theirs)} ({summary['constant_gain_status']}); ratio {fmt(ratio)}")
    if "fault_detected_at" in summary:  # the fault scenario's detector
        at, delay = summary["fault_detected_at"], summary["detection_delay"]
        onset = summary["fault_time"]
        print(f"fault: pi = {summary['pi_true']:g} at the end"
              + (f" (onset {onset:g} s)" if onset is not None else " (no fault)")
              + ("; pi_hat = n/a; " if summary["pi_hat_final"] is None
                 else f"; pi_hat = {summary['pi_hat_final']:.4g}; ")
              + ("not detected" if at is None else
                 f"FALSE ALARM at {at:.4g} s" if summary["false_alarm"] else
                 f"detected at {at:.4g} s, {delay:.3g} s after the onset")
              + f" (threshold {summary['detect_threshold']:g} from {summary['detect_arm']:g} s)")
