"""Maxima of ``|f(e, w)|`` over an ellipsoid times a box: the saturation levels.

The output-feedback design saturates the control and the adaptive law at levels

    S >= max |psi|,    S_i >= max |phi_i|,

where the maxima are taken over ``e in E1 = {e : e'Pe <= c}`` and over boxes for the other
variables ``w``: the integrator states ``z in Z``, the reference vector
``Y_R = (y_r, ..., y_r^(n))`` and the estimates ``theta_hat in Omega_delta``.
:func:`maximize_abs` computes such a maximum for a vectorised ``fun(E, W)``:

1. sample densely: half the points (at least) on the boundary ``e'Pe = c``, the rest
   uniform in the ellipsoid, paired with box vertices or uniform box points;
2. refine the best distinct samples of each output column locally with SLSQP, under the
   constraint ``c - e'Pe >= 0`` and the bounds on ``w``;
3. report the best feasible value (never below the sampled one) and how many refinement
   starts agree with it, as a cross-check.

:func:`ellipsoid_extent` gives the exact maximum of a linear form over the ellipsoid.

Why hand-written: scipy has no maximiser over an ellipsoid times a box that reports a
cross-check. Its global optimisers take the ellipsoid only as a generic nonlinear
constraint. ``python3 benchmarks/bench_saturation_design.py`` measures both in the same
run:

- Example 1 (2 + 4 dimensions): ``differential_evolution`` and ``shgo`` find the same
  maxima, 10-30 times slower.
- Example 2 (3 + 6 dimensions): ``differential_evolution`` stops 3 % below the maximum
  (47.19 instead of 48.68), so its result is not a valid saturation level, and ``shgo``
  does not finish in 60 s.

References
----------
[K] H. K. Khalil, Lecture 4 (adaptive output feedback), slides 14-16: ``S >= max|psi|``,
    ``S_i >= max|phi_i|`` over ``E1 x Z x Y_R x Omega_delta``.
``docs/equations.md`` (the lecture's equations as this library reconstructs them),
sections A.6 (saturation levels), A.10 (Example 1: 12.06, 16.47, 52.54 on ``E1(4.8)``;
9.84, 9.58, 30.35 on ``E1(2.4)``) and A.11 (Example 2).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

# scipy.linalg and scipy.optimize are imported where they are used: this module is
# imported with the scenarios, and scipy.optimize alone costs ~0.3 s of start-up.

from adaptctl.errors import DesignError

__all__ = ["MaxResult", "ellipsoid_extent", "maximize_abs", "sample_set"]


@dataclass(frozen=True, eq=False)
class MaxResult:
    """A cross-checked maximum of ``|f|`` over ``{e'Pe <= c} x box``.

    Attributes
    ----------
    value : float
        The best maximum of ``|f|`` found (after refinement); never below ``sampled``.
    e : ndarray, shape (n,)
        The argmax in the ellipsoid.
    w : ndarray, shape (k,)
        The argmax in the box.
    sampled : float
        The maximum over the samples alone (before refinement).
    n_samples : int
        Number of sample points.
    n_starts : int
        Number of local refinements run.
    n_agree : int
        Refinements that ended feasible and within ``rtol`` of ``value``.
    method : str
        One sentence saying how the number was obtained (for design reports).
    """

    value: float
    e: np.ndarray
    w: np.ndarray
    sampled: float
    n_samples: int
    n_starts: int
    n_agree: int
    method: str

    def as_dict(self) -> dict:
        """JSON-friendly copy: floats, ints, lists and the method string."""
        return {
            "value": float(self.value),
            "e": [float(v) for v in self.e],
            "w": [float(v) for v in self.w],
            "sampled": float(self.sampled),
            "n_samples": int(self.n_samples),
            "n_starts": int(self.n_starts),
            "n_agree": int(self.n_agree),
            "method": self.method,
        }


# --------------------------------------------------------------------------- validation

def _check_P(P) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(P, L)`` with ``P = L L'``; raise DesignError unless P is SPD."""
    P = np.asarray(P, dtype=float)
    if P.ndim != 2 or P.shape[0] != P.shape[1] or P.shape[0] == 0:
        raise DesignError(f"P must be a square n x n matrix, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise DesignError("P has non-finite entries")
    scale = max(float(np.max(np.abs(P))), np.finfo(float).tiny)
    if np.max(np.abs(P - P.T)) > 1e-10 * scale:
        raise DesignError("P must be symmetric; max |P - P'| = "
                          f"{np.max(np.abs(P - P.T)):.3g}",
                          hint="pass (P + P')/2 or the solution of the Lyapunov equation")
    P = 0.5 * (P + P.T)
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise DesignError(
            "P must be symmetric positive definite: its Cholesky factorisation failed "
            f"(smallest eigenvalue {np.linalg.eigvalsh(P).min():.3g})",
            hint="the ellipsoid e'Pe <= c is bounded only for P > 0; check the Lyapunov "
                 "solution (A_m must be Hurwitz, Q > 0)",
        ) from None
    return P, L


def _check_c(c) -> float:
    c = float(c)
    if not np.isfinite(c) or c <= 0.0:
        raise DesignError(f"the level c of the ellipsoid e'Pe <= c must be finite and > 0, "
                          f"got {c}")
    return c


def _check_box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(lo, dtype=float).reshape(-1)
    hi = np.asarray(hi, dtype=float).reshape(-1)
    if lo.shape != hi.shape:
        raise DesignError(f"box bounds lo and hi must have the same length, "
                          f"got {lo.size} and {hi.size}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise DesignError("box bounds lo and hi must be finite")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise DesignError(f"box bounds need lo <= hi, but w[{i}] has lo = {lo[i]:g} > "
                          f"hi = {hi[i]:g}", hint="swap the bounds or fix the set")
    return lo, hi


def _evaluate(fun, E, W, q=None) -> np.ndarray:
    """``fun(E, W)`` as a float array of shape (N, q); raise DesignError on a bad shape."""
    N = E.shape[0]
    out = np.asarray(fun(E, W), dtype=float)
    if out.ndim == 1 and out.shape[0] == N:
        out = out[:, None]
    if out.ndim != 2 or out.shape[0] != N or out.shape[1] == 0 or (q is not None
                                                                   and out.shape[1] != q):
        want = f"({N}, {q})" if q is not None else f"({N}, q) or ({N},)"
        raise DesignError(f"fun(E, W) must return an array of shape {want} for E of shape "
                          f"{E.shape} and W of shape {W.shape}; got shape {out.shape}",
                          hint="fun must be vectorised over the rows of E and W")
    return out


def _point(e, w) -> str:
    fmt = lambda v: "[" + ", ".join(f"{x:.6g}" for x in v) + "]"  # noqa: E731
    return f"e = {fmt(e)}, w = {fmt(w)}"


# --------------------------------------------------------------------------- sampling

def _sample(rng, L, c, lo, hi, N) -> tuple[np.ndarray, np.ndarray, int]:
    """Samples of the ellipsoid (boundary first) and of the box.

    Returns ``E`` shape (N, n), ``W`` shape (N, k) and the number of boundary samples.
    """
    import scipy.linalg

    n, k = L.shape[0], lo.size
    n_bd = (N + 1) // 2
    U = rng.standard_normal((N, n))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    U[n_bd:] *= rng.random((N - n_bd, 1)) ** (1.0 / n)
    if N - n_bd > 0:
        U[N - 1] = 0.0  # the centre is always an interior sample
    # e = sqrt(c) L^{-T} u, so that e'Pe = c |u|^2
    E = np.sqrt(c) * scipy.linalg.solve_triangular(L.T, U.T, lower=False).T
    # half vertices, half uniform, in random pairing with the ellipsoid samples
    T = rng.random((N, k))
    vert = rng.random(N) < 0.5
    T[vert] = np.round(T[vert])
    W = lo + T * (hi - lo)
    return E, W, n_bd


def sample_set(P, c: float, lo, hi, N: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Samples of ``{e'Pe <= c} x box``: half on the ellipsoid's boundary, half inside.

    Returns ``E`` shape (N, n) and ``W`` shape (N, k); the same scheme as
    :func:`maximize_abs`, for checks that need the points (e.g. the sign of a Jacobian).
    """
    P, L = _check_P(P)
    lo, hi = _check_box(lo, hi)
    E, W, _ = _sample(np.random.default_rng(seed), L, _check_c(c), lo, hi, int(N))
    return E, W


def _top_distinct(A, X, m) -> np.ndarray:
    """Indices of the ``m`` largest entries of ``A`` shape (N,) at distinct points ``X``."""
    order = np.argsort(-A, kind="stable")
    chosen: list[int] = []
    scale = np.maximum(np.max(np.abs(X), axis=0), 1.0)
    for i in order:
        if len(chosen) == m:
            break
        xi = X[i] / scale
        if all(np.max(np.abs(xi - X[j] / scale)) > 1e-10 for j in chosen):
            chosen.append(int(i))
    return np.array(chosen, dtype=int)


# --------------------------------------------------------------------------- refinement

_FTOL = 1e-12  # SLSQP stopping tolerance on the objective, normalised to ~1 at the start


class _Abort(Exception):
    """A refinement left the domain where fun is finite."""


def _refine(fun, col, q, P, c, lo, hi, e_half, x0, sign, tol_e, tol_w):
    """One SLSQP run maximising ``sign * f_col`` from ``x0 = (e, w)``.

    Returns the feasible point ``(e, w, |f|)`` or ``None``.
    """
    import scipy.optimize

    n = P.shape[0]
    free = np.flatnonzero(hi > lo)      # fixed coordinates (lo == hi) are not optimised
    w_fix = lo.copy()

    def split(y):
        w = w_fix.copy()
        w[free] = y[n:]
        return y[:n], w

    def f_rows(Y):
        E = Y[:, :n]
        W = np.tile(w_fix, (Y.shape[0], 1))
        W[:, free] = Y[:, n:]
        out = _evaluate(fun, E, W, q)[:, col]
        if not np.all(np.isfinite(out)):
            raise _Abort
        return out

    def obj(y):
        return -sign * f_rows(y[None, :])[0] / fscale

    def jac(y):  # central differences, all in one vectorised call
        d = y.size
        h = np.finfo(float).eps ** (1.0 / 3.0) * np.maximum(1.0, np.abs(y))
        Y = np.repeat(y[None, :], 2 * d, axis=0)
        Y[:d] += np.diag(h)
        Y[d:] -= np.diag(h)
        F = f_rows(Y)
        return -sign * (F[:d] - F[d:]) / (2.0 * h * fscale)

    def con(y):
        e = y[:n]
        return np.array([c - e @ P @ e])

    def con_jac(y):
        g = np.zeros((1, y.size))
        g[0, :n] = -2.0 * (P @ y[:n])
        return g

    y0 = np.concatenate([x0[:n], x0[n:][free]])
    try:
        fscale = max(abs(f_rows(y0[None, :])[0]), 1e-300)  # objective ~ 1: ftol is relative
    except _Abort:
        return None
    bounds = [(-b, b) for b in e_half] + [(lo[i], hi[i]) for i in free]
    try:
        res = scipy.optimize.minimize(
            obj, y0, jac=jac, method="SLSQP", bounds=bounds,
            constraints=[{"type": "ineq", "fun": con, "jac": con_jac}],
            options={"maxiter": 300, "ftol": _FTOL},
        )
    except _Abort:
        return None
    e, w = split(np.asarray(res.x, dtype=float))
    v = float(e @ P @ e)
    if not (np.all(np.isfinite(res.x)) and v <= c * (1.0 + tol_e)
            and np.all(w >= lo - tol_w) and np.all(w <= hi + tol_w)):
        return None
    # move the point onto the set exactly (a change of at most ~tol) and re-evaluate there
    if v > c:
        e = e * np.sqrt(c / v)
    w = np.clip(w, lo, hi)
    val = _evaluate(fun, e[None, :], w[None, :], q)[0, col]
    if not np.isfinite(val):
        return None
    return e, w, abs(float(val))


# --------------------------------------------------------------------------- public API

def maximize_abs(
    fun: Callable[[np.ndarray, np.ndarray], np.ndarray],
    P,
    c: float,
    lo: Sequence[float],
    hi: Sequence[float],
    *,
    n_samples: int = 200_000,
    n_starts: int = 16,
    seed: int = 0,
    rtol: float = 1e-6,
    batch: int = 50_000,
) -> tuple[MaxResult, ...]:
    """Maximise ``|fun(e, w)|`` over ``{e : e'Pe <= c} x [lo, hi]``, column by column.

    Parameters
    ----------
    fun : callable ``fun(E, W) -> F``
        Vectorised: ``E`` shape (N, n), ``W`` shape (N, k), ``F`` shape (N, q) or (N,)
        (then ``q = 1``). Must be finite on the set.
    P : array_like, shape (n, n)
        Symmetric positive definite.
    c : float
        Level of the ellipsoid, ``c > 0``.
    lo, hi : sequence of float, shape (k,)
        Box bounds, ``lo <= hi`` (``lo == hi`` fixes a coordinate); ``k = 0`` allowed.
    n_samples : int
        Sample points; at least half lie on the boundary ``e'Pe = c``.
    n_starts : int
        SLSQP refinements per column, from the best distinct samples of that column.
    seed : int
        Seed of ``np.random.default_rng``; the same seed gives the same result.
    rtol : float
        Relative tolerance for counting a refinement as agreeing with the best value.
    batch : int
        Rows per call of ``fun`` during sampling (bounds memory).

    Returns
    -------
    tuple of MaxResult, shape (q,)
        One result per output column; all columns share the samples.

    Raises
    ------
    DesignError
        If P is not SPD, ``c <= 0``, ``lo > hi``, shapes disagree, or ``fun`` returns a
        wrong shape or a non-finite value on a sample (the point is named).
    """
    import scipy.linalg

    P, L = _check_P(P)
    c = _check_c(c)
    lo, hi = _check_box(lo, hi)
    n_samples, n_starts, batch = int(n_samples), int(n_starts), int(batch)
    if n_samples < 1 or n_starts < 0 or batch < 1:
        raise DesignError(f"need n_samples >= 1, n_starts >= 0 and batch >= 1, got "
                          f"{n_samples}, {n_starts}, {batch}")
    if not (np.isfinite(rtol) and rtol > 0):
        raise DesignError(f"rtol must be > 0, got {rtol}")
    n, k = P.shape[0], lo.size

    rng = np.random.default_rng(seed)
    E, W, n_bd = _sample(rng, L, c, lo, hi, n_samples)

    # evaluate in batches; keep |F| (N, q) -- small next to fun's own temporaries
    A = None
    q = None
    for s in range(0, n_samples, batch):
        F = _evaluate(fun, E[s:s + batch], W[s:s + batch], q)
        q = F.shape[1]
        bad = ~np.isfinite(F)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise DesignError(
                f"fun returned a non-finite value ({F[i, j]}) in column {j} at the sample "
                f"{_point(E[s + i], W[s + i])}",
                hint="a denominator may vanish on the set (e.g. an estimate of the "
                     "high-frequency gain); shrink the box so that it stays away from zero",
            )
        if A is None:
            A = np.empty((n_samples, q))
            S = np.empty((n_samples, q))
        A[s:s + batch] = np.abs(F)
        S[s:s + batch] = np.sign(F)

    X = np.hstack([E, W])
    e_half = np.sqrt(c * np.diag(scipy.linalg.cho_solve((L, True), np.eye(n))))
    results = []
    for j in range(q):
        i_best = int(np.argmax(A[:, j]))
        sampled = float(A[i_best, j])
        best = (E[i_best].copy(), W[i_best].copy(), sampled)
        refined = []
        starts = _top_distinct(A[:, j], X, n_starts) if n_starts else np.array([], int)
        for i in starts:
            sign = S[i, j] if S[i, j] != 0 else 1.0
            r = _refine(fun, j, q, P, c, lo, hi, e_half, X[i], sign, 1e-9, 1e-12)
            if r is not None:
                refined.append(r[2])
                if r[2] > best[2]:
                    best = r
        value = float(best[2])
        n_agree = sum(abs(v - value) <= rtol * abs(value) for v in refined)
        box = "box vertices and interior" if k else "no box variables"
        method = (f"max over {n_samples} samples ({n_bd} on the boundary of e'Pe <= {c:g}, "
                  f"{box}), refined by SLSQP from {len(starts)} starts; {n_agree} agree "
                  f"to {rtol:g}")
        e_arg, w_arg = best[0].copy(), best[1].copy()
        e_arg.flags.writeable = False
        w_arg.flags.writeable = False
        results.append(MaxResult(value, e_arg, w_arg, sampled, n_samples, len(starts),
                                 int(n_agree), method))
    return tuple(results)


def ellipsoid_extent(P, c: float, w) -> float:
    """Exact ``max over e'Pe <= c of |w'e| = sqrt(c w'P^{-1} w)``.

    Parameters
    ----------
    P : array_like, shape (n, n)
        Symmetric positive definite.
    c : float
        Level, ``c > 0``.
    w : array_like, shape (n,)
        The linear form.

    Returns
    -------
    float
        The maximum, attained at ``e = +-sqrt(c / w'P^{-1}w) P^{-1} w``.
    """
    import scipy.linalg

    P, L = _check_P(P)
    c = _check_c(c)
    w = np.asarray(w, dtype=float).reshape(-1)
    if w.size != P.shape[0]:
        raise DesignError(f"w must have length {P.shape[0]} (the size of P), got {w.size}")
    return float(np.sqrt(c * w @ scipy.linalg.cho_solve((L, True), w)))
