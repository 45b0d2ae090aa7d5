"""``adaptctl params SCENARIO [--loop]``: the names ``--set`` accepts, with defaults and
ranges (or, with ``--loop``, the built loop's flat parameter array)."""

from __future__ import annotations

from adaptctl.cli._common import EXIT_OK, SCENARIO_HELP, subparser


def add_parser(sub) -> None:
    p = subparser(sub, "params", "list a scenario's parameters, defaults, allowed ranges "
                  "and sources")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--loop", action="store_true",
                   help="list the built loop's parameter names instead (component.name, e.g. "
                   "observer.eps), which --set also accepts; they set the flat parameter "
                   "array directly, after the design")
    p.set_defaults(func=run)


def run(args) -> int:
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
