"""Khalil's input-output model given symbolically (Lecture 4, slides 2-6; spec A.1-A.2).

    y^(n) = f0(X, z) + theta' f(X, z) + (g0(X, z) + theta' g(X, z)) u^(m),
    X = (y, ..., y^(n-1)),  z = (u, ..., u^(m-1))

``g0`` and ``g`` are numbers (slide 2) or, as slide 7 allows, expressions of the state
(then ``m = 0``: the change of variables below divides by a constant gain). The user
writes ``f0``, ``f`` (and expressions of ``g0``, ``g``) in the signal names of :mod:`adaptctl.symbolic.signals`
(``y, dy, d2y, ...``, ``u, du, ...``) and the names of known constants; this module

- compiles them into the kernels of :class:`adaptctl.components.IOModel`
  (:attr:`SymbolicIOModel.io_model`);
- derives the normal form of the dynamically extended system (slide 6; spec A.2)::

      zeta_i = z_i - x_(n-m+i) / (g0 + theta'g),           i = 1..m
      zeta_i' = zeta_(i+1)  (i < m),
      zeta_m' = -(f0 + theta'f) / (g0 + theta'g)  at  z_i = zeta_i + x_(n-m+i)/(g0 + theta'g)

  whose zero dynamics (``x = 0``, or ``x`` along the reference) must be bounded
  (minimum-phase assumption of slide 6);
- writes the certainty-equivalence ``psi`` and ``phi`` of slides 9-10 as expressions,
  for design reports and for checking a hand derivation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cached_property

import sympy as sp

from adaptctl.components.model import IOModel
from adaptctl.errors import ParameterError
from adaptctl.symbolic import printer
from adaptctl.symbolic.signals import derivative_name, input_symbols, output_symbols


class SymbolicIOModel:
    """An :class:`~adaptctl.components.IOModel` defined by SymPy expressions.

    Parameters
    ----------
    n, m : int
        ``0 <= m < n``.
    f0 : str or sympy.Expr
        Known part of ``y^(n)``, in ``y, dy, ..., d{n-1}y, u, ..., d{m-1}u`` and ``params``.
        Text is parsed, never evaluated, in the grammar of
        :mod:`adaptctl.symbolic.safe_parse`; an expression is checked against it.
    f : mapping theta name -> str or sympy.Expr
        Regressor entry multiplying each unknown parameter; the keys name the parameters.
    g0 : float or str or sympy.Expr
        Known part of the high-frequency gain; an expression of ``X`` (and the
        parameters) makes the gain state-dependent (slide 7; needs ``m = 0``).
    g : mapping theta name -> float or expression, or sequence, shape (p,)
        Known high-frequency-gain coefficients, numbers or expressions as ``g0``;
        missing names count as 0.
    params : mapping str -> float, optional
        Known constants used in ``f0`` and ``f``.
    description : str

    Examples
    --------
    Khalil's Example 2 (slide 37): ``y''' = u + y - y'' + 2 theta (y y' + y'^2 + y y'') + u'``

    >>> mdl = SymbolicIOModel(3, 1, f0="u + y - d2y", f={"theta": "2*(y*dy + dy**2 + y*d2y)"},
    ...                       g0=1.0, g={"theta": 0.0})
    >>> mdl.zero_dynamics()
    -theta*(2*dy**2 + 2*d2y*y + 2*dy*y) - y - zeta_1
    """

    def __init__(self, n: int, m: int, f0, f: Mapping[str, object], g0: float = 0.0,
                 g: Mapping[str, float] | Sequence[float] | None = None,
                 params: Mapping[str, float] | None = None, description: str = ""):
        if not (isinstance(n, int) and n >= 1 and isinstance(m, int) and 0 <= m < n):
            raise ParameterError(f"the model needs integers 0 <= m < n, got n={n!r}, m={m!r}")
        if not f:
            raise ParameterError("the model needs at least one unknown parameter in f",
                                 hint='e.g. f={"theta": "2*(y*dy + dy**2 + y*d2y)"}')
        self.n, self.m = n, m
        self.description = description
        self.params = {printer.check_name(k, "parameter"): float(v)
                       for k, v in (params or {}).items()}
        self.theta_names = tuple(printer.check_name(k, "unknown parameter") for k in f)
        self.X = output_symbols(n)
        self.Z = input_symbols(m)
        self.v = sp.Symbol(derivative_name("u", m), real=True)
        self.theta = tuple(sp.Symbol(k, real=True) for k in self.theta_names)
        self.param_symbols = tuple(sp.Symbol(k, real=True) for k in self.params)
        clash = set(self.params) & set(self.theta_names)
        sig_names = {str(s) for s in self.X + self.Z + (self.v,)}
        clash |= (set(self.params) | set(self.theta_names)) & sig_names
        if clash:
            raise ParameterError(f"names used twice (signal, parameter or unknown): {sorted(clash)}")
        allowed = {str(s): s for s in self.X + self.Z + self.param_symbols}
        self.f0 = printer.to_expr(f0, allowed, "f0")
        self.f = tuple(printer.to_expr(f[k], allowed, f"f[{k}]") for k in self.theta_names)
        self.g0, self.g, self.gain_exprs = self._gains(g0, g, allowed)
        if self.state_dependent_gain and m > 0:
            raise ParameterError("a state-dependent gain g0(X, z), g(X, z) needs m = 0 (no "
                                 "input derivatives)",
                                 hint="the normal form of slide 6 divides by a constant "
                                      "g0 + theta'g; give g0 and g as numbers")

    def _gains(self, g0, g, allowed):
        """``(g0, g, exprs)``: floats when every entry is a constant (the compiled model then
        carries them as numbers, exactly as before), else the expressions; ``exprs`` is
        ``(g0, g_1, ..., g_p)`` as SymPy expressions either way."""
        if g is None:
            gin = [0.0] * len(self.theta_names)
        elif isinstance(g, Mapping):
            bad = set(g) - set(self.theta_names)
            if bad:
                raise ParameterError(f"g names {sorted(bad)} are not unknown parameters",
                                     hint="unknown parameters: " + ", ".join(self.theta_names))
            gin = [g.get(k, 0.0) for k in self.theta_names]
        else:
            gin = list(g)
            if len(gin) != len(self.theta_names):
                raise ParameterError(f"g has {len(gin)} entries, there are "
                                     f"{len(self.theta_names)} unknown parameters")
        raw = [g0] + gin
        names = ["g0"] + [f"g[{k}]" for k in self.theta_names]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw):
            vals = [float(v) for v in raw]  # constants: as before, never through SymPy
            return vals[0], tuple(vals[1:]), tuple(sp.nsimplify(v) for v in vals)
        exprs = tuple(printer.to_expr(v, allowed, what) for v, what in zip(raw, names))
        signals = set(self.X + self.Z)
        if not any(e.free_symbols & signals for e in exprs):
            # no signal in them: constants, even when written with the model's named
            # constants ("b" with params = {b = 2}), evaluated at those values here
            values = {sym: self.params[str(sym)] for sym in self.param_symbols}
            vals = [float(e.subs(values)) for e in exprs]
            return vals[0], tuple(vals[1:]), tuple(sp.nsimplify(v) for v in vals)
        return exprs[0], exprs[1:], exprs

    @property
    def state_dependent_gain(self) -> bool:
        """True when ``g0`` or ``g`` depends on the state (slide 7)."""
        return not isinstance(self.g0, float)

    @property
    def p(self) -> int:
        return len(self.theta_names)

    # -- compiled kernels ------------------------------------------------------------------
    @cached_property
    def io_model(self) -> IOModel:
        """The compiled :class:`IOModel` (kernels printed from the expressions)."""
        args = [("X", self.X), ("z", self.Z), ("p", self.param_symbols)]
        srcs = [printer.kernel_source("f0", args, [self.f0], None),
                printer.kernel_source("f", args, list(self.f), "out")]
        if self.state_dependent_gain:
            srcs.append(printer.kernel_source("gain", args, list(self.gain_exprs), "out"))
            mod = printer.compile_module(srcs, "model")
            return IOModel(n=self.n, m=self.m, theta_names=self.theta_names, f0=mod.f0,
                           f=mod.f, g0=0.0, g=(0.0,) * self.p, params=self.params,
                           description=self.description, gain=mod.gain)
        mod = printer.compile_module(srcs, "model")
        return IOModel(n=self.n, m=self.m, theta_names=self.theta_names, f0=mod.f0, f=mod.f,
                       g0=self.g0, g=self.g, params=self.params, description=self.description)

    # -- symbolic quantities ---------------------------------------------------------------
    def gain(self, theta=None) -> sp.Expr:
        """``g0 + theta'g`` (with the parameter symbols, or at ``theta``); an expression of
        ``X`` for a state-dependent gain."""
        th = self.theta if theta is None else theta
        g0, g = self.gain_exprs[0], self.gain_exprs[1:]
        return g0 + sum(gi * t for gi, t in zip(g, th))

    def highest_derivative(self, theta=None) -> sp.Expr:
        """``y^(n) = f0 + theta'f + (g0 + theta'g) v`` with ``v = u^(m)``."""
        th = self.theta if theta is None else theta
        return self.f0 + sum(t * fi for t, fi in zip(th, self.f)) + self.gain(th) * self.v

    def normal_form(self) -> dict:
        """The change of variables of slide 6 and the ``zeta`` dynamics.

        Returns
        -------
        dict with
            ``zeta`` : tuple of Symbol ``zeta_1..zeta_m``;
            ``definition`` : tuple of Expr, ``zeta_i = z_i - x_(n-m+i)/(g0 + theta'g)``;
            ``inverse`` : dict ``z_i -> zeta_i + x_(n-m+i)/(g0 + theta'g)``;
            ``rhs`` : tuple of Expr, ``zeta'`` in ``zeta``, ``X``, ``theta`` and the parameters.
        """
        m, n = self.m, self.n
        zeta = tuple(sp.Symbol(f"zeta_{i + 1}", real=True) for i in range(m))
        if m == 0:
            return {"zeta": (), "definition": (), "inverse": {}, "rhs": ()}
        gn = self.gain()
        xs = self.X
        definition = tuple(self.Z[i] - xs[n - m + i] / gn for i in range(m))
        inverse = {self.Z[i]: zeta[i] + xs[n - m + i] / gn for i in range(m)}
        drive = -(self.f0 + sum(t * fi for t, fi in zip(self.theta, self.f))) / gn
        rhs = tuple(zeta[1:]) + (sp.expand(drive.xreplace(inverse)),)
        return {"zeta": zeta, "definition": definition, "inverse": inverse, "rhs": rhs}

    def zero_dynamics(self) -> sp.Expr | None:
        """``zeta_m'`` of the normal form (``None`` when ``m = 0``: no zero dynamics)."""
        rhs = self.normal_form()["rhs"]
        return sp.simplify(rhs[-1]) if rhs else None

    def controller_expressions(self, K: Sequence[float], Pb2: Sequence[float]) -> dict:
        """``psi`` and ``phi`` of slides 9-10 in the error coordinates.

        Symbols: ``e_1..e_n`` (tracking error), ``yr_0..yr_n`` (``Y_R``), ``z`` as in the
        model, ``<name>_hat`` (estimates). ``Pb2 = 2 P b``, shape (n,).
        """
        n = self.n
        e = sp.symbols(f"e_1:{n + 1}", real=True)
        yr = sp.symbols(f"yr_0:{n + 1}", real=True)
        th = tuple(sp.Symbol(f"{k}_hat", real=True) for k in self.theta_names)
        sub = {self.X[i]: e[i] + yr[i] for i in range(n)}
        f0 = self.f0.xreplace(sub)
        f = [fi.xreplace(sub) for fi in self.f]
        g = [gi.xreplace(sub) for gi in self.gain_exprs[1:]]
        Ke = sum(sp.nsimplify(k) * ei for k, ei in zip(K, e))
        psi = (-Ke + yr[n] - f0 - sum(t * fi for t, fi in zip(th, f))) / self.gain(th).xreplace(sub)
        pbe = sum(sp.nsimplify(c) * ei for c, ei in zip(Pb2, e))
        phi = tuple(pbe * (fi + gi * psi) for fi, gi in zip(f, g))
        return {"e": e, "yr": yr, "theta_hat": th, "psi": psi, "phi": phi}
