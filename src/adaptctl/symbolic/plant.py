"""Plants given as SymPy state equations; output derivatives by Lie derivatives.

    x' = F(x, u),  y = h(x)

For the adaptive design in input-output form (Khalil, Lecture 4, slides 2, 5, 8) the
state-feedback comparison mode needs ``y, y', ..., y^(n-1)`` as functions of the state and
of the input integrators ``z = (u, ..., u^(m-1))``. They are computed here as

    y^(k+1) = d/dt y^(k) = (d y^(k)/dx) F(x, u) + sum_j (d y^(k)/d u^(j)) u^(j+1),

and the same recursion gives ``y^(n)``, which :func:`check_io_form` compares with a
:class:`~adaptctl.symbolic.SymbolicIOModel` (for the flexible-joint manipulator of slide
8 this is the identity of spec A.12; for Example 2, slide 37, spec A.11).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from adaptctl.components.plant import Plant
from adaptctl.errors import DesignError, ParameterError
from adaptctl.symbolic import printer
from adaptctl.symbolic.signals import input_symbols


class SymbolicPlant:
    """A plant ``x' = F(x, u)``, ``y = h(x)`` written in SymPy.

    Parameters
    ----------
    states : sequence of str, shape (nx,)
    rhs : mapping state -> expression, or sequence of expressions, shape (nx,)
        In the state names, the input name, ``t`` and the parameter names. Text is
        parsed, never evaluated (:mod:`adaptctl.symbolic.safe_parse`).
    output : str or sympy.Expr
        ``y = h(x)`` (the measured output).
    params : mapping str -> float
        Physical constants, with their true values.
    input : str
        Name of the input (default ``"u"``; its derivatives are ``du``, ``d2u``, ...).
    description : str
    """

    def __init__(self, states: Sequence[str], rhs, output, params: Mapping[str, float] | None = None,
                 input: str = "u", description: str = ""):
        self.state_names = tuple(printer.check_name(s, "state") for s in states)
        self.params = {printer.check_name(k, "parameter"): float(v)
                       for k, v in (params or {}).items()}
        self.input_name = printer.check_name(input, "input")
        dup = set(self.state_names) & (set(self.params) | {self.input_name, "t"})
        if dup or len(set(self.state_names)) != len(self.state_names):
            raise ParameterError(f"state names must be distinct from each other, the input, "
                                 f"t and the parameters; clash: {sorted(dup) or self.state_names}")
        for k, v in self.params.items():
            if not np.isfinite(v):
                raise ParameterError(f"plant parameter {k} must be finite, got {v}")
        self.x = tuple(sp.Symbol(s, real=True) for s in self.state_names)
        self.u = sp.Symbol(self.input_name, real=True)
        self.t = sp.Symbol("t", real=True)
        self.param_symbols = tuple(sp.Symbol(k, real=True) for k in self.params)
        allowed = {str(s): s for s in self.x + (self.u, self.t) + self.param_symbols}
        if isinstance(rhs, Mapping):
            missing = [s for s in self.state_names if s not in rhs]
            if missing or set(rhs) - set(self.state_names):
                raise ParameterError(f"rhs must give one equation per state; missing {missing}, "
                                     f"extra {sorted(set(rhs) - set(self.state_names))}")
            rhs = [rhs[s] for s in self.state_names]
        if len(rhs) != len(self.x):
            raise ParameterError(f"rhs has {len(rhs)} equations for {len(self.x)} states")
        self.F = tuple(printer.to_expr(r, allowed, f"rhs of {s}")
                       for r, s in zip(rhs, self.state_names))
        no_u = {str(s): s for s in self.x + (self.t,) + self.param_symbols}
        self.h = printer.to_expr(output, no_u, "output (it may not depend on the input)")
        self.description = description

    def output_derivatives(self, n: int, m: int = 0) -> tuple[sp.Expr, ...]:
        """``(y, y', ..., y^(n))`` in the states, ``t``, the parameters and ``u, ..., u^(m)``.

        Raises
        ------
        DesignError
            If some ``y^(k)``, ``k < n``, depends on ``u^(m)``: then the dynamically
            extended plant does not have relative degree ``n`` (slide 5).
        """
        U = input_symbols(m + 1, self.input_name)
        out = [self.h]
        for k in range(n):
            cur = out[-1]
            d = sp.diff(cur, self.t)
            d += sum(sp.diff(cur, xi) * Fi for xi, Fi in zip(self.x, self.F))
            d += sum(sp.diff(cur, U[j]) * U[j + 1] for j in range(m))
            d = d.xreplace({self.u: U[0]}) if U[0] != self.u else d
            if d.has(sp.DiracDelta, sp.Heaviside, sp.Derivative, sp.Subs):
                # e.g. the derivative of sign() or Abs(): no kernel can be printed for it
                raise DesignError(f"y^({k + 1}) is not a function that can be computed: it "
                                  "differentiates a sign(), Abs() or another non-smooth term",
                                  hint="the output and its first n-1 derivatives must be "
                                  "smooth in the state; move the non-smooth term into the "
                                  "last equations")
            out.append(sp.expand(d))
        for k in range(n):
            if out[k].has(U[m]):
                raise DesignError(f"y^({k}) depends on u^({m}): the plant with {m} input "
                                  f"integrators does not have relative degree {n}",
                                  hint="check n and m of the input-output form (slide 5)")
        return tuple(out)

    def plant(self, n: int, m: int = 0, x0=None) -> Plant:
        """The compiled :class:`~adaptctl.components.Plant` with ``output_derivatives``."""
        ders = self.output_derivatives(n, m)[:n]
        U = input_symbols(m, self.input_name)
        args_rhs = [("t", self.t), ("x", self.x), ("u", self.u), ("p", self.param_symbols)]
        srcs = [printer.kernel_source("rhs", args_rhs, list(self.F), "dx"),
                printer.kernel_source("output", [("t", self.t), ("x", self.x),
                                                 ("p", self.param_symbols)], [self.h], None),
                printer.kernel_source("output_derivatives",
                                      [("t", self.t), ("x", self.x), ("z", U),
                                       ("p", self.param_symbols)], list(ders), "out")]
        mod = printer.compile_module(srcs, "plant")
        return Plant(states=self.state_names, params=self.params, rhs=mod.rhs,
                     output=mod.output, output_derivatives=mod.output_derivatives,
                     x0=tuple(x0) if x0 is not None else (), description=self.description)


def check_io_form(plant: SymbolicPlant, model, theta: Mapping[str, object], *,
                  n_points: int = 40, seed: int = 0, simplify: bool = True) -> dict:
    """Check that ``plant`` satisfies ``model``'s input-output form.

    The identity ``y^(n) = f0 + theta'f + (g0 + theta'g) u^(m)`` must hold for every state
    and input history, once the output derivatives of the model are replaced by the
    plant's Lie derivatives and ``theta`` by its expression in the plant's parameters.

    Parameters
    ----------
    plant : SymbolicPlant
    model : SymbolicIOModel
    theta : mapping unknown name -> expression in the plant's parameters
        E.g. ``{"theta_1": "g*L*M/I"}`` for slide 8.
    n_points : int
        Random points (states, inputs, and the plant's parameters at their values) at
        which the residual is evaluated numerically.

    Returns
    -------
    dict with ``max_residual`` (numerical, over the points), ``symbolic_zero``
    (``True`` if SymPy simplifies the residual to 0, ``None`` when ``simplify=False``),
    and ``residual`` (the simplified expression).
    """
    n, m = model.n, model.m
    ders = plant.output_derivatives(n, m)
    U = input_symbols(m + 1, plant.input_name)
    allowed = {str(s): s for s in plant.param_symbols}
    missing = [k for k in model.theta_names if k not in theta]
    if missing:
        raise ParameterError(f"theta needs an expression for {missing}",
                             hint="in the plant's parameters: " + ", ".join(allowed))
    th = [printer.to_expr(theta[k], allowed, f"theta[{k}]") for k in model.theta_names]
    sub = {model.X[i]: ders[i] for i in range(n)}
    sub.update({model.Z[j]: U[j] for j in range(m)})
    sub[model.v] = U[m]
    sub.update({sp.Symbol(k, real=True): v for k, v in model.params.items()})
    rhs = model.highest_derivative(theta=th).xreplace(sub)
    residual = ders[n] - rhs
    simplified = sp.simplify(residual) if simplify else residual
    rng = np.random.default_rng(seed)
    syms = list(plant.x) + list(U) + [plant.t]
    f = sp.lambdify(syms + list(plant.param_symbols), residual, "numpy")
    pv = list(plant.params.values())
    worst, finite = 0.0, 0
    with np.errstate(all="ignore"):
        for _ in range(n_points):
            pt = rng.uniform(-2.0, 2.0, len(syms))
            try:
                r = abs(float(f(*pt, *pv)))
            except (ArithmeticError, TypeError, ValueError):
                r = float("nan")
            # a point where an expression is undefined (log, sqrt of a negative) says
            # nothing; max() would silently drop the NaN, so count the points that do
            if np.isfinite(r):
                finite += 1
                worst = max(worst, r)
    if finite == 0:
        raise DesignError(f"the input-output form cannot be checked: the residual is not a "
                          f"finite number at any of {n_points} random points (states and "
                          "inputs in [-2, 2], the parameters at their values)",
                          hint="check that the expressions are defined there (log, sqrt, "
                          "division) and that theta is real at the parameter values")
    return {"max_residual": worst,
            "symbolic_zero": (simplified == 0) if simplify else None,
            "residual": simplified}
