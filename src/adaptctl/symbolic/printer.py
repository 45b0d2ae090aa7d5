"""SymPy expressions to numba kernel source, compiled through the disk-cached codegen.

SymPy's ``lambdify`` builds closures that numba can neither cache nor inline into the
generated closed loop (see :mod:`adaptctl.sim.codegen`), so the kernels are printed as
module-level source with SymPy's own :class:`~sympy.printing.pycode.PythonCodePrinter`
(``math.*`` calls, which numba compiles), after common-subexpression elimination with
:func:`sympy.cse`. Every symbol is renamed to a private local first, so a user's symbol
called ``p``, ``x`` or ``math`` cannot collide with the kernel's own names.
"""

from __future__ import annotations

import hashlib
import keyword
import math
import numbers
from collections.abc import Sequence

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from adaptctl.errors import ParameterError
from adaptctl.sim import codegen
from adaptctl.symbolic import safe_parse

_PRINTER = PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})


def check_name(name: str, what: str) -> str:
    """A symbol name must be an ASCII Python identifier (it names CSV columns and kernel
    locals; a non-ASCII one is refused naming the spelling Python reads it as, see
    :func:`adaptctl.symbolic.safe_parse.identifier_problem`)."""
    safe_parse.check_identifier(name, what)
    if keyword.iskeyword(name):
        raise ParameterError(f"{what} name {name!r} is not a valid identifier (a Python "
                             "keyword)", hint="use letters, digits and underscores, e.g. "
                             "theta_1")
    return name


def to_expr(value, symbols: dict[str, sp.Symbol], what: str) -> sp.Expr:
    """Parse ``value`` (text, a number or a SymPy expression) and check its free symbols.

    Text is parsed by :func:`adaptctl.symbolic.safe_parse.parse_expression`, which never
    evaluates it; a SymPy expression is checked against the same whitelist of functions
    and limits (:func:`~adaptctl.symbolic.safe_parse.check_expression`).

    Raises
    ------
    ParameterError
        For a syntax error (``cannot parse``), anything outside the expression grammar
        (``not allowed: ...``) or a symbol outside ``symbols`` (the message lists the
        valid names).
    """
    if isinstance(value, str):
        expr = safe_parse.parse_expression(value, symbols, what)
    elif isinstance(value, numbers.Real) and not isinstance(value, bool):
        if not math.isfinite(float(value)):
            raise ParameterError(f"{what}: not allowed: the number {value} (not finite)")
        if isinstance(value, numbers.Integral):
            expr = sp.Integer(int(value))
        else:
            expr = sp.Float(float(value))
        safe_parse.check_expression(expr, what)
    elif isinstance(value, sp.Basic):
        expr = safe_parse.check_expression(value, what)
    else:
        raise ParameterError(f"{what}: not an expression: {type(value).__name__} {value!r:.60}",
                             hint='write it as text, e.g. "-a0*sin(q)", or as a SymPy expression')
    known = set(symbols.values())
    unknown = sorted(str(s) for s in expr.free_symbols if s not in known)
    if unknown:
        raise ParameterError(f"{what} uses unknown symbol(s) {', '.join(unknown)}",
                             hint="allowed names: " + ", ".join(symbols))
    return expr


def _as_expr(e) -> sp.Expr:
    """A SymPy expression or a plain number; never a string (no parsing here: expressions
    arrive checked by :func:`to_expr`)."""
    if isinstance(e, sp.Basic):
        return e
    if isinstance(e, bool) or not isinstance(e, (int, float)):
        raise TypeError(f"kernel expressions must be SymPy expressions or numbers, got "
                        f"{type(e).__name__}")
    return sp.Integer(e) if isinstance(e, int) else sp.Float(e)


def kernel_source(name: str, args: Sequence[tuple[str, Sequence[sp.Symbol]]],
                  exprs: Sequence[sp.Expr], out: str | None) -> str:
    """Source of one ``@njit`` kernel.

    Parameters
    ----------
    name : str
        Function name.
    args : sequence of (argument name, symbols)
        An argument given a sequence of symbols is a float array whose entry ``i`` is
        ``symbols[i]`` (``None`` entries are unused); one given a single Symbol, or
        ``None`` (unused), is a scalar.
    exprs : sequence of sympy.Expr
        Values to compute.
    out : str or None
        Name of the output array argument (writes ``out[i] = exprs[i]``), or ``None`` to
        return ``exprs[0]``.
    """
    sig = [a for a, _ in args] + ([out] if out else [])
    rename = {}
    # forceinline: inlined by LLVM into the loop's glue, as the package's kernels (_jit.py)
    lines = ["@njit(cache=True, error_model='numpy', forceinline=True)",
             f"def {name}({', '.join(sig)}):"]
    for arg, syms in args:
        if syms is None or isinstance(syms, sp.Symbol):
            if syms is not None:
                loc = f"_s{len(rename)}"
                rename[syms] = sp.Symbol(loc)
                lines.append(f"    {loc} = {arg}")
            continue
        for i, s in enumerate(syms):
            if s is None:
                continue
            loc = f"_s{len(rename)}"
            rename[s] = sp.Symbol(loc)
            lines.append(f"    {loc} = {arg}[{i}]")
    exprs = [_as_expr(e).xreplace(rename) for e in exprs]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
    for sym, val in subs:
        lines.append(f"    {sym} = {_PRINTER.doprint(val)}")
    if out is None:
        lines.append(f"    return float({_PRINTER.doprint(reduced[0])})")
    else:
        for i, e in enumerate(reduced):
            lines.append(f"    {out}[{i}] = {_PRINTER.doprint(e)}")
        if not reduced:
            lines.append("    pass")
    return "\n".join(lines)


def compile_module(sources: Sequence[str], tag: str):
    """Compile kernel sources into one cached module; returns the module.

    The module name is a hash of the sources (and of the adaptctl, numba and numpy
    versions, through :func:`adaptctl.sim.codegen.load_kernels`).
    """
    body = "\n\n\n".join(sources)
    return codegen.load_kernels(body, prefix=f"adaptctl_sym_{tag}")


def stable_tag(*parts: str) -> str:
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:8]
