"""Lyapunov equations ``P A_m + A_m' P = -Q`` (Khalil, Lecture 4, slide 10).

Thin checked wrappers over :func:`scipy.linalg.solve_continuous_lyapunov`.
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
    import scipy.linalg  # deferred: not needed by `adaptctl list` or `params`

    # scipy solves A X + X A^H = Q; with A = Am' this is Am' P + P Am = -Q.
    P = scipy.linalg.solve_continuous_lyapunov(Am.T, -Q)
    return 0.5 * (P + P.T)


def lyapunov_Q(Am: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``Q = -(P Am + Am' P)`` for a given ``P``; raises if ``Q`` is not positive definite."""
    Am = np.asarray(Am, dtype=float)
    P = np.asarray(P, dtype=float)
    Q = -(P @ Am + Am.T @ P)
    if not _is_pd(Q):
        raise DesignError("P does not make -(P Am + Am' P) positive definite")
    return Q
