"""Dependency-free C code for the designed controller, verified in the loop.

:func:`generate` builds a scenario's fully discrete controller (``Ts > 0``,
``discrete_law=1``: the reference model, the observer, the adaptive law and, for ``m > 0``,
the input chain all update at the samples; ``docs/sampled_data.md``) and prints its
controller side as C99 (:mod:`adaptctl.codegen.c_printer`, a second printer of the same
plan the numba glue is printed from): ``PREFIX.h``, ``PREFIX.c``, a host ``main.c``, a
``Makefile`` and a ``README.md``. :func:`verify` compiles the code and closes adaptctl's loop
around it (:mod:`adaptctl.codegen.pil`). ``docs/codegen.md`` describes the workflow.

Examples
--------
>>> from adaptctl import codegen                                      # doctest: +SKIP
>>> g = codegen.generate("khalil-ex1-unknown", "out/ex1", {"Ts": "1e-3"})
>>> codegen.verify(g).max_abs_du                                       # 0.0 in double
"""

from __future__ import annotations

import json
import keyword
import re
from dataclasses import dataclass
from pathlib import Path

from adaptctl.codegen.c_printer import _C_KEYWORDS, CodegenError, CSource, partition, print_c
from adaptctl.codegen.pil import Verification
from adaptctl.errors import ParameterError

#: The double build's tolerance on ``max |u_C - u_sim|``.
TOLERANCE = 1e-9

#: The float build's default tolerance on the relative difference ``max |u_C - u_sim| /
#: max |u_sim|``: above it the float build is not the designed controller (README, Limits).
FLOAT_REL_TOLERANCE = 1e-2


def check_prefix(name: str) -> str:
    """``name`` if it is a C identifier usable as a prefix (at most 31 characters)."""
    if (not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,30}", name)
            or keyword.iskeyword(name) or name in _C_KEYWORDS or name == "main"):
        raise ParameterError(f"--name {name!r} is not a C identifier of at most 31 "
                             "characters", hint="letters, digits and underscores, not starting "
                             "with a digit, e.g. --name ctrl")
    if name.startswith("adaptctl_pil"):
        raise ParameterError(f"--name {name!r}: names starting adaptctl_pil are the "
                             "verification shim's own", hint="e.g. --name ctrl")
    return name



@dataclass
class Generated:
    """What :func:`generate` wrote."""

    out: Path | None
    prefix: str
    real: str
    source: CSource
    setup: object
    values: dict
    files: tuple[str, ...]
    readme: str


def _resolve(scenario, overrides):
    from adaptctl.scenarios import get

    sc = get(scenario) if isinstance(scenario, (str, Path)) else scenario
    over = dict(overrides or {})
    dl = over.get("discrete_law")
    if dl is not None:
        dl = sc.resolve({"discrete_law": dl}).get("discrete_law")  # checked: a number 0 or 1
    if dl is not None and float(dl) != 1.0:
        raise ParameterError("the C code is the fully discrete controller: discrete_law must "
                             "be 1", hint="leave discrete_law out (codegen sets it)")
    if "discrete_law" not in sc.param_names:
        raise ParameterError(f"scenario {sc.name} has no sampled-data mode, so no C form: its "
                             "loop runs in continuous time only",
                             hint="codegen takes the Khalil scenarios and scenario files "
                             "(adaptctl list)")
    over.pop("discrete_law", None)
    if not sc.resolve(over).get("Ts"):
        raise ParameterError("codegen needs the sampling period of the board: --set Ts=...",
                             hint="e.g. --set Ts=1e-3 (the code runs at that period)")
    over["discrete_law"] = 1
    return sc, sc.resolve(over), over


def generate(scenario, out=None, overrides=None, *, name: str = "ctrl", real: str = "double",
             components=None, verification: dict | None = None) -> Generated:
    """Print a scenario's controller as C and write the folder.

    Parameters
    ----------
    scenario : str, Path or Scenario
        A scenario name or scenario file (``adaptctl list``).
    out : str or Path, optional
        The folder to write (created); ``None``: nothing is written.
    overrides : mapping, optional
        ``--set`` values; ``Ts`` is required, ``discrete_law`` is set to 1.
    name : str
        The C prefix (``PREFIX_step``, ``PREFIX.h``).
    real : {"double", "float"}
        The type the controller computes in.
    components : mapping, optional
        Slots of the loop replaced (``Scenario.build(..., **components)``).
    verification : dict, optional
        A :meth:`Verification.as_dict` to record in the README.

    Raises
    ------
    AdaptctlError
        Bad input, or a loop with no C form (the message names the component).
    """
    from adaptctl import __version__, io

    check_prefix(name)
    if real not in ("double", "float"):
        raise ParameterError(f"--real must be double or float, got {real!r}")
    sc, values, over = _resolve(scenario, overrides)
    setup, values = sc.build(values, "output", **dict(components or {}))
    engine = setup.loop.engine
    plan = engine.plan
    p = setup.params if setup.params is not None else engine.param_vector()
    src = print_c(plan, name, real, defaults=p, title=f"{sc.name}: {sc.summary}")
    classes = {c.name: type(c).__name__ for c in engine.components}
    docs = {c.name: ((type(c).__doc__ or type(c).__name__).strip().splitlines()[0])
            for c in engine.components}
    given = {k: v for k, v in (overrides or {}).items()}
    info = {"title": sc.summary, "version": __version__, "scenario": sc.name,
            "overrides": given, "param_names": plan.param_names, "param_values": list(p),
            "state_names": plan.state_names, "x0": list(plan.x0),
            "Ts": float(p[plan.ts_index]), "docs": docs}
    from adaptctl.codegen import files

    text = files.readme(src, name, real, info, classes, verification)
    written = ()
    if out is not None:
        d = io.prepare_output_dir(out)
        io.refuse_links(d)
        meta = {"scenario": sc.name, "overrides": {k: str(v) for k, v in given.items()},
                "prefix": name, "real": real, "Ts": info["Ts"], "adaptctl": __version__,
                "verification": verification}
        contents = {f"{name}.h": src.header, f"{name}.c": src.source,
                    "main.c": files.main_c(name), "Makefile": files.makefile(name),
                    "README.md": text, "codegen.json": json.dumps(meta, indent=2) + "\n"}
        for fname, body in contents.items():
            io.atomic_write_text(d / fname, body)
        written = tuple(contents)
    return Generated(Path(out) if out is not None else None, name, real, src, setup, values,
                     written, text)


def verify(gen: Generated, t_final: float | None = None, workdir=None) -> Verification:
    """Processor-in-the-loop check of a :func:`generate` result (:func:`pil.verify`)."""
    from adaptctl.codegen import pil

    return pil.verify(gen.setup, gen.source, gen.prefix, workdir=workdir, t_final=t_final)


__all__ = ["CodegenError", "FLOAT_REL_TOLERANCE", "Generated", "TOLERANCE", "check_prefix", "generate", "partition",
           "print_c", "verify"]
