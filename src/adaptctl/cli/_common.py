"""What every command of :mod:`adaptctl.cli` shares: exit statuses, help texts, ``--out``,
``--component``, progress lines and notes on stderr.

Kept free of numerics at import: ``adaptctl list`` and ``--help`` import no numpy.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time

from adaptctl.errors import ParameterError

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
WORKERS_HELP = "local threads (default: the number of cores)"


def subparser(sub, name: str, help: str, **kw) -> argparse.ArgumentParser:
    """A command's parser, with the exit statuses as its epilog."""
    return sub.add_parser(name, help=help, description=kw.pop("description", help),
                          epilog=EXIT_STATUS_HELP,
                          formatter_class=argparse.RawDescriptionHelpFormatter, **kw)


def add_set(p: argparse.ArgumentParser, help: str = SET_HELP) -> None:
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=help)


def add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help=QUIET_HELP)


def add_component(p: argparse.ArgumentParser) -> None:
    p.add_argument("--component", action="append", default=[], metavar="SLOT=MODULE:NAME",
                   help=COMPONENT_HELP)


def add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help=FORCE_HELP)


def components(items) -> dict:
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


class Progress:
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
        self._bar = None
        self._last = -math.inf
        self._next = 0.1

    def __call__(self, t: float, tf: float) -> None:
        if self.quiet or not tf > 0:
            return
        if self.tty:  # a tqdm bar over the simulated time (adaptctl._progress)
            if self._bar is None:
                from adaptctl._progress import bar

                self._bar = bar(tf, desc="  t", unit="s", stream=self.stream, leave=True,
                                bar_format="{desc} = {n:.3f} / {total:g} s |{bar}| "
                                "{elapsed}<{remaining}")
            self._bar.update(t - self._bar.n)
            return
        now, frac = time.monotonic(), t / tf
        if (frac >= 1.0 or (frac >= self._next and now - self._last >= 1.0)
                or now - self._last >= 10.0):
            print(f"  t = {t:.6g} / {tf:g} s ({100 * frac:.0f} %)", file=self.stream, flush=True)
            self._last = now
            self._next = math.floor(frac * 10 + 1e-9) / 10 + 0.1

    def end(self) -> None:
        """Close the bar on a terminal."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class RowProgress:
    """A study's rows on stderr as they finish (``progress(k, total, text)``), the way every
    command reports (:mod:`adaptctl._progress`): on a terminal a tqdm bar counts the rows
    and each row's line is printed above it; in a file or a pipe the row lines alone, each
    one saying ``[k/total]``. Nothing under ``--quiet``."""

    def __init__(self, desc: str, quiet: bool, stream=None):
        from adaptctl._progress import is_terminal

        self.desc, self.quiet = desc, quiet
        self.stream = sys.stderr if stream is None else stream
        self.tty = is_terminal(self.stream)
        self._bar = None

    def __call__(self, k: int, total: int, text: str) -> None:
        if self.quiet:
            return
        line = f"  [{k}/{total}] {text}"
        if not self.tty:
            print(line, file=self.stream, flush=True)
            return
        if self._bar is None:
            from adaptctl._progress import bar

            self._bar = bar(total, desc=self.desc, unit="run", initial=k - 1,
                            stream=self.stream, leave=False)
        self._bar.write(line, file=self.stream)
        self._bar.update(k - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class CompileProgress:
    """The compile steps' lines (:mod:`adaptctl.sim.ticker`) on stderr.

    Called as ``progress(line, final)``. On a terminal the step's line is rewritten in
    place (``\\r``, the rest of a longer earlier line blanked) and finished with a newline
    on ``final``; to a file or a pipe each update is a line of its own, with no ``\\r``.
    While a tqdm bar is open on the stream (a sweep's), each line is written above it
    (``tqdm.write``), so that neither overwrites the other.
    """

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self._width = 0

    def __call__(self, line: str, final: bool) -> None:
        text = f"  {line}"
        bars = self._bars()
        if bars is not None:  # a progress bar (a sweep's) on the line: printed above it
            bars.write(text, file=self.stream)
        elif self.tty:
            pad = " " * max(0, self._width - len(text))
            print(f"\r{text}{pad}", end="\n" if final else "", file=self.stream, flush=True)
            self._width = 0 if final else len(text)
        else:
            print(text, file=self.stream, flush=True)

    def _bars(self):
        """tqdm's class while one of its bars is open on this stream, else ``None``."""
        tqdm = getattr(sys.modules.get("tqdm"), "tqdm", None)  # never imported for this
        instances = getattr(tqdm, "_instances", ())
        return tqdm if any(getattr(b, "fp", None) is not None and not b.disable
                           and _same_stream(b.fp, self.stream) for b in list(instances)) \
            else None


def _same_stream(wrapped, stream) -> bool:
    # tqdm keeps its file wrapped (DisableOnWriteError, with the file as ``_wrapped``)
    return wrapped is stream or getattr(wrapped, "_wrapped", None) is stream


@contextlib.contextmanager
def compile_progress(quiet: bool, stream=None):
    """Within the block, a compile that takes longer than a second says what it compiles
    and its elapsed time, every 2 s, on stderr (:class:`CompileProgress`); nothing under
    ``--quiet``."""
    from adaptctl.sim.ticker import reporting_to

    with reporting_to(None if quiet else CompileProgress(stream)):
        yield


def reports_compiles(run):
    """A command's ``run(args)`` with :func:`compile_progress` installed (``args.quiet``)."""
    import functools

    @functools.wraps(run)
    def wrapped(args):
        with compile_progress(getattr(args, "quiet", False)):
            return run(args)

    return wrapped


@contextlib.contextmanager
def output_dir(path, what: str):
    """``--out``: checked, created and locked for the whole command (``None``: no output)."""
    if path is None:
        yield None
        return
    from adaptctl import io

    out = io.prepare_output_dir(path)
    with io.DirectoryLock(out, what):
        yield out


def note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr)


