"""``adaptctl warm [SCENARIO ...]``: compile and cache the scenarios' loops now, so that
their first ``run`` (or ``sweep``, ``study``) loads them instead of compiling.

Each scenario is built at its default settings in both feedback modes (output, state) and
its loop compiled (:meth:`adaptctl.sim.closed_loop.ClosedLoop.compile`) without being
simulated; the integration driver is loaded first (compiled, once per installation, if it
is not cached). A tqdm bar on stderr counts the loops and names the one being compiled;
then one line a loop on stdout says whether it was compiled or already cached, and the
seconds its step took (the build at the defaults and the compile or the load). Every name is resolved before anything compiles: an
unknown scenario is exit 2 at once. Ctrl-C is exit 130; the loops finished so far stay
cached (numba writes each entry whole).

A scenario without a state-feedback mode (the sliding loops) says so on that line. A
sampled-data variant (``--set Ts=...``) or a replaced component is another loop, which
this does not warm: its first run compiles it.
"""

from __future__ import annotations

import sys
import time

from adaptctl.cli._common import (EXIT_INTERRUPTED, EXIT_OK, SCENARIO_HELP, add_quiet,
                                  subparser)

#: The feedback modes warmed for each scenario (``run --feedback``'s choices).
MODES = ("output", "state")


def add_parser(sub) -> None:
    p = subparser(sub, "warm", "compile and cache scenarios' loops before their first run",
                  description="Compile and cache the closed loops of the named scenarios "
                  "(all registered scenarios when none is named) at their default settings, "
                  "in both feedback modes, so that their first run loads them instead of "
                  "compiling. Prints one line a loop: compiled or already cached, and the "
                  "seconds it took.")
    p.add_argument("scenario", metavar="SCENARIO", nargs="*",
                   help=SCENARIO_HELP + "; default: every scenario `adaptctl list` shows")
    add_quiet(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from adaptctl.scenarios import get, names

    # every name resolved (exit 2 for an unknown one) before anything compiles
    scenarios = [get(name) for name in dict.fromkeys(args.scenario or names())]
    steps = [(sc, mode) for sc in scenarios for mode in MODES]
    lines, interrupted = [], False
    bar = _bar(len(steps) + 1, args.quiet)
    try:
        lines.append(_step(bar, "the integration driver", _driver))
        seen = {}
        for sc, mode in steps:
            label = f"{sc.name} ({mode} feedback)"
            lines.append(_step(bar, label, lambda sc=sc, mode=mode, label=label:
                               _loop(sc, mode, label, seen)))
    except KeyboardInterrupt:
        interrupted = True
    finally:  # also before an error's message: the loops done so far
        bar.close()
        for line in lines:
            print(line)
    if interrupted:
        print(f"interrupted (Ctrl-C): {len(lines)} of {len(steps) + 1} steps done; those "
              "stay cached", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK


def _bar(total: int, quiet: bool):
    from adaptctl._progress import bar

    # a tqdm bar on a terminal, separate lines in a file or a pipe (adaptctl._progress)
    return bar(total, desc="warm", unit="loops", disable=quiet, leave=False,
               bar_format="{desc}: {n}/{total} {bar} {elapsed}{postfix}")


def _step(bar, label: str, work) -> str:
    """``work()`` (-> compiled?) under the bar, named ``label``; its result line."""
    from adaptctl.sim.ticker import reporting_to

    bar.set_description_str(f"compiling {label}", refresh=True)
    t0 = time.perf_counter()
    from adaptctl._progress import Lines

    if isinstance(bar, Lines):  # a file or a pipe: the compile steps' own lines
        say = (None if bar.disable else lambda line, final: bar.write(f"  {line}"))
    else:  # their lines would break the bar: their elapsed time goes into it
        def say(line, final):
            if not final:
                bar.set_postfix_str(line.removeprefix("compiling ").replace(" ...", ""),
                                    refresh=True)
    with reporting_to(say):
        state = work()
    seconds = time.perf_counter() - t0
    bar.set_postfix_str("", refresh=False)
    bar.update(1)
    return f"{label}: {state}, {seconds:.2f} s"


def _driver() -> str:
    """Load the integration driver (or compile it, once per installation)."""
    from adaptctl.sim import _driver as D
    from adaptctl.sim.simulate import warm_up

    misses = sum(D._segment.stats.cache_misses.values())
    warm_up()
    return "compiled" if sum(D._segment.stats.cache_misses.values()) > misses \
        else "already cached"


def _loop(sc, mode: str, label: str, seen: dict) -> str:
    """Build ``sc`` at its defaults in ``mode`` and compile its loop (not simulated).

    A scenario that refuses the state-feedback mode (the sliding observer-controller runs
    in output feedback only) says so on its line; a refused output mode is bad input.

    ``seen``: callback id -> the label of the step that made it, in this process. A
    callback made in this step that numba did not load from its cache was compiled; a loop
    of an earlier step's structure shares its compiled glue.
    """
    from adaptctl.errors import ParameterError

    try:
        setup, _ = sc.build({}, mode)
    except ParameterError as exc:
        if mode == "output":
            raise
        return f"not available ({exc.message})"  # e.g. the sliding loops: output only
    comp = setup.loop.compile()
    new = [cb for cb in comp.callbacks if id(cb) not in seen]
    glue = seen.get(id(comp.callbacks[0]))
    for cb in new:
        seen[id(cb)] = label
    if any(cb.cache_hits == 0 for cb in new):
        return "compiled"
    return "already cached" + (f" (the same loop as {glue})" if glue else "")
