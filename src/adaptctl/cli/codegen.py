"""``adaptctl codegen SCENARIO --set Ts=... --out DIR``: the controller as C99 (``PREFIX.h``,
``PREFIX.c``, ``main.c``, ``Makefile``, ``README.md``); ``--verify`` compiles it and closes
adaptctl's loop around it (``docs/codegen.md``)."""

from __future__ import annotations

import sys

from adaptctl.cli._common import (EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK,
                                  SCENARIO_HELP, add_component, add_quiet, add_set,
                                  components, output_dir, reports_compiles, say, subparser)
from adaptctl.errors import ParameterError


def add_parser(sub) -> None:
    p = subparser(sub, "codegen", "generate C code for the controller and verify it in the "
                  "loop")
    p.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    add_set(p, "NAME=VALUE: a scenario or loop parameter, as for run; Ts (the board's "
            "sampling period, s) is required; discrete_law is set to 1")
    p.add_argument("--out", metavar="DIR", required=True, help="the folder to write (created)")
    p.add_argument("--name", default="ctrl", metavar="PREFIX",
                   help="prefix of the C names and files (default: ctrl)")
    p.add_argument("--real", choices=("double", "float"), default="double",
                   help="the type the controller computes in (default: double)")
    p.add_argument("--verify", action="store_true",
                   help="compile the code, run the closed loop with it and compare u with "
                   "adaptctl's own run at every sample (exit 1 above the tolerance)")
    p.add_argument("--tol", type=float, default=None, metavar="TOL",
                   help="--verify's tolerance on max |u_C - u_sim| (default 1e-9 in double; "
                   "in float the default checks the relative difference against 1e-2)")
    add_component(p)
    add_quiet(p)
    p.set_defaults(func=run)


@reports_compiles
def run(args) -> int:
    from adaptctl import codegen
    from adaptctl.analysis.design_cache import reporting_to
    from adaptctl.scenarios import parse_assignments

    codegen.check_prefix(args.name)
    if args.tol is not None and not args.tol >= 0:
        raise ParameterError(f"--tol must be a number >= 0, got {args.tol}")
    over = parse_assignments(args.set)
    comps = components(args.component)
    with output_dir(args.out, "codegen") as out:
        with reporting_to(say(args.quiet)):
            gen = codegen.generate(args.scenario, out, over, name=args.name, real=args.real,
                                   components=comps)
        print(f"wrote {out}/" + ", ".join(gen.files))
        if not args.verify:
            return EXIT_OK
        if not args.quiet:
            print("  verifying: compiling, then the closed loop with the compiled controller "
                  "and adaptctl's own run ...", file=sys.stderr)
        v = codegen.verify(gen)
        tol = args.tol if args.tol is not None else (codegen.TOLERANCE if args.real == "double"
                                                     else None)
        rel_tol = codegen.FLOAT_REL_TOLERANCE if args.real == "float" and tol is None else None
        print(f"verify ({v.real}, {v.samples} samples over {v.t_final:g} s): max |u_C - u_sim| "
              f"= {v.max_abs_du:.3g} (relative {v.rel_du:.3g} of max |u| {v.max_abs_u:.4g}); "
              f"max |y_C - y_sim| = {v.max_abs_dy:.3g}; max |theta_C - theta_sim| = "
              f"{v.max_abs_dtheta:.3g}; status {v.status}")
        # the README and codegen.json record what was measured
        codegen.generate(args.scenario, out, over, name=args.name, real=args.real,
                         components=comps, verification=v.as_dict())
        if v.status == "interrupted":
            print("interrupted (Ctrl-C): the code is written, the verification incomplete",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
        if v.status != "ok":
            print(f"error: the verification run stopped early ({v.status})", file=sys.stderr)
            return EXIT_FAILED
        if not v.init_matches:
            print("error: the C initial state or default parameters differ from the "
                  "simulator's", file=sys.stderr)
            return EXIT_FAILED
        if tol is not None and v.max_abs_du > tol:
            print(f"error: max |u_C - u_sim| = {v.max_abs_du:.3g} is above the tolerance "
                  f"{tol:g}", file=sys.stderr)
            return EXIT_FAILED
        if rel_tol is not None and not v.rel_du <= rel_tol:
            print(f"error: the float build's u departs from the simulator's by {v.rel_du:.3g} "
                  f"of max |u| (above {rel_tol:g}): float's 24 bits do not carry this design "
                  "(its large gains: the observer's 1/eps^(i-1), an adaptation gain; "
                  "README.md, Limits); generate it in double", file=sys.stderr)
            return EXIT_FAILED
        print("ok: " + (f"within {tol:g}" if tol is not None else
                        f"relative difference within {rel_tol:g}"))
        return EXIT_OK


__all__ = ["add_parser", "run", "EXIT_BAD_INPUT"]
