"""``adaptctl list``: the registered scenarios, one line each."""

from __future__ import annotations

from adaptctl.cli._common import EXIT_OK, subparser


def add_parser(sub) -> None:
    p = subparser(sub, "list", "list the scenarios")
    p.set_defaults(func=run)


def run(args) -> int:
    from adaptctl.scenarios import summaries

    table = summaries()
    w = max(len(n) for n in table)
    for name, summary in table.items():
        print(f"{name:<{w}}  {summary}")
    return EXIT_OK
