"""Polynomials, integrator chains, state-feedback and high-gain-observer gains.

References
----------
[K] H. K. Khalil, *High-Gain Observers in Nonlinear Feedback Control*, Lecture 4,
    slide 9 (``A_m = A - bK`` Hurwitz) and slide 21 (observer gains ``alpha_i / eps^i``,
    ``s^n + alpha_1 s^{n-1} + ... + alpha_n`` Hurwitz).

A monic polynomial ``s^n + a_1 s^{n-1} + ... + a_n`` is passed as its coefficient list
``[a_1, ..., a_n]`` (leading 1 omitted), the convention of the lecture's ``alpha``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adaptctl.errors import DesignError


def _coeffs(coeffs: Sequence[float], what: str) -> np.ndarray:
    c = np.asarray(coeffs, dtype=float)
    if c.ndim != 1 or c.size == 0:
        raise DesignError(
            f"{what}: expected a non-empty list [a_1, ..., a_n] of a monic polynomial's "
            f"coefficients, got {coeffs!r}",
            hint="for s^2 + s + 1 pass [1, 1]",
        )
    if not np.all(np.isfinite(c)):
        raise DesignError(f"{what}: coefficients must be finite, got {list(c)}")
    return c


def roots(coeffs: Sequence[float]) -> np.ndarray:
    """Roots of ``s^n + a_1 s^{n-1} + ... + a_n``.

    Parameters
    ----------
    coeffs : array_like, shape (n,)
        ``[a_1, ..., a_n]``.

    Returns
    -------
    ndarray of complex, shape (n,)
    """
    c = _coeffs(coeffs, "polynomial")
    return np.roots(np.concatenate(([1.0], c)))


def is_hurwitz(coeffs: Sequence[float]) -> bool:
    """True when every root of ``s^n + a_1 s^{n-1} + ... + a_n`` has negative real part.

    Uses the eigenvalues of the companion matrix (``numpy.roots``); a root on the
    imaginary axis (to 1e-12 relative) counts as not Hurwitz.
    """
    r = roots(coeffs)
    scale = max(1.0, float(np.max(np.abs(r))))
    return bool(np.all(r.real < -1e-12 * scale))


def check_hurwitz(coeffs: Sequence[float], what: str) -> np.ndarray:
    """Return the coefficients as an array, or raise :class:`DesignError` naming the bad roots."""
    c = _coeffs(coeffs, what)
    if not is_hurwitz(c):
        r = roots(c)
        bad = ", ".join(f"{z:.4g}" for z in r if z.real >= 0) or ", ".join(f"{z:.4g}" for z in r)
        poly = format_polynomial(c)
        raise DesignError(
            f"{what}: the polynomial {poly} is not Hurwitz (roots with Re >= 0: {bad})",
            hint="choose coefficients whose roots all have negative real parts, e.g. "
            "those of (s+1)^n",
        )
    return c


def format_polynomial(coeffs: Sequence[float]) -> str:
    """``[1, 2]`` -> ``"s^2 + s + 2"``."""
    c = np.asarray(coeffs, dtype=float)
    n = c.size
    out = f"s^{n}" if n > 1 else "s"
    for i, a in enumerate(c):
        k = n - i - 1
        mono = "" if k == 0 else ("s" if k == 1 else f"s^{k}")
        mag = abs(a)
        coef = f"{mag:g}" if (mag != 1 or k == 0) else ""
        out += (" - " if a < 0 else " + ") + (f"{coef} {mono}".strip() if coef and mono else coef + mono)
    return out


def chain_matrices(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The integrator chain ``(A, b, c)`` of length ``n`` (slide 9).

    Returns
    -------
    A : ndarray, shape (n, n)
        Upper shift matrix.
    b : ndarray, shape (n,)
        ``e_n``.
    c : ndarray, shape (n,)
        ``e_1``.
    """
    if n < 1:
        raise DesignError(f"chain length must be >= 1, got {n}")
    A = np.eye(n, k=1)
    b = np.zeros(n)
    b[-1] = 1.0
    c = np.zeros(n)
    c[0] = 1.0
    return A, b, c


def tracking_matrix(K: Sequence[float]) -> np.ndarray:
    """``A_m = A - bK`` of the tracking-error dynamics (slide 9), shape (n, n)."""
    K = np.asarray(K, dtype=float).ravel()
    A, b, _ = chain_matrices(K.size)
    return A - np.outer(b, K)


def gain_for_polynomial(coeffs: Sequence[float]) -> np.ndarray:
    """State-feedback gain ``K`` that gives ``A - bK`` the polynomial ``s^n + a_1 s^{n-1} + ... + a_n``.

    For the integrator chain, ``A - bK`` is a companion matrix whose last row is ``-K``,
    so ``K = [a_n, ..., a_1]`` exactly (Ackermann's formula reduces to this). This is
    computed in closed form rather than with ``scipy.signal.place_poles`` because that
    routine refuses repeated poles for a single input (e.g. ``(s+1)^3``); the tests
    cross-check both on distinct poles.

    Parameters
    ----------
    coeffs : array_like, shape (n,)
        Hurwitz coefficients ``[a_1, ..., a_n]``.

    Returns
    -------
    K : ndarray, shape (n,)
    """
    c = check_hurwitz(coeffs, "state-feedback polynomial")
    return c[::-1].copy()


def observer_gains(coeffs: Sequence[float]) -> np.ndarray:
    """High-gain-observer gains ``alpha`` from ``s^n + alpha_1 s^{n-1} + ... + alpha_n`` (slide 21)."""
    return check_hurwitz(coeffs, "observer polynomial").copy()


def observer_error_matrix(alpha: Sequence[float], eps: float) -> np.ndarray:
    """Matrix of the estimation-error dynamics ``x~' = (A - H c') x~``, ``H_i = alpha_i / eps^i``.

    Returns
    -------
    ndarray, shape (n, n)
    """
    a = np.asarray(alpha, dtype=float)
    n = a.size
    A, _, c = chain_matrices(n)
    H = a / eps ** np.arange(1, n + 1)
    return A - np.outer(H, c)


def observer_poles(alpha: Sequence[float], eps: float) -> np.ndarray:
    """Poles of the high-gain observer's error dynamics: ``roots(alpha) / eps``.

    Computed as eigenvalues of :func:`observer_error_matrix` (``numpy.linalg.eigvals``,
    LAPACK's geev as scipy's: importing ``scipy.linalg`` for it cost 0.13 s of every
    ``adaptctl run``, whose summary lists the poles), so the identity with
    ``roots(alpha)/eps`` is a property the tests check.
    """
    return np.linalg.eigvals(observer_error_matrix(alpha, eps))


def fastest_pole(alpha: Sequence[float], eps: float) -> float:
    """Largest pole magnitude of the observer, ``max|roots(alpha)| / eps``, in rad/s."""
    return float(np.max(np.abs(roots(alpha)))) / eps
