"""Command line: ``adaptctl list|params|run|design|study|sweep|report|sampling-study|sliding-study``.

    adaptctl list
    adaptctl run SCENARIO [--feedback output|state] [--set NAME=VALUE ...] [--out DIR [--plot]]
    adaptctl params SCENARIO
    adaptctl design SCENARIO [--set NAME=VALUE ...] [--out DIR]
    adaptctl study SCENARIO --eps E1,E2,... [--d D1,D2,...] [--t-skip S] [--out DIR] [--plot]
    adaptctl sweep SCENARIO [--grid NAME=v1,...] [--random NAME=uniform(lo,hi) ...] [-n N]
                   [--seed S] --out DIR [--workers W | --dask ADDRESS] [--resume]
    adaptctl report DIR [--by METRIC] [--worst K]
    adaptctl sampling-study SCENARIO --eps E1,... --Ts T1,T2,... [--last S] [--out DIR] [--plot]
    adaptctl sliding-study [--scenario NAME ...] [--out DIR] [--plot]

``--set Ts=...`` (every scenario) runs the sampled-data loop: a discrete-time observer and a
controller held between the samples ``k Ts`` (``docs/sampled_data.md``); ``Ts = 0``, the
default, is the continuous-time loop.

``run`` writes ``DIR/trajectory.csv`` (columns ``t, y, yr, u, theta_hat.<name>...,
e_hat.1..n``), ``DIR/summary.json`` and, with ``--plot`` (which needs ``--out``),
``DIR/figure.png``.

Exit status (one meaning each, so that scripts can tell them apart):

- **0**: success.
- **1**: the run diverged or stopped early (non-finite state, bound exceeded); the partial
  trajectory and the summary are still written. For ``study`` and ``sweep``: some run
  stopped early or was invalid; every row is written, with its status.
- **2**: bad input: an unknown scenario or parameter, a malformed or out-of-range value, an
  unusable ``--out`` (a file, read-only, full disk), another adaptctl process writing to the
  same directory. One message on stderr says what is wrong and how to fix it; never a
  traceback.
- **130**: interrupted (Ctrl-C). What was computed is written first: ``run`` writes the
  partial trajectory and summary, ``study`` keeps every finished row and resumes on the
  next call with the same settings.
- **143**: terminated (SIGTERM), handled exactly like Ctrl-C (what was computed is
  written, no temporary file is left behind).

Why the order of work in each command: every value is resolved and checked, and ``--out``
is checked, created and locked (:class:`adaptctl.io.DirectoryLock`), *before* anything is
designed, compiled or simulated, so that a mistake costs nothing and is reported before the
"compiling" line. All files are written atomically (:mod:`adaptctl.io`).

A bug (an exception that is not one of the above) still shows its traceback. Arithmetic
failures caused by a user's value (division by zero, overflow, a singular matrix, memory
exhausted) that no check caught are reported as bad input, naming the ``--set`` values.
"""

from __future__ import annotations

import argparse
import os
import contextlib
import math
import sys
import time
from pathlib import Path

from adaptctl import __version__
from adaptctl.errors import AdaptctlError, ParameterError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
#: 128 + SIGTERM: terminated, cleaned up as after a Ctrl-C
EXIT_TERMINATED = 143

EXIT_STATUS_HELP = """\
exit status:
  0    success
  1    a run diverged or stopped early; the partial trajectory (or the study's rows) is written
  2    bad input or an unusable --out; the message says what is wrong and how to fix it
  130  interrupted (Ctrl-C); what was computed is written (a study resumes)
  143  terminated (SIGTERM); as 130
"""

SCENARIO_HELP = ("a scenario name (see `adaptctl list`) or a scenario file FILE.toml "
                 "(see examples/pendulum.toml)")
SET_HELP = ("override a scenario parameter (repeatable); `adaptctl params SCENARIO` lists "
            "the names, defaults and allowed ranges")
FORCE_HELP = ("run even above the documented limits on cost (1e9 RK4 steps a run, 1e6 runs "
              "a sweep); what does not fit in the machine's memory is refused anyway")
QUIET_HELP = "no progress output on stderr (results and errors are still printed)"
COMPONENT_HELP = ("replace a slot of the scenario's loop with your own component (repeatable): "
                  "SLOT=MODULE:NAME, NAME a Component instance or class in the importable "
                  "module MODULE (the current directory included), e.g. "
                  "observer=myobservers:EXTENDED; it must fill the slot's role "
                  "(docs/architecture.md, Roles). This runs MODULE's code, as importing it "
                  "would")


