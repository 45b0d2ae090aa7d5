"""Lyapunov equations ``P A_m + A_m' P = -Q`` (Khalil, Lecture 4, slide 10).

Thin checked wrappers over :func:`scipy.linalg.solve_continuous_lyapunov`. A solution is
kept in the design cache (:mod:`adaptctl.analysis.design_cache`, keyed by ``A_m``, ``Q``
and the package's code), so that a repeated run does not import ``scipy.linalg`` (0.13 s,
a sixth of a warm ``adaptctl run``) for the same equation.
"""

from __future__ import annotations

import numpy as np

from adaptctl.errors import DesignError


def _is_pd(M: np.ndarray) -> bool:
    return bool(np.allclose(M, M.T, atol=1e-12 * max(1.0, np.abs(M).max())) and
                np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0)


def lyapunov_P(Am: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Solve ``P Am + Am' P = -Q`` for ``P``.

    Parameters
    ----------
    Am : ndarray, shape (n, n)
        Hurwitz matrix.
    Q : ndarray, shape (n, n)
        Symmetric positive definite.

    Returns
    -------
    P : ndarray, shape (n, n)
        Symmetric positive definite solution.
    """
    Am = np.asarray(Am, dtype=float)
    Q = np.asarray(Q, dtype=float)
    if np.linalg.eigvals(Am).real.max() >= 0:
        raise DesignError("Lyapunov equation: A_m is not Hurwitz",
                          hint="choose K so that A - bK has all eigenvalues in Re < 0")
    if not _is_pd(Q):
        raise DesignError("Lyapunov equation: Q must be symmetric positive definite")
    from adaptctl.analysis.design_cache import cached_design

    n = Am.shape[0]

    def solve():
        import scipy.linalg  # deferred: not needed by `adaptctl list`, `params`, a cached run

        # scipy solves A X + X A^H = Q; with A = Am' this is Am' P + P Am = -Q.
        P = scipy.linalg.solve_continuous_lyapunov(Am.T, -Q)
        P = 0.5 * (P + P.T)
        return {f"P.{i}.{j}": float(P[i, j]) for i in range(n) for j in range(n)}

    got = cached_design("lyapunov/P", {"Am": Am.tolist(), "Q": Q.tolist()}, solve,
                        progress=lambda message: None)
    return np.array([[got[f"P.{i}.{j}"] for j in range(n)] for i in range(n)])


def lyapunov_Q(Am: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``Q = -(P Am + Am' P)`` for a given ``P``; raises if ``Q`` is not positive definite."""
    Am = np.asarray(Am, dtype=float)
    P = np.asarray(P, dtype=float)
    Q = -(P @ Am + Am.T @ P)
    if not _is_pd(Q):
        raise DesignError("P does not make -(P Am + Am' P) positive definite")
    return Q
