"""``adaptctl design SCENARIO``: the computed design (K, P, the sets, c1..c4, the
zero-dynamics bound, the saturation levels, excitation) beside the documents' values."""

from __future__ import annotations

import signal
import sys

from adaptctl import _signals
from adaptctl.cli._common import (EXIT_INTERRUPTED, EXIT_OK, SCENARIO_HELP, add_quiet, add_set,
                                  output_dir, say, subparser)


def add_parser(sub) -> None:
    p = subparser(sub, "design", "compute and print a scenario's design: K, P, the sets, "
                  "c1..c4, the zero-dynamics bound, the saturation levels, excitation; "
                  "beside the printed values")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    add_set(p)
    p.add_argument("--out", metavar="DIR", help="write design.json and design.txt here")
    add_quiet(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from adaptctl import io
    from adaptctl.analysis.design_cache import reporting_to
    from adaptctl.scenarios import get, parse_assignments

    sc = get(args.scenario)
    values = sc.resolve(parse_assignments(args.set))
    with output_dir(args.out, "design") as out:
        if not args.quiet:
            print(f"{sc.name}: computing the design (sets, zero dynamics, saturation maxima) ...",
                  file=sys.stderr)
        with reporting_to(say(args.quiet)):
            rep = sc.design_report(values)
        text = rep.to_text()
        print(text)
        if out is not None:
            # the two files are written together: a Ctrl-C between them is held back
            with _signals.holding() as late:
                io.atomic_write_text(out / "design.json", rep.to_json() + "\n")
                io.atomic_write_text(out / "design.txt", text + "\n")
            print(f"wrote {out}/design.json, design.txt")
            if late:
                what = ("terminated (SIGTERM)" if signal.SIGTERM in late
                        else "interrupted (Ctrl-C)")
                print(f"{what} while the design was written: both files are complete",
                      file=sys.stderr)
                return EXIT_INTERRUPTED
    return EXIT_OK