def _components(items) -> dict:
    """``--component SLOT=MODULE:NAME`` -> {slot: component} (see COMPONENT_HELP)."""
    import importlib

    from adaptctl.sim.contract import Component

    out = {}
    for it in items or []:
        slot, _, ref = it.partition("=")
        mod, _, name = ref.partition(":")
        if not (slot.isidentifier() and mod and name and all(
                p.isidentifier() for p in mod.split(".")) and name.isidentifier()):
            raise ParameterError(f"--component expects SLOT=MODULE:NAME, got {it!r}",
                                 hint="e.g. --component observer=myobservers:EXTENDED")
        here = os.getcwd()
        added = here not in sys.path
        if added:
            sys.path.insert(0, here)
        try:
            module = importlib.import_module(mod)
        except ImportError as exc:
            raise ParameterError(f"--component {it}: cannot import {mod} ({exc})",
                                 hint="the module must be importable from the current "
                                 "directory or the Python path") from None
        finally:
            if added:
                sys.path.remove(here)
        obj = getattr(module, name, None)
        if isinstance(obj, type) and issubclass(obj, Component):
            try:
                obj = obj()
            except TypeError as exc:
                raise ParameterError(f"--component {it}: {name} needs arguments ({exc})",
                                     hint="name an instance made in the module instead") from None
        if not isinstance(obj, Component):
            raise ParameterError(f"--component {it}: {mod}.{name} is "
                                 f"{'missing' if obj is None else type(obj).__name__}, not a "
                                 "Component", hint="name a Component instance or class")
        out[slot] = obj
    return out


# ---------------------------------------------------------------------------------------
# shared pieces


class _Progress:
    """Simulation progress on stderr.

    On a terminal one line is rewritten in place (``\\r``). To a file or a pipe ``\\r``
    would run everything onto one line, so there each update is its own line, at most one
    per 10 % of the horizon (and one a second), plus one every 10 s when a run is slow.
    """

    def __init__(self, quiet: bool, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self._shown = False
        self._last = -math.inf
        self._next = 0.1

    def __call__(self, t: float, tf: float) -> None:
        if self.quiet or not tf > 0:
            return
        if self.tty:
            print(f"\r  t = {t:8.3f} / {tf:g} s", end="", file=self.stream, flush=True)
            self._shown = True
            return
        now, frac = time.monotonic(), t / tf
        if (frac >= 1.0 or (frac >= self._next and now - self._last >= 1.0)
                or now - self._last >= 10.0):
            print(f"  t = {t:.6g} / {tf:g} s ({100 * frac:.0f} %)", file=self.stream, flush=True)
            self._last = now
            self._next = math.floor(frac * 10 + 1e-9) / 10 + 0.1

    def end(self) -> None:
        """Finish the in-place line on a terminal."""
        if self._shown:
            print("", file=self.stream)
            self._shown = False


@contextlib.contextmanager
def _output_dir(path, what: str):
    """``--out``: checked, created and locked for the whole command (``None``: no output)."""
    if path is None:
        yield None
        return
    from adaptctl import io

    out = io.prepare_output_dir(path)
    with io.DirectoryLock(out, what):
        yield out


def _note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr)


# ---------------------------------------------------------------------------------------
# commands


def _cmd_list(args) -> int:
    from adaptctl.scenarios import summaries

    table = summaries()
    w = max(len(n) for n in table)
    for name, summary in table.items():
        print(f"{name:<{w}}  {summary}")
    return EXIT_OK


def _cmd_params(args) -> int:
    from adaptctl.scenarios import get
    from adaptctl.scenarios.base import TAGS

    sc = get(args.scenario)
    print(f"{sc.name}: {sc.summary}\n  source: {sc.citation}\n")
    if getattr(args, "loop", False):
        setup, _ = sc.build({})
        loop = setup.loop
        pv = loop.param_vector()
        w = max(len(n) for n in loop.param_names)
        print("  loop parameters (--set NAME=VALUE sets the entry of the flat array):")
        for i, n in enumerate(loop.param_names):
            print(f"  {n:<{w}} = {pv[i]:.10g}")
        return EXIT_OK
    w = max(len(p.name) for p in sc.params)
    for p in sc.params:
        extra = f" (one of {', '.join(p.choices)})" if p.choices else f"; {p.limits()}"
        print(f"  {p.name:<{w}} = {p.default!s:<8} [{p.tag}: {TAGS.get(p.tag, p.tag)}] {p.doc}{extra}")
    return EXIT_OK


