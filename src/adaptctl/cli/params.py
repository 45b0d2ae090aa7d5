"""``adaptctl params SCENARIO [--loop]``: every name ``--set`` accepts, grouped, with its
default and range or choices (or, with ``--loop``, the built loop's flat parameter array)."""

from __future__ import annotations

from adaptctl.cli._common import EXIT_OK, SCENARIO_HELP, subparser


def add_parser(sub) -> None:
    p = subparser(sub, "params", "list every name --set accepts for a scenario, with its "
                  "default and allowed range: the scenario's parameters, sampling and noise, "
                  "the integrator, and the loop's component.name entries")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    p.add_argument("--loop", action="store_true",
                   help="list only the built loop's flat parameter array (component.name, "
                   "e.g. observer.eps, with its index order), which --set also accepts; "
                   "these set the array directly, after the design")
    p.set_defaults(func=run)


def run(args) -> int:
    from adaptctl.scenarios import get
    from adaptctl.scenarios.settable import GROUPS, describe, settable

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
    entries = settable(sc)
    w = max(len(e.name) for e in entries)
    for group, title in GROUPS.items():
        rows = [e for e in entries if e.group == group]
        if not rows:
            continue
        print(f"  {title}:")
        for e in rows:
            print(f"    {e.name:<{w}} {describe(e)}")
        print()
    print("  --set NAME=VALUE takes any of these; adaptctl params SCENARIO --loop lists the "
          "flat array alone")
    return EXIT_OK
