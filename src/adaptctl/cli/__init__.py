"""Command line: ``adaptctl list|params|run|design|study|sweep|report|sampling-study|sliding-study|observer-study|warm|codegen``.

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
    adaptctl warm [SCENARIO ...] [--quiet]
    adaptctl observer-study SCENARIO --observer A,B --eps E1,... [--noise N1,...] [--out DIR]
                            [--plot]
    adaptctl codegen SCENARIO --set Ts=... --out DIR [--name PREFIX] [--real double|float]
                     [--verify]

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
import contextlib
import os
import sys

from adaptctl import __version__
from adaptctl.cli import (codegen, design, listing, observer_study, params, report, run,
                          sampling_study, sliding_study, study, sweep, warm)
from adaptctl.cli._common import (EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK,
                                  EXIT_STATUS_HELP, EXIT_TERMINATED)
from adaptctl.errors import AdaptctlError

__all__ = ["main", "build_parser", "COMMANDS", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED"]

#: One module a command, in the order ``adaptctl --help`` lists them; each has
#: ``add_parser(sub)`` (its options) and ``run(args) -> int`` (its body).
COMMANDS = (listing, params, run, design, study, sweep, report, sampling_study, sliding_study,
            observer_study, warm, codegen)


def build_parser() -> argparse.ArgumentParser:
    """The ``adaptctl`` parser: each command's options come from its module."""
    ap = argparse.ArgumentParser(prog="adaptctl", description="Adaptive output-feedback "
                                 "control with high-gain observers: run the documents' examples.",
                                 epilog=EXIT_STATUS_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"adaptctl {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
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


def _chained_interrupt(exc: BaseException) -> bool:
    """A KeyboardInterrupt among the exceptions ``exc`` was raised during or from."""
    todo, seen = [exc], set()
    while todo:
        e = todo.pop()
        if e is None or id(e) in seen:
            continue
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        todo += [e.__cause__, e.__context__]
    return False


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (see the module docstring).

    SIGINT and SIGTERM are handled from the first line: a Ctrl-C while the parser is built
    (0.3 s of every start) is exit 130 without a traceback, and SIGTERM is turned into an
    interrupt (:mod:`adaptctl._signals`), so that every command cleans up as on Ctrl-C (a
    partial trajectory written, no temporary left), then exit 143.
    """
    from adaptctl import _signals

    try:
        return _run_main(argv, _signals)
    finally:
        _signals.forget_unhandled_interrupt()


def _run_main(argv, _signals) -> int:
    try:
        with _signals.handling_sigterm():
            del _signals.RECEIVED[:]
            del _signals.SEEN[:]
            rc = _main(argv)
            if _signals.SEEN and rc not in (EXIT_INTERRUPTED, EXIT_TERMINATED):
                # an interrupt that compiled code swallowed where no check re-raised it:
                # the command finished, but the user did ask it to stop
                print("interrupted: the signal landed inside compiled code, which dropped "
                      "it; the command had finished, its files are complete",
                      file=sys.stderr)
                rc = EXIT_INTERRUPTED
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
    except ImportError as exc:
        # a Ctrl-C inside a C extension's import (numba's, 0.3 s of a cold start) surfaces
        # as "ImportError: numba._devicearray failed to import", the interrupt only in its
        # chain: it is the interrupt, not a broken install
        from adaptctl import _signals

        if not (_signals.SEEN or _signals.RECEIVED or _chained_interrupt(exc)):
            raise
        terminated = bool(_signals.RECEIVED)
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