def _cmd_run(args) -> int:
    from adaptctl.analysis.design_cache import reporting_to
    from adaptctl.scenarios import get, parse_assignments

    sc = get(args.scenario)
    values = sc.resolve(parse_assignments(args.set))
    if args.plot and not args.out:
        raise ParameterError("--plot needs --out DIR: the figure is written beside the "
                             "trajectory, and no default directory is overwritten silently",
                             hint=f"e.g. --out results/{sc.name} --plot")
    with _output_dir(args.out, "run") as out:
        if not args.quiet:
            print(f"{sc.name} ({args.feedback} feedback): {sc.summary}", file=sys.stderr)
        with reporting_to(None if args.quiet else
                          lambda msg: print(f"  {msg}", file=sys.stderr, flush=True)):
            # design errors (and a component that does not fill its role) surface here
            setup, values = sc.build(values, args.feedback, **_components(args.component))
        if not args.quiet:
            print("  compiling / loading kernels, then simulating ...", file=sys.stderr)
        progress = _Progress(args.quiet)
        try:
            res = sc.simulate(setup, progress=progress)
        finally:
            progress.end()
        rc = (EXIT_INTERRUPTED if res.status == "interrupted"
              else EXIT_OK if res.ok else EXIT_FAILED)
        summary = _run_summary(sc, res, setup, values)
        if out is not None:
            try:
                written = _write_run(out, sc, res, setup, values, summary,
                                     plot=args.plot and rc != EXIT_INTERRUPTED)
            except AdaptctlError as exc:
                print(f"error: {exc}", file=sys.stderr)
                return rc or EXIT_BAD_INPUT
            print(f"wrote {out}/" + ", ".join(written))
        _print_run_line(res, summary)
    if rc == EXIT_INTERRUPTED:
        print("interrupted (Ctrl-C): " + (f"the partial trajectory is written to {out}"
              if out is not None else "nothing written (no --out)"), file=sys.stderr)
    elif rc == EXIT_FAILED:
        print(f"error: the run stopped early: {res.message}", file=sys.stderr)
    return rc


def _run_summary(sc, res, setup, values) -> dict:
    from adaptctl.scenarios import summarize

    summary = summarize(res, setup, values)
    summary["scenario"] = sc.name
    summary["citation"] = sc.citation
    if getattr(sc, "metrics", None) is not None:  # scenario-specific numbers (chattering, ...)
        summary.update(sc.metrics(res, setup, values))
    return summary


def _write_run(out: Path, sc, res, setup, values, summary, plot: bool) -> list[str]:
    """Write the run's files (each atomically); returns their names."""
    from adaptctl import io

    io.write_trajectory(res, out / "trajectory.csv")
    io.write_summary(summary, out / "summary.json")
    written = ["trajectory.csv", "summary.json"]
    if plot and sc.figure is not None:
        import matplotlib

        matplotlib.use("Agg")
        io.write_figure(sc.figure(res, setup, values), out / "figure.png", dpi=110)
        written.append("figure.png")
    return written


def _print_run_line(res, summary) -> None:
    est = ", ".join(f"{k}_hat = {v:.5g} (true {summary['true_parameters'][k]:g})"
                    for k, v in summary["final_estimates"].items())
    print(f"{res.message}: {est}; last 10 s: rms e = {summary['rms_error_last_10s']:.3g}, "
          f"max |e| = {summary['max_error_last_10s']:.3g}; max |u| = {summary['max_abs_u']:.4g}; "
          f"simulation {1e3 * res.wall_time:.1f} ms")
    if summary.get("max_error_5_10s") is not None:  # the sliding scenarios' numbers
        ch = summary.get("chattering_after_1s") or {}
        print(f"max |e| on [5, 10] s = {summary['max_error_5_10s']:.3g}; u range (t > 1 s) = "
              f"[{summary['u_range_after_1s'][0]:.4g}, {summary['u_range_after_1s'][1]:.4g}]; "
              f"du/dt sign changes (1 ms grid, t > 1 s) = "
              f"{ch.get('sign_changes_per_s', float('nan')):.4g}/s")


