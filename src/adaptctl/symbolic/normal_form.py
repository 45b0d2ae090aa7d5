"""A plant in normal form, given once, as the approximation-based designs take it.

    x_i' = x_(i+1)  (i < n),   x_n' = F(x) + G(x) u,   y = x_1

(Khalil, Lecture 4, slides 49 and 53, ``m = 0``), with the designer's model ``F0, G0`` of
``F`` and ``G`` (Farrell-Polycarpou's known parts ``f_0, g_0``; Seshagiri-Khalil's prior).

The approximation-based scenarios need each function twice: as a numba kernel ``F(x, p)``
for the closed loop, and evaluated at many points ``F(X)`` (``X`` of shape (M, n)) for the
fits of the design. :class:`NormalFormModel` holds both, made from one definition:

- :func:`from_expressions`: SymPy expressions (or text, parsed by
  :mod:`adaptctl.symbolic.safe_parse`, never evaluated) in the states and the parameters.
  The kernels are printed by :mod:`adaptctl.symbolic.printer` into one cached module, with
  a compiled loop over the points beside each; the points' values therefore are the
  kernel's own, bit for bit.
- :func:`from_functions`: plain Python functions ``F(x) -> float`` of a state vector ``x``
  (``x[0]`` is ``x_1``), written with ``math``/``numpy`` operations numba compiles. They are
  compiled with ``numba.njit`` inside a generated module (so the closed loop can import
  them by name, and the module's key hashes the functions' code), with the same loops over
  the points.

The built-in pendulum (:mod:`adaptctl.models.pendulum`) is a :class:`NormalFormModel` of
hand-written kernels and numpy functions: the independent reference the two constructors
are tested against.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim.kernels import importable_name

#: the loops over the points (one per function), appended to a generated module
_MANY = '''

@njit(cache=True, error_model='numpy')
def {name}_many(X, p, out):
    for k in range(X.shape[0]):
        out[k] = {name}(X[k], p)
'''


@dataclass(frozen=True, eq=False)
class NormalFormModel:
    """``x_n' = F(x) + G(x) u`` with its kernels and its evaluation at many points.

    Attributes
    ----------
    states : tuple of str, shape (n,)
    F, G : numba dispatchers
        Module-level kernels ``F(x, p) -> float``, ``G(x, p)``; ``p`` the values of
        ``params`` in order.
    params : dict str -> float
        The true plant's parameters.
    F0, G0 : numba dispatchers
        The designer's model, kernels ``(x, p)`` with ``p`` the values of ``nominal``.
    nominal : dict str -> float
        The parameters of ``F0``, ``G0`` (the controller's ``controller.nominal.<name>``).
    F_numpy, G_numpy, F0_numpy, G0_numpy : callable
        ``f(X) -> ndarray (M,)`` for ``X`` of shape (M, n), at ``params`` (F, G) and at
        ``nominal`` (F0, G0).
    G_constant, G0_constant : float or None
        The value when it is known not to depend on ``x`` (None: unknown, or it does).
    description : str
    texts : dict
        ``F``, ``G``, ``F0``, ``G0`` as text, for the design summary.
    """

    states: tuple[str, ...]
    F: Callable
    G: Callable
    params: Mapping[str, float]
    F0: Callable
    G0: Callable
    nominal: Mapping[str, float]
    F_numpy: Callable
    G_numpy: Callable
    F0_numpy: Callable
    G0_numpy: Callable
    G_constant: float | None = None
    G0_constant: float | None = None
    description: str = ""
    texts: Mapping[str, str] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.states)

    def f_unknown(self, X) -> np.ndarray:
        """``F - F0`` at the points ``X`` (Farrell-Polycarpou's unknown part), shape (M,)."""
        return self.F_numpy(X) - self.F0_numpy(X)


def _many(fn, pvec: np.ndarray, n: int, what: str):
    """``f(X) -> (M,)`` by a compiled loop ``fn(X, p, out)`` over the rows of ``X``."""
    def f(X):
        X = np.ascontiguousarray(np.asarray(X, dtype=float).reshape(-1, n))
        out = np.empty(X.shape[0])
        fn(X, pvec, out)
        return out
    f.__name__ = what
    return f


def _states(states, n) -> tuple[str, ...]:
    from adaptctl.symbolic.printer import check_name

    if states is None:
        if n is None:
            raise ParameterError("give the states (names) or the order n of the plant")
        n = int(n)
        if not 1 <= n <= 10:
            raise ParameterError(f"the order n must be from 1 to 10, got {n}")
        states = tuple(f"x{i + 1}" for i in range(n))
    states = tuple(check_name(s, "state") for s in states)
    if not states or len(set(states)) != len(states):
        raise ParameterError(f"the states must be distinct names, at least one, got "
                             f"{list(states)}")
    return states


def _values(given, what: str) -> dict[str, float]:
    from adaptctl.symbolic.printer import check_name

    out = {}
    for k, v in dict(given or {}).items():
        check_name(k, what)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ParameterError(f"{what} {k} = {v!r} must be a finite number")
        out[k] = float(v)
    return out


def from_expressions(F, G, *, states: Sequence[str] | None = None, n: int | None = None,
                     params: Mapping[str, float] | None = None,
                     nominal: Mapping[str, float] | None = None, F0=None, G0=None,
                     description: str = "") -> NormalFormModel:
    """A :class:`NormalFormModel` from SymPy expressions (or text) in the states and params.

    Parameters
    ----------
    F, G : str, number or sympy.Expr
        ``x_n' = F(x) + G(x) u``, in the state names and the parameter names.
    states : sequence of str, optional
        Default ``x1 .. xn`` (give ``n``).
    n : int, optional
        The order, when ``states`` is not given.
    params : mapping str -> float
        The true values of the parameters.
    nominal : mapping str -> float, optional
        The designer's values of some parameters (the others keep their true values).
    F0, G0 : str, number or sympy.Expr, optional
        The designer's model of F and G (default F and G themselves), evaluated at the
        ``nominal`` values. At least one of ``nominal``, ``F0``, ``G0`` must be given: a
        design whose model is the truth learns nothing.

    Raises
    ------
    ParameterError
        An expression that does not parse, uses an unknown name (or ``u``, ``t``), or a
        malformed name or value.
    """
    import sympy as sp

    from adaptctl.symbolic import printer

    states = _states(states, n)
    params = _values(params, "parameter")
    clash = set(states) & set(params)
    if clash:
        raise ParameterError(f"names used both as states and parameters: {sorted(clash)}")
    nominal_given = _values(nominal, "nominal parameter")
    unknown = sorted(set(nominal_given) - set(params))
    if unknown:
        raise ParameterError(f"nominal gives value(s) for {unknown}, which are not "
                             "parameters", hint="parameters: " + (", ".join(params) or "none"))
    if nominal is None and F0 is None and G0 is None:
        raise ParameterError("the designer's model is missing: give nominal parameter "
                             "values, or F0 and G0 (F0 = 0 for no prior)",
                             hint="with neither, the controller would know F and G exactly")
    nom = {**params, **nominal_given}
    xs = tuple(sp.Symbol(s, real=True) for s in states)
    ps = tuple(sp.Symbol(k, real=True) for k in params)
    allowed = {str(s): s for s in xs + ps}
    exprs = {}
    for key, value in (("F", F), ("G", G), ("F0", F if F0 is None else F0),
                       ("G0", G if G0 is None else G0)):
        if value is None:
            raise ParameterError(f"{key} is missing", hint=f"x_n' = F(x) + G(x) u: give {key}")
        exprs[key] = printer.to_expr(value, allowed, key)
    args = [("x", xs), ("p", ps)]
    body = "\n\n\n".join(printer.kernel_source(k, args, [exprs[k]], None) + _MANY.format(name=k)
                         for k in ("F", "G", "F0", "G0"))
    mod = printer.compile_module([body], "normal_form")
    pv, nv = np.array(list(params.values()), float), np.array(list(nom.values()), float)
    xset = set(xs)

    def const(e, values):
        if e.free_symbols & xset:
            return None
        return float(e.xreplace({s: values[str(s)] for s in ps}))

    n_ = len(states)
    for key, vals in (("G", params), ("G0", nom)):
        c = const(exprs[key], vals)
        if c is not None and not math.isfinite(c):
            raise ParameterError(f"{key} = {exprs[key]} is not finite at the parameter values")
    return NormalFormModel(
        states=states, F=mod.F, G=mod.G, params=params, F0=mod.F0, G0=mod.G0, nominal=nom,
        F_numpy=_many(mod.F_many, pv, n_, "F"), G_numpy=_many(mod.G_many, pv, n_, "G"),
        F0_numpy=_many(mod.F0_many, nv, n_, "F0"), G0_numpy=_many(mod.G0_many, nv, n_, "G0"),
        G_constant=const(exprs["G"], params), G0_constant=const(exprs["G0"], nom),
        description=description, texts={k: str(e) for k, e in exprs.items()})


def _function_ref(fn, what: str) -> tuple[str, str, object]:
    """``(module, name, python function)`` of a module-level Python function (or of the
    ``py_func`` of a numba dispatcher)."""
    py = getattr(fn, "py_func", fn)
    if not inspect.isfunction(py):
        raise ParameterError(f"{what} must be a Python function of the state vector x, got "
                             f"{type(fn).__name__}",
                             hint="def F(x): return -math.sin(x[0]) - 0.5 * x[1]")
    ref = importable_name(fn, py)
    if ref is None:
        raise ParameterError(f"{what} ({py.__module__}.{py.__qualname__}) is not a "
                             "module-level function importable by that name",
                             hint="define it with def at the top level of a module or script "
                                  "(not a lambda, a closure or a method): the compiled loop "
                                  "imports it by name")
    return ref[0], ref[1], py


def _code_digest(py) -> str:
    """What the function computes, for the generated module's key: its code and the
    numbers it reads from its module (a module without a source file, e.g. an
    interactive session, would otherwise hash to the same key for a redefined F)."""
    h = hashlib.sha256()

    def code(c):
        h.update(c.co_code)
        h.update(repr(c.co_names).encode())
        for k in c.co_consts:
            if inspect.iscode(k):
                code(k)
            else:
                h.update(repr(k).encode())
    code(py.__code__)
    for name in py.__code__.co_names:
        v = py.__globals__.get(name)
        if isinstance(v, (numbers.Number, str, tuple)):
            h.update(f"{name}={v!r}".encode())
    return h.hexdigest()[:16]


_FUNCTION = '''
_j_{name} = njit(error_model='numpy', forceinline=True)(_u_{name})


@njit(cache=True, error_model='numpy', forceinline=True)
def {name}(x, p):
    return float(_j_{name}(x))
'''


def from_functions(F, G, *, F0, G0, states: Sequence[str] | None = None,
                   n: int | None = None, description: str = "") -> NormalFormModel:
    """A :class:`NormalFormModel` from Python functions of the state vector.

    Parameters
    ----------
    F, G : callable
        ``F(x) -> float`` with ``x`` a float array of shape (n,) (``x[0]`` is ``x_1``),
        defined at module level and written with ``math`` or ``numpy`` functions that numba
        compiles (no Python objects, no I/O). The plant has no parameters of its own: the
        constants are in the functions.
    F0, G0 : callable
        The designer's model, functions like ``F`` (``lambda``-free: module level).
        ``def F0(x): return 0.0`` for no prior.
    states : sequence of str, optional
        Default ``x1 .. xn`` (give ``n``).

    Returns
    -------
    NormalFormModel
        Its kernels are ``numba.njit`` of the functions, inside a generated module whose
        key hashes their module's source and their code (a changed function is recompiled).

    Raises
    ------
    ParameterError
        A function that is not a module-level Python function, or that numba cannot
        compile or that does not return a finite number at ``x = 0`` (the message says
        which).
    """
    from adaptctl.sim import codegen

    states = _states(states, n)
    funcs = {"F": F, "G": G, "F0": F0, "G0": G0}
    imports, parts, texts = {}, [], {}
    for key, fn in funcs.items():
        if fn is None:
            raise ParameterError(f"{key} is missing", hint="give F, G, F0 and G0 (F0 may "
                                 "be a function returning 0.0)")
        mod, name, py = _function_ref(fn, key)
        imports[f"_u_{key}"] = (mod, name)
        parts.append(f"# {key}: {mod}.{name}, code {_code_digest(py)}"
                     + _FUNCTION.format(name=key) + _MANY.format(name=key))
        texts[key] = f"{mod}.{name}"
    try:
        generated = codegen.load_kernels("\n\n".join(parts), prefix="adaptctl_nf",
                                         imports=imports)
    except ImportError as exc:
        raise ParameterError(f"cannot import the plant's functions: {exc}") from None
    n_ = len(states)
    empty = np.zeros(0)
    x0 = np.zeros((1, n_))
    out = {}
    for key in funcs:
        f = _many(getattr(generated, f"{key}_many"), empty, n_, key)
        try:
            v = f(x0)
        except Exception as exc:  # numba's typing errors are long: the first line says it
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ParameterError(f"{key} ({texts[key]}) cannot be compiled by numba: "
                                 f"{first[:200]}",
                                 hint="write it with math/numpy functions of the array x, "
                                      "returning a float") from None
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"{key} ({texts[key]}) is not finite at x = 0")
        out[key] = f
    return NormalFormModel(
        states=states, F=generated.F, G=generated.G, params={}, F0=generated.F0,
        G0=generated.G0, nominal={}, F_numpy=out["F"], G_numpy=out["G"],
        F0_numpy=out["F0"], G0_numpy=out["G0"], description=description, texts=texts)


def normal_form(F, G, **kwargs) -> NormalFormModel:
    """:func:`from_functions` when ``F`` is callable, else :func:`from_expressions`."""
    if isinstance(F, NormalFormModel):
        if G is not None or kwargs:
            raise ParameterError("a NormalFormModel is the whole plant: give no G or other "
                                 "plant arguments with it")
        return F
    if callable(F) and not hasattr(F, "free_symbols"):
        return from_functions(F, G, **kwargs)
    return from_expressions(F, G, **kwargs)


__all__ = ["NormalFormModel", "from_expressions", "from_functions", "normal_form"]