def say(quiet: bool):
    """A ``print(msg)`` to stderr, indented, or ``None`` under ``--quiet``."""
    return None if quiet else (lambda msg: print(f"  {msg}", file=sys.stderr, flush=True))


def floats(text: str, name: str) -> list[float]:
    """``--NAME 1,2,3`` -> [1.0, 2.0, 3.0] (exit 2 with an example otherwise)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"--{name} expects comma-separated numbers, got {text!r}",
                             hint=f"e.g. --{name} 0.02,0.01,0.005") from None


def write_png(draw, path) -> None:
    """``draw()``'s figure written atomically to ``path``, then closed (pyplot keeps every
    open figure: a command run in-process again and again, from a notebook or a test,
    would hold them all); the non-interactive backend is chosen before ``draw`` imports
    pyplot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adaptctl import io

    fig = draw()
    try:
        io.write_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)


STRICT_HELP = ("refuse (exit 2) a start outside the design's sets (the initial tracking error "
               "outside E0, an initial estimate outside Omega) instead of warning")


def add_strict(p) -> None:
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)


def check_start(setup, strict: bool, result=None) -> None:
    """Warn on stderr about initial values outside the design's sets, or, with ``strict``,
    raise :class:`ParameterError` (exit 2); :mod:`adaptctl.scenarios.initial`. With a
    ``result``, its recorded tracking error at t = 0 is used (nothing more is evaluated)."""
    from adaptctl.scenarios.initial import check_initial

    e0 = None
    if result is not None and result.t.size:
        names = [n for n in result.signal_names if n.startswith("e.")]
        e0 = [result.signal(f"e.{i + 1}")[0] for i in range(len(names))] or None
    check_initial(setup, strict, warn=lambda m: print(f"warning: {m}", file=sys.stderr),
                  e0=e0)