def _cmd_design(args) -> int:
    from adaptctl import io
    from adaptctl.analysis.design_cache import reporting_to
    from adaptctl.scenarios import get, parse_assignments

    sc = get(args.scenario)
    values = sc.resolve(parse_assignments(args.set))
    with _output_dir(args.out, "design") as out:
        if not args.quiet:
            print(f"{sc.name}: computing the design (sets, zero dynamics, saturation maxima) ...",
                  file=sys.stderr)
        with reporting_to(None if args.quiet else
                          lambda msg: print(f"  {msg}", file=sys.stderr, flush=True)):
            rep = sc.design_report(values)
        text = rep.to_text()
        print(text)
        if out is not None:
            io.atomic_write_text(out / "design.json", rep.to_json() + "\n")
            io.atomic_write_text(out / "design.txt", text + "\n")
            print(f"wrote {out}/design.json, design.txt")
    return EXIT_OK


def _floats(text: str, name: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"--{name} expects comma-separated numbers, got {text!r}",
                             hint=f"e.g. --{name} 0.02,0.01,0.005") from None


def _cmd_study(args) -> int:
    from adaptctl import io
    from adaptctl.scenarios import get, parse_assignments
    from adaptctl.studies import epsilon_study, plot_epsilon_study

    sc = get(args.scenario)
    eps = _floats(args.eps, "eps")
    ds = _floats(args.d, "d")
    overrides = parse_assignments(args.set)
    sc.resolve(overrides)
    out = io.prepare_output_dir(Path(args.out) if args.out else Path("results") / f"{sc.name}-study")
    done = []

    def progress(k, total, row):
        done.append(row)
        if not args.quiet:
            print(f"  [{k}/{total}] eps = {row['eps']:g}, d = {row['d']:g}: mean e^2 = "
                  f"{row['mse']:.3g}, sup|y_of - y_sf| = {row['sup_dev_y']:.3g} "
                  f"({row['status']}, {row['wall_s']:.1f} s)", file=sys.stderr)

    with io.DirectoryLock(out, "study"):
        if not args.quiet:
            print(f"{sc.name}: {len(eps)} x {len(ds)} output-feedback runs and {len(ds)} "
                  f"state-feedback runs -> {out}/study.csv, runs.parquet/ (resumes if "
                  "interrupted)",
                  file=sys.stderr)
        try:
            st = epsilon_study(sc, eps, ds, overrides=overrides, t_skip=args.t_skip,
                               out_dir=out, progress=progress, note=_note,
                               workers=args.workers, dask=args.dask)
        except KeyboardInterrupt:
            print(f"interrupted: {out}/study.csv keeps every finished row ({len(done)} in "
                  "this call); run the same command again to resume", file=sys.stderr)
            return EXIT_INTERRUPTED
        for d in sorted({r["d"] for r in st.rows}):
            print(f"d = {d:g}: slopes vs log(eps): mean e^2 {st.slope(d):.2f}, sup|y_of - y_sf| "
                  f"{st.slope(d, 'sup_dev_y'):.2f}; mean e^2 "
                  + ", ".join(f"eps {r['eps']:g}: {r['mse']:.3g}"
                              for r in sorted((x for x in st.rows if x["d"] == d),
                                              key=lambda x: x["eps"])))
        if args.plot:
            import matplotlib

            matplotlib.use("Agg")
            io.write_figure(plot_epsilon_study(st), out / "study.png", dpi=110)
        print(f"wrote {out}/study.csv, study.json, runs.parquet/" + (", study.png" if args.plot else ""))
        bad = [r for r in st.rows if r["status"] != "ok"]
        if bad:  # as adaptctl sweep: the table is written, the exit status says not all ran
            print(f"error: {len(bad)} of {len(st.rows)} runs stopped early (status column), "
                  f"e.g. eps = {bad[0]['eps']:g}, d = {bad[0]['d']:g}: {bad[0]['status']}",
                  file=sys.stderr)
            return EXIT_FAILED
    return EXIT_OK


def _cmd_sweep(args) -> int:
    from adaptctl.studies import sweep

    return sweep.main(args)


