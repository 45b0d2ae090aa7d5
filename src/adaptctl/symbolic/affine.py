"""Affine SISO models in SymPy: Lie derivatives, relative degree, the observability map.

    x' = f(x) + g(x) u,   y = h(x),   x in R^n

References: the sliding observer-controller paper reconstructed in ``docs/sliding.md``
(its eqs. (11)-(13), (40)-(42)); A. Isidori, *Nonlinear Control Systems*, 3rd ed., 1995,
sec. 4.1 (relative degree); R. Marino and P. Tomei, *Nonlinear Control Design*, 1995
(the observability map).

- Lie derivatives ``L_f^i h`` and ``L_g L_f^i h``; the relative degree ``rho``
  (paper eq. (12)): ``L_g L_f^i h = 0`` for ``i <= rho - 2``, ``L_g L_f^(rho-1) h != 0``.
- The observability map ``z = T(x) = [h, L_f h, ..., L_f^(n-1) h]`` and its Jacobian. In
  these coordinates ``z_i' = z_(i+1) + L_g L_f^(i-1) h u`` (i < n) and
  ``z_n' = L_f^n h + L_g L_f^(n-1) h u``: the paper's form (11) with the output-injection
  terms (13), ``psi_o(z, u)`` evaluated at ``x = T^-1(z)``.
- :meth:`AffineModel.check_diffeomorphism`: the symbolic determinant of ``dT/dx`` (where
  SymPy simplifies it) and its rank and conditioning at sampled points of a region.
- :meth:`AffineModel.inverse`: ``T^-1`` solved symbolically when ``T`` is linear in ``x``
  or SymPy's ``solve`` returns exactly one solution; otherwise the compiled kernels invert
  ``T`` by Newton's iteration (:meth:`AffineModel.kernels`).

Every expression is parsed by the whitelist parser (:mod:`adaptctl.symbolic.safe_parse`),
never evaluated; kernels are printed by :mod:`adaptctl.symbolic.printer`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cached_property

import numpy as np
import sympy as sp

from adaptctl.errors import DesignError, ParameterError
from adaptctl.symbolic import printer

#: Newton's iteration for T^-1 (used when SymPy finds no unique inverse): at most this many
#: iterations from ``newton_start``, stopping at |dx| <= NEWTON_TOL (1 + |x|).
NEWTON_ITER = 50
NEWTON_TOL = 1e-13


def _is_linear(expr: sp.Expr, var: sp.Symbol) -> bool:
    """``expr`` is a polynomial of degree 1 in ``var`` (other symbols and functions allowed)."""
    try:
        return sp.Poly(expr, var).degree() == 1
    except sp.PolynomialError:
        return False


def _zero(expr: sp.Expr) -> bool:
    """``expr`` is identically zero (after simplification)."""
    if expr == 0:
        return True
    return sp.simplify(expr) == 0


class AffineModel:
    """An affine SISO model ``x' = f(x) + g(x) u``, ``y = h(x)``, given in SymPy.

    Parameters
    ----------
    states : sequence of str, shape (n,)
    f, g : sequence of (str or sympy.Expr), shape (n,), or mapping state -> expression
        Drift and input vector field, in the state and parameter names.
    h : str or sympy.Expr
        The measured output.
    params : mapping str -> float
        Named constants with their values (the *true* values; a component can take other,
        nominal values for the same names).
    description : str

    Raises
    ------
    ParameterError
        For malformed names or expressions (messages from the safe parser).

    Examples
    --------
    >>> m = AffineModel(["x1", "x2"], f=["x2", "-sin(x1)"], g=["0", "1"], h="x1")
    >>> m.relative_degree
    2
    """

    def __init__(self, states: Sequence[str], f, g, h, params: Mapping[str, float] | None = None,
                 description: str = ""):
        if isinstance(states, str) or len(states) == 0:
            raise ParameterError(f"states must be a non-empty list of names, got {states!r}")
        self.state_names = tuple(printer.check_name(s, "state") for s in states)
        if len(set(self.state_names)) != len(self.state_names):
            raise ParameterError(f"state names repeat: {self.state_names}")
        self.params = {}
        for k, v in (params or {}).items():
            printer.check_name(k, "parameter")
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(v):
                raise ParameterError(f"model parameter {k} must be a finite number, got {v!r}")
            self.params[k] = float(v)
        clash = set(self.params) & (set(self.state_names) | {"u", "t"})
        if clash:
            raise ParameterError(f"names used both as state/input and parameter: {sorted(clash)}")
        self.x = tuple(sp.Symbol(s, real=True) for s in self.state_names)
        self.param_symbols = tuple(sp.Symbol(k, real=True) for k in self.params)
        allowed = {str(s): s for s in self.x + self.param_symbols}
        self.f = self._field(f, allowed, "f")
        self.g = self._field(g, allowed, "g")
        self.h = printer.to_expr(h, allowed, "h")
        self.description = description

    def _field(self, vec, allowed, what):
        if isinstance(vec, Mapping):
            extra = set(vec) - set(self.state_names)
            if extra:
                raise ParameterError(f"{what} names unknown states {sorted(extra)}",
                                     hint="states: " + ", ".join(self.state_names))
            vec = [vec.get(s, 0) for s in self.state_names]
        if isinstance(vec, str) or len(vec) != self.n:
            raise ParameterError(f"{what} must have one entry per state ({self.n}), got {vec!r:.80}")
        return tuple(printer.to_expr(e, allowed, f"{what}[{s}]")
                     for e, s in zip(vec, self.state_names))

    @property
    def n(self) -> int:
        return len(self.state_names)

    # -- Lie derivatives -------------------------------------------------------------------
    def lie(self, expr: sp.Expr, field: Sequence[sp.Expr]) -> sp.Expr:
        """``L_field expr = (d expr / dx) field``."""
        return sp.expand(sum(sp.diff(expr, xi) * fi for xi, fi in zip(self.x, field)))

    @cached_property
    def lie_f(self) -> tuple[sp.Expr, ...]:
        """``(h, L_f h, ..., L_f^n h)``, shape (n + 1,)."""
        out = [sp.expand(self.h)]
        for _ in range(self.n):
            out.append(self.lie(out[-1], self.f))
        return tuple(out)

    @cached_property
    def lie_g_lie_f(self) -> tuple[sp.Expr, ...]:
        """``(L_g h, L_g L_f h, ..., L_g L_f^(n-1) h)``, shape (n,)."""
        return tuple(sp.simplify(self.lie(e, self.g)) for e in self.lie_f[:self.n])

    @cached_property
    def relative_degree(self) -> int:
        """``rho`` of eq. (12): the first ``i + 1`` with ``L_g L_f^i h`` not identically 0.

        Raises
        ------
        DesignError
            ``L_g L_f^i h = 0`` for every ``i < n``: the relative degree is not defined
            (the input does not reach the output through the first n derivatives).
        """
        for i, e in enumerate(self.lie_g_lie_f):
            if not _zero(e):
                return i + 1
        raise DesignError("relative degree undefined: L_g L_f^i h = 0 identically for every "
                          f"i = 0..{self.n - 1}, so u does not appear in y, ..., y^({self.n})",
                          hint="check g and h; the sliding design needs a relative degree "
                          "rho <= n")

    # -- the observability map -------------------------------------------------------------
    @cached_property
    def T(self) -> tuple[sp.Expr, ...]:
        """``z = T(x) = (h, L_f h, ..., L_f^(n-1) h)``, shape (n,)."""
        return self.lie_f[:self.n]

    @cached_property
    def jacobian(self) -> sp.Matrix:
        """``dT/dx``, shape (n, n)."""
        return sp.Matrix(self.T).jacobian(sp.Matrix(self.x))

    @cached_property
    def jacobian_det(self) -> sp.Expr:
        """``det dT/dx``, simplified.

        Raises
        ------
        DesignError
            If it is identically 0: the observability rank condition fails everywhere
            (``dh, dL_f h, ..., dL_f^(n-1) h`` are dependent), the model is not observable.
        """
        d = sp.simplify(self.jacobian.det(method="berkowitz"))
        if d == 0:
            raise DesignError("not observable: det dT/dx = 0 identically, so dh, dL_f h, ..., "
                              f"dL_f^{self.n - 1} h are linearly dependent (the observability "
                              "rank condition fails)", hint="measure another output, or "
                              "reduce the model to its observable part")
        return d

    def _pvals(self, values=None) -> list[float]:
        v = dict(self.params)
        for k, x in (values or {}).items():
            if k not in v:
                raise ParameterError(f"unknown model parameter {k!r}",
                                     hint="parameters: " + ", ".join(self.params))
            v[k] = float(x)
        return [v[k] for k in self.params]

    def check_diffeomorphism(self, region: Mapping[str, tuple[float, float]], *,
                             n_points: int = 500, seed: int = 0, values=None,
                             max_condition: float = 1e10) -> dict:
        """Check that ``T`` is a local diffeomorphism on a box of states.

        Parameters
        ----------
        region : mapping state -> (lo, hi)
            The box; every state must be named.
        n_points : int
            Random points (plus the box's centre and corners, up to 2^n <= 64).
        values : mapping parameter -> float, optional
            Parameter values (default: the model's).
        max_condition : float
            A point with ``cond(dT/dx)`` above it counts as singular.

        Returns
        -------
        dict
            ``det`` (the symbolic determinant, as text), ``min_abs_det``, ``max_condition``,
            ``n_points``, and ``injective_checked = False``: a nonsingular Jacobian on the box
            makes ``T`` a local diffeomorphism; injectivity on the box is not proved here
            (for the symbolic inverses of :meth:`inverse` it follows from uniqueness).

        Raises
        ------
        DesignError
            Naming the failed condition: not observable (determinant identically 0), or
            the point where ``dT/dx`` is singular or ill-conditioned.
        """
        det = self.jacobian_det
        missing = [s for s in self.state_names if s not in (region or {})]
        if missing:
            raise ParameterError(f"region must give (lo, hi) for every state; missing {missing}")
        lo = np.array([float(region[s][0]) for s in self.state_names])
        hi = np.array([float(region[s][1]) for s in self.state_names])
        if not np.all(np.isfinite(lo) & np.isfinite(hi) & (hi >= lo)):
            raise ParameterError(f"region bounds must be finite with lo <= hi, got {dict(region)}")
        rng = np.random.default_rng(seed)
        pts = [0.5 * (lo + hi)] + list(lo + (hi - lo) * rng.random((int(n_points), self.n)))
        if self.n <= 6:
            for k in range(2 ** self.n):
                pts.append(np.where([(k >> i) & 1 for i in range(self.n)], hi, lo))
        jac = sp.lambdify(self.x + self.param_symbols, self.jacobian, "numpy")
        pv = self._pvals(values)
        worst_cond, min_det = 0.0, np.inf
        for pt in pts:
            J = np.asarray(jac(*pt, *pv), dtype=float)
            s = np.linalg.svd(J, compute_uv=False)
            cond = s[0] / s[-1] if s[-1] > 0 else np.inf
            if not np.isfinite(cond) or cond > max_condition:
                raise DesignError(f"T is not a diffeomorphism on the region: dT/dx is singular "
                                  f"or ill-conditioned (cond = {cond:.3g}) at x = "
                                  f"{dict(zip(self.state_names, np.round(pt, 6).tolist()))}",
                                  hint="the observability rank condition fails there; shrink "
                                  "the region or measure another output")
            worst_cond = max(worst_cond, cond)
            min_det = min(min_det, abs(float(np.linalg.det(J))))
        return {"det": str(det), "min_abs_det": min_det, "max_condition": worst_cond,
                "n_points": len(pts), "injective_checked": False}

    @cached_property
    def inverse(self) -> tuple[sp.Expr, ...] | None:
        """``x = T^-1(z)`` as expressions in ``z_1..z_n`` (:attr:`z`), or ``None`` when no
        closed form is found (the kernels then use Newton's iteration).

        Found when ``T`` is linear in ``x`` (:func:`sympy.linsolve`, unique solution), or
        triangular: the equations ``z_i = T_i(x)`` can be taken in an order where each is
        linear in one state not yet solved for, with a coefficient free of the states (so
        the solution is unique everywhere), once the states already solved for are
        substituted. General nonlinear ``solve`` is not tried: it can run for minutes
        (a pendulum on a cart did not finish in 5 minutes).
        """
        z = self.z
        eqs = [zi - Ti for zi, Ti in zip(z, self.T)]
        try:
            linear = all(sp.Poly(e, *self.x).total_degree() <= 1 for e in eqs)
        except sp.PolynomialError:
            linear = False
        if linear:
            sol = list(sp.linsolve(eqs, self.x))
            if len(sol) != 1 or any(e.free_symbols & set(self.x) for e in sol[0]):
                return None
            return tuple(sp.simplify(e) for e in sol[0])
        solved: dict = {}
        pending = list(eqs)
        while pending:
            for k, e in enumerate(pending):
                e = e.xreplace(solved)
                left = [xi for xi in self.x if xi not in solved and e.has(xi)]
                if len(left) != 1:
                    continue
                xi = left[0]
                a, rest = sp.Poly(e, xi).all_coeffs() if _is_linear(e, xi) else (None, None)
                if a is None or a.free_symbols & set(self.x) or sp.simplify(a) == 0:
                    continue
                solved[xi] = sp.simplify(-rest / a)
                solved = {k2: v.xreplace({xi: solved[xi]}) for k2, v in solved.items()}
                del pending[k]
                break
            else:
                return None
        if set(solved) != set(self.x):
            return None
        return tuple(solved[xi] for xi in self.x)

    @cached_property
    def z(self) -> tuple[sp.Symbol, ...]:
        """The transformed coordinates' symbols ``z_1..z_n`` (private names: no clash)."""
        return tuple(sp.Symbol(f"_z{i + 1}", real=True) for i in range(self.n))

    @cached_property
    def transformed(self) -> dict:
        """Form (11): ``z' = A_c z + psi_o(z, u)`` with (13)'s ``psi_o``, as expressions.

        Returns
        -------
        dict
            ``Lfn`` (``L_f^n h`` at ``x = T^-1(z)``) and ``LgLf`` (``L_g L_f^i h``,
            ``i = 0..n-1``, at ``x = T^-1(z)``), in :attr:`z`; ``None`` entries when
            there is no symbolic inverse.
        """
        inv = self.inverse
        if inv is None:
            return {"Lfn": None, "LgLf": None}
        sub = dict(zip(self.x, inv))
        return {"Lfn": sp.simplify(self.lie_f[self.n].xreplace(sub)),
                "LgLf": tuple(sp.simplify(e.xreplace(sub)) for e in self.lie_g_lie_f)}

    def z_dynamics(self, u: sp.Symbol | None = None) -> tuple[sp.Expr, ...]:
        """The right-hand side of form (11) in :attr:`z` (``u`` a symbol, default ``u``)."""
        u = sp.Symbol("u", real=True) if u is None else u
        tr = self.transformed
        if tr["Lfn"] is None:
            raise DesignError("T has no symbolic inverse; the transformed dynamics exist only "
                              "in the compiled kernels (Newton's iteration)")
        z, b = self.z, tr["LgLf"]
        return tuple((z[i + 1] if i < self.n - 1 else tr["Lfn"]) + b[i] * u
                     for i in range(self.n))

    # -- compiled kernels ------------------------------------------------------------------
    def kernels(self, *, measured_in_inverse: bool = True, newton_start=None):
        """The compiled kernels the simulator uses (one cached module).

        Parameters
        ----------
        measured_in_inverse : bool
            Evaluate ``T^-1`` at ``(y, z_2, ..., z_n)``, i.e. with the measured output in
            place of the estimate ``z_1`` (the choice of the paper's observer (43)).
        newton_start : sequence of float, shape (n,), optional
            Newton's starting point when there is no symbolic inverse (default 0).

        Returns
        -------
        module with
            ``rhs(t, x, u, p, dx)``, ``output(t, x, p)`` and ``T_of_x(t, x, z, p, out)`` (the
            plant contract of :mod:`adaptctl.components.plant`; ``z`` unused), and
            ``psi(zh, y, p, work, out)``: ``out[0] = L_f^n h``, ``out[1 + i] = L_g L_f^i h``
            (``i = 0..n-1``) at ``x = T^-1(z)``; shape (n + 1,). ``p`` is the parameter
            block in :attr:`params` order; ``zh`` may be longer than n (only ``zh[:n]`` is
            read); ``work``, shape (3n + n^2,), is Newton's scratch (unused with a
            symbolic inverse).
        """
        n = self.n
        t, u, y = sp.Symbol("t", real=True), sp.Symbol("u", real=True), sp.Symbol("_y", real=True)
        P = ("p", self.param_symbols)
        F = [fi + gi * u for fi, gi in zip(self.f, self.g)]
        srcs = [printer.kernel_source("rhs", [("t", t), ("x", self.x), ("u", u), P], F, "dx"),
                printer.kernel_source("output", [("t", t), ("x", self.x), P], [self.h], None),
                printer.kernel_source("T_of_x", [("t", t), ("x", self.x), ("z", None), P],
                                      list(self.T), "out")]
        zsyms = list(self.z)
        inv = self.inverse
        if inv is not None:
            tr = self.transformed
            exprs = [tr["Lfn"], *tr["LgLf"]]
            if measured_in_inverse:
                exprs = [e.xreplace({self.z[0]: y}) for e in exprs]
            srcs.append(printer.kernel_source("psi", [("zh", zsyms), ("y", y), P, ("work", None)],
                                              exprs, "out"))
            mode = "symbolic"
        else:
            exprs = [self.lie_f[n], *self.lie_g_lie_f]
            srcs.append(printer.kernel_source("_psi_x", [("x", self.x), P], exprs, "out"))
            srcs.append(printer.kernel_source("_T", [("x", self.x), P], list(self.T), "out"))
            srcs.append(printer.kernel_source("_J", [("x", self.x), P],
                                              list(self.jacobian), "out"))
            start = np.zeros(n) if newton_start is None else np.asarray(newton_start, float).ravel()
            if start.shape != (n,) or not np.all(np.isfinite(start)):
                raise ParameterError(f"newton_start must be {n} finite numbers")
            srcs.append(_NEWTON.format(n=n, start=", ".join(repr(float(v)) for v in start),
                                       iters=NEWTON_ITER, tol=NEWTON_TOL,
                                       first="y" if measured_in_inverse else "zh[0]"))
            mode = "newton"
        mod = printer.compile_module(srcs, "affine_" + printer.stable_tag(*srcs))
        mod.inverse_mode = mode
        return mod


# Newton's iteration for T^-1 inside the compiled loop. Hand-written (not scipy) because it
# runs inside the numba kernel at every stage, and the generated glue is compiled without
# numba's runtime (no allocation): the iterate, the residual and the Jacobian live in the
# caller's scratch vector ``work`` (shape (3n + n^2,)), and the linear solve is Gaussian
# elimination with partial pivoting in place (n is small).
_NEWTON = '''@njit(cache=True, error_model='numpy', forceinline=True)
def psi(zh, y, p, work, out):
    n = {n}
    x = work[0:n]
    zt = work[n:2 * n]
    r = work[2 * n:3 * n]
    J = work[3 * n:3 * n + n * n]
    start = ({start},)
    for i in range(n):
        x[i] = start[i]
        zt[i] = zh[i]
    zt[0] = {first}
    for it in range({iters}):
        _T(x, p, r)
        for i in range(n):
            r[i] -= zt[i]
        _J(x, p, J)
        for c in range(n):
            piv = c
            for i in range(c + 1, n):
                if abs(J[i * n + c]) > abs(J[piv * n + c]):
                    piv = i
            if piv != c:
                for k in range(n):
                    tmp = J[c * n + k]
                    J[c * n + k] = J[piv * n + k]
                    J[piv * n + k] = tmp
                tmp = r[c]
                r[c] = r[piv]
                r[piv] = tmp
            for i in range(c + 1, n):
                f = J[i * n + c] / J[c * n + c]
                for k in range(c, n):
                    J[i * n + k] -= f * J[c * n + k]
                r[i] -= f * r[c]
        big = 0.0
        xmax = 0.0
        for i in range(n - 1, -1, -1):
            acc = r[i]
            for k in range(i + 1, n):
                acc -= J[i * n + k] * r[k]
            r[i] = acc / J[i * n + i]
            x[i] -= r[i]
            if abs(r[i]) > big:
                big = abs(r[i])
            if abs(x[i]) > xmax:
                xmax = abs(x[i])
        if big <= {tol} * (1.0 + xmax):
            break
    _psi_x(x, p, out)
'''
