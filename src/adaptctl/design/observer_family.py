"""Design quantities of the high-gain observer family (``docs/observers.md``).

Every gain and level the observers beyond the lecture's use is computed here from the
standard observer's polynomial ``s^n + alpha_1 s^(n-1) + ... + alpha_n`` (slide 21) and
the design's set ``E1 = {e'Pe <= c4}`` (slides 15-16), never typed in:

- :func:`extended_alpha`: the extended observer's degree-``n+1`` polynomial, the standard
  one times ``(s + r)``, ``r`` the mean modulus of its roots (its error poles are those of
  the standard observer plus one, all over ``eps``);
- :func:`estimate_levels`: ``M_i = max over E1 of |e_i| = sqrt(c4 (P^-1)_ii)``, the bound
  on the true ``e_i`` that the saturated, peaking-free and cascade observers saturate at
  (the lecture's own number for Example 1: 1.819, 2.372);
- :func:`low_power_gains`: the ``2(n-1)`` gains of the low-power observer placed so that
  its error matrix at ``ell = 1`` has the standard observer's ``n`` poles plus its first
  ``n - 2`` again (the error poles are then ``ell`` times those, as for the standard
  observer over ``eps``);
- :func:`low_power_error_matrix`: the linear error dynamics of the chain ``e_i' =
  e_(i+1)``, ``e_n' = 0`` of the low-power observer (and, without the coupling, of the
  cascade one), written from the equations of ``docs/observers.md``: what the gains are
  placed on, and the observers' fastest rate;
- :func:`switch_time`: when the switched-gain observer lowers its gain: ``ln(1e6) eps /
  min|roots(alpha)|``, the time its slowest error mode needs to shrink by 1e6.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import least_squares

from adaptctl.design.polynomials import check_hurwitz, roots
from adaptctl.errors import DesignError


def extended_alpha(alpha: Sequence[float]) -> tuple[float, ...]:
    """``alpha_1 .. alpha_(n+1)`` of ``(s^n + alpha_1 s^(n-1) + ... + alpha_n)(s + r)``."""
    a = check_hurwitz(alpha, "observer polynomial")
    r = float(np.mean(np.abs(roots(a))))
    coeffs = np.polymul(np.concatenate([[1.0], a]), [1.0, r])
    return tuple(float(c) for c in coeffs[1:])


def estimate_levels(P, c4: float) -> tuple[float, ...]:
    """``M_i = max over {e'Pe <= c4} of |e_i| = sqrt(c4 (P^-1)_ii)``, shape (n,)."""
    P = np.asarray(P, dtype=float)
    if not (c4 > 0 and np.all(np.isfinite(P))):
        raise DesignError(f"the set E1 = {{e'Pe <= c4}} needs c4 > 0 and a finite P, got c4 = "
                          f"{c4}")
    return tuple(float(math.sqrt(c4 * d)) for d in np.diag(np.linalg.inv(P)))


def low_power_error_matrix(k1: Sequence[float], k2: Sequence[float], ell: float = 1.0,
                           coupling: bool = True) -> np.ndarray:
    """The error dynamics of the low-power observer (``coupling``) or of the cascade
    observer (no coupling) on the chain ``x_i' = x_(i+1)``, ``x_n' = 0``.

    Errors ``(xi_i1 - x_i, xi_i2 - x_(i+1))``, block ``i = 1 .. n-1``; shape (2n-2, 2n-2).
    """
    m = len(k1)
    M = np.zeros((2 * m, 2 * m))
    for i in range(m):
        a, b = 2 * i, 2 * i + 1
        M[a, b] += 1.0
        M[a, a] -= ell * k1[i]
        M[b, a] -= ell**2 * k2[i]
        if i > 0:  # the block's input w_i = xi_(i-1),2, an estimate of x_i
            M[a, 2 * i - 1] += ell * k1[i]
            M[b, 2 * i - 1] += ell**2 * k2[i]
        if coupling and i < m - 1:  # N xi_(i+1): the next block's estimate of x_(i+2)
            M[b, 2 * i + 3] += 1.0
    return M


def low_power_gains(alpha: Sequence[float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(k1, k2)``, ``n - 1`` each: the low-power observer's error poles at ``ell = 1`` are
    the roots of ``alpha`` and the first ``n - 2`` of them again.

    Solved for the characteristic polynomial's coefficients (``scipy.optimize.least_squares``
    in the logarithms of the gains, so that they stay positive), from a start with rates
    halving along the chain (which is Hurwitz for n <= 6). For ``n = 2`` it is the standard
    observer: ``k1 = alpha_1``, ``k2 = alpha_2``.
    """
    a = check_hurwitz(alpha, "observer polynomial")
    n = len(a)
    if n < 2:
        raise DesignError("the low-power observer needs n >= 2 (for n = 1 use the standard one)")
    if n == 2:
        return (float(a[0]),), (float(a[1]),)
    r = roots(a)
    target = np.concatenate([r, r[: n - 2]])
    want = np.real(np.poly(target))
    scale = float(np.mean(np.abs(r)))
    rates = [scale * 0.5**i for i in range(n - 1)]
    z0 = np.log(np.array([2 * x for x in rates] + [x * x for x in rates]))

    def residual(z):
        k = np.exp(z)
        return (np.poly(low_power_error_matrix(k[: n - 1], k[n - 1:])) - want)[1:]

    sol = least_squares(residual, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=20000)
    k = np.exp(sol.x)
    rel = np.abs(sol.fun).max() / max(1.0, np.abs(want).max())
    ev = np.linalg.eigvals(low_power_error_matrix(k[: n - 1], k[n - 1:]))
    if rel > 1e-9 or ev.real.max() >= 0:
        raise DesignError(f"no low-power gains place the error poles for alpha = {tuple(a)} "
                          f"(residual {rel:.2g})", hint="choose another observer polynomial")
    return tuple(float(v) for v in k[: n - 1]), tuple(float(v) for v in k[n - 1:])


def switch_time(alpha: Sequence[float], eps: float) -> float:
    """``ln(1e6) eps / min|roots(alpha)|`` (s)."""
    a = check_hurwitz(alpha, "observer polynomial")
    return float(math.log(1e6) * eps / np.min(np.abs(roots(a))))


__all__ = ["estimate_levels", "extended_alpha", "low_power_error_matrix",
           "low_power_gains", "switch_time"]