def _cmd_report(args) -> int:
    from adaptctl.report import html

    return html.main(args)


def _cmd_sampling_study(args) -> int:
    from adaptctl import io
    from adaptctl.scenarios import get, parse_assignments
    from adaptctl.studies import plot_sampling_study, sampling_study

    sc = get(args.scenario)
    eps = _floats(args.eps, "eps")
    Ts = _floats(args.Ts, "Ts")
    overrides = parse_assignments(args.set)
    sc.resolve(overrides)
    out = io.prepare_output_dir(Path(args.out) if args.out
                                else Path("results") / f"{sc.name}-sampling")
    done = []

    def progress(k, total, row):
        done.append(row)
        if not args.quiet:
            print(f"  [{k}/{total}] eps = {row['eps']:g}, Ts = {row['Ts']:g} (Ts/eps = "
                  f"{row['Ts_over_eps']:.3g}): rms e = {row['rms_e']:.3g} (continuous "
                  f"{row['rms_e_cont']:.3g}), max |e| = {row['max_abs_e']:.3g} "
                  f"({row['status']}, {row['wall_s']:.2f} s)", file=sys.stderr, flush=True)

    with io.DirectoryLock(out, "sampling study"):
        if not args.quiet:
            print(f"{sc.name}: {len(eps)} x {len(Ts)} sampled-data runs and {len(eps)} "
                  f"continuous-time runs -> {out}/sampling.csv", file=sys.stderr)
        try:
            st = sampling_study(sc, eps, Ts, overrides=overrides, last=args.last,
                                out_dir=out, progress=progress)
        except KeyboardInterrupt:
            print(f"interrupted: {out}/sampling.csv keeps the {len(done)} finished rows",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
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
            import matplotlib

            matplotlib.use("Agg")
            io.write_figure(plot_sampling_study(st), out / "sampling.png", dpi=110)
        print(f"wrote {out}/sampling.csv, sampling.json" + (", sampling.png" if args.plot
                                                             else ""))
        bad = [r for r in st.rows if r["status"] != "ok"]
        if bad:
            print(f"error: {len(bad)} run(s) stopped early (status column of sampling.csv), "
                  f"e.g. eps = {bad[0]['eps']:g}, Ts = {bad[0]['Ts']:g}: {bad[0]['status']}",
                  file=sys.stderr)
            return EXIT_FAILED
    return EXIT_OK


def _cmd_sliding_study(args) -> int:
    from adaptctl import io
    from adaptctl.studies.sliding import SCENARIOS, plot_sliding_study, sliding_study, to_csv

    names = tuple(args.scenario) if args.scenario else SCENARIOS
    out = io.prepare_output_dir(Path(args.out) if args.out
                                else Path("results") / "sliding-study")
    done: list[dict] = []

    def write(rows):
        done[:] = rows
        io.atomic_write_text(out / "sliding_study.csv", to_csv(rows))

    def progress(k, total, row):
        if not args.quiet:
            extra = (f"max |e| [5, 10] s = {row['max_abs_e_5_10s']:.3g}, du/dt sign changes "
                     f"{row['sign_changes_per_s']:.3g}/s" if row["status"] == "ok"
                     else row["status"])
            print(f"  [{k}/{total}] {row['scenario']}: {row['change']}: {extra} "
                  f"({row['wall_s']:.2f} s)", file=sys.stderr, flush=True)

    with io.DirectoryLock(out, "sliding study"):
        try:
            rows = sliding_study(names, progress=progress, write=write)
        except KeyboardInterrupt:
            print(f"interrupted: {out}/sliding_study.csv keeps the {len(done)} finished rows",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
        if args.plot:
            import matplotlib

            matplotlib.use("Agg")
            io.write_figure(plot_sliding_study(rows), out / "sliding_study.png", dpi=110)
        print(f"wrote {out}/sliding_study.csv" + (", sliding_study.png" if args.plot else ""))
        bad = [r for r in rows if r["status"] != "ok"]
        if bad:
            print(f"error: {len(bad)} run(s) stopped early, e.g. {bad[0]['scenario']} "
                  f"{bad[0]['change']}: {bad[0]['status']}", file=sys.stderr)
            return EXIT_FAILED
    return EXIT_OK


# ---------------------------------------------------------------------------------------
# the parser and the one error path


def _subparser(sub, name: str, help: str, **kw) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=help, description=kw.pop("description", help),
                          epilog=EXIT_STATUS_HELP,
                          formatter_class=argparse.RawDescriptionHelpFormatter, **kw)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="adaptctl", description="Adaptive output-feedback "
                                 "control with high-gain observers: run the documents' examples.",
                                 epilog=EXIT_STATUS_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"adaptctl {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    p = _subparser(sub, "list", "list the scenarios")
    p.set_defaults(func=_cmd_list)
    p = _subparser(sub, "params", "list a scenario's parameters, defaults, allowed ranges "
                   "and sources")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--loop", action="store_true",
                   help="list the built loop's parameter names instead (component.name, e.g. "
                   "observer.eps), which --set also accepts; they set the flat parameter "
                   "array directly, after the design")
    p.set_defaults(func=_cmd_params)
    p = _subparser(sub, "run", "run a scenario")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--feedback", choices=("output", "state"), default="output",
                   help="output feedback (high-gain observer; default) or the explicit "
                   "state-feedback comparison mode")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    p.add_argument("--out", metavar="DIR", help="write trajectory.csv and summary.json here "
                   "(created if missing; checked before the run starts)")
    p.add_argument("--plot", action="store_true", help="also write DIR/figure.png (needs --out)")
    p.add_argument("--component", action="append", default=[], metavar="SLOT=MODULE:NAME",
                   help=COMPONENT_HELP)
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=_cmd_run)
    p = _subparser(sub, "design", "compute and print a scenario's design: K, P, the sets, "
                   "c1..c4, the zero-dynamics bound, the saturation levels, excitation; "
                   "beside the printed values")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    p.add_argument("--out", metavar="DIR", help="write design.json and design.txt here")
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=_cmd_design)
    p = _subparser(sub, "study", "sweep eps (and a disturbance bound d): mean-square "
                   "tracking error and the output- vs state-feedback gap (slides 22, 25, 47)")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--eps", required=True, help="comma-separated eps values")
    p.add_argument("--d", default="0", help="comma-separated disturbance bounds (default 0)")
    p.add_argument("--t-skip", type=float, default=None,
                   help="start of the error window [s] (default 20%% of the horizon)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    p.add_argument("--out", metavar="DIR", help="default results/SCENARIO-study; a study "
                   "there with the same settings is resumed, one with other settings refused")
    p.add_argument("--plot", action="store_true", help="also write DIR/study.png")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="W",
                   help="local threads (default: the number of cores)")
    g.add_argument("--dask", metavar="ADDRESS", help="run the output-feedback points on the "
                   "Dask cluster whose scheduler is at ADDRESS (tcp://host:port)")
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=_cmd_study)
    p = _subparser(sub, "sweep", "grids and Monte Carlo draws over a scenario's parameters "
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
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="fix a scenario parameter for every run (repeatable)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="write DIR/study.json and DIR/runs.parquet/ (part files)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="W",
                   help="local threads (default: the number of cores)")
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
    p.add_argument("--component", action="append", default=[], metavar="SLOT=MODULE:NAME",
                   help=COMPONENT_HELP)
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=_cmd_sweep)
    p = _subparser(sub, "report", "write DIR/report.html: one self-contained page for a "
                   "sweep's or a run's --out directory (docs/reports.md)")
    p.add_argument("dir", metavar="DIR", help="the --out DIR of adaptctl sweep or adaptctl run")
    p.add_argument("--by", default=None, metavar="METRIC", help="the metric that ranks the "
                   "worst runs (default rms_error_last_10s)")
    p.add_argument("--worst", type=int, default=3, metavar="K",
                   help="show the K worst runs with their trajectories (default 3)")
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=_cmd_report)
    p = _subparser(sub, "sampling-study", "sweep the sampling period Ts for a few eps: "
                   "tracking error of the sampled-data loop against the continuous-time one "
                   "(docs/sampled_data.md)")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--eps", required=True, help="comma-separated eps values")
    p.add_argument("--Ts", required=True, help="comma-separated sampling periods [s]")
    p.add_argument("--last", type=float, default=10.0,
                   help="the error window: the last LAST seconds of the horizon (default 10)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    p.add_argument("--out", metavar="DIR", help="default results/SCENARIO-sampling; the "
                   "rows are written as they finish (a new call computes them again)")
    p.add_argument("--plot", action="store_true", help="also write DIR/sampling.png")
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=_cmd_sampling_study)
    p = _subparser(sub, "sliding-study", "the sliding paper's comparisons on the flexible-"
                   "joint robot: relay against k tanh, constant against adaptive gains, "
                   "k_o against k_c (Remark 4.1), lambda and vartheta (docs/sliding.md)")
    p.add_argument("--scenario", action="append", choices=("sliding-flexjoint-nominal",
                   "sliding-flexjoint-uncertain"), help="run only this scenario (repeatable; "
                   "default both)")
    p.add_argument("--out", metavar="DIR", help="default results/sliding-study; the rows are "
                   "written as they finish (a new call computes them again)")
    p.add_argument("--plot", action="store_true", help="also write DIR/sliding_study.png")
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=_cmd_sliding_study)
    return ap


