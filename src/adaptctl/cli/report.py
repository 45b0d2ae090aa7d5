"""``adaptctl report DIR``: one self-contained ``DIR/report.html`` for a sweep's or a run's
``--out`` directory."""

from __future__ import annotations

from adaptctl.cli._common import EXIT_OK, add_quiet, say, subparser


def add_parser(sub) -> None:
    p = subparser(sub, "report", "write DIR/report.html: one self-contained page for a "
                  "sweep's or a run's --out directory (docs/reports.md)")
    p.add_argument("dir", metavar="DIR", help="the --out DIR of adaptctl sweep or adaptctl run")
    p.add_argument("--by", default=None, metavar="METRIC", help="the metric that ranks the "
                   "worst runs (default rms_error_last_10s)")
    p.add_argument("--worst", type=int, default=3, metavar="K",
                   help="show the K worst runs with their trajectories (default 3)")
    add_quiet(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Exit 0 once the page is written; bad input raises :class:`ParameterError` (exit 2)."""
    from adaptctl.report.html import write_report

    path = write_report(args.dir, by=args.by, worst=args.worst, progress=say(args.quiet))
    print(f"wrote {path}")
    return EXIT_OK