def _value_errors() -> tuple[type[BaseException], ...]:
    """Arithmetic failures that a user's value can cause where no check caught it.

    Evaluated only when an exception is being matched, so that numpy is never imported
    for this (if numpy was never imported, it raised nothing).
    """
    errs = (ZeroDivisionError, OverflowError, FloatingPointError, MemoryError, RecursionError)
    np = sys.modules.get("numpy")
    return errs + ((np.linalg.LinAlgError,) if np is not None else ())


def _value_error_message(exc: BaseException, args) -> str:
    if isinstance(exc, MemoryError):  # the size of the work, not one value, is the cause
        return ("error: out of memory: this command needs more memory than the machine has "
                "free (its runs, save grid or study are too large)")
    if isinstance(exc, RecursionError):
        return "error: an input is nested too deeply to be read (a recursion limit was hit)"
    what = {ZeroDivisionError: "a division by zero", OverflowError: "a number overflowed",
            FloatingPointError: "a floating-point error", MemoryError: "out of memory"}
    kind = next((v for k, v in what.items() if isinstance(exc, k)), "a linear-algebra failure")
    detail = f" ({exc})" if str(exc) else ""
    given = getattr(args, "set", None) or []
    source = (", ".join(f"--set {s}" for s in given) if given
              else f"the parameters of {getattr(args, 'scenario', 'the scenario')}")
    return f"error: {kind}{detail} (from the value of {source})"


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (see the module docstring).

    SIGINT and SIGTERM are handled from the first line: a Ctrl-C while the parser is built
    (0.3 s of every start) is exit 130 without a traceback, and SIGTERM is turned into an
    interrupt (:mod:`adaptctl._signals`), so that every command cleans up as on Ctrl-C (a
    partial trajectory written, no temporary left), then exit 143.
    """
    from adaptctl import _signals

    try:
        with _signals.handling_sigterm():
            del _signals.RECEIVED[:]
            rc = _main(argv)
            if rc == EXIT_INTERRUPTED and _signals.RECEIVED:
                rc = EXIT_TERMINATED
            return rc
    except KeyboardInterrupt as exc:  # a signal landing outside _main's own handling
        terminated = isinstance(exc, _signals.Terminated) or bool(_signals.RECEIVED)
        with contextlib.suppress(Exception):
            print("terminated (SIGTERM)" if terminated else "interrupted", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED


def _main(argv) -> int:
    try:
        ap = build_parser()
        args = ap.parse_args(argv)
    except AdaptctlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        from adaptctl._limits import forcing

        with forcing(getattr(args, "force", False)):
            return args.func(args)
    except AdaptctlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        from adaptctl import _signals

        terminated = isinstance(exc, _signals.Terminated) or bool(_signals.RECEIVED)
        print("terminated (SIGTERM)" if terminated else "interrupted", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`adaptctl params X | head`): not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return EXIT_OK
    except _value_errors() as exc:
        print(_value_error_message(exc, args), file=sys.stderr)
        if isinstance(exc, MemoryError):
            print("  hint: fewer runs (-n, --grid), a shorter horizon T or a coarser "
                  "dt_save", file=sys.stderr)
        elif isinstance(exc, RecursionError):
            print("  hint: check the files the command reads (study.json, the scenario "
                  "file)", file=sys.stderr)
        else:
            print("  hint: choose a value within the ranges that `adaptctl params "
                  f"{getattr(args, 'scenario', 'SCENARIO')}` lists", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
