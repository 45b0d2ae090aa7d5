"""Gains of the smooth sliding observer (the sliding paper's eqs. (18), (20), (23); docs/sliding.md).

- (18) ``Gamma = -A_c b - sigma b`` with ``b = [1, b_2, ..., b_n]`` the coefficients of a
  Hurwitz ``s^(n-1) + b_2 s^(n-2) + ... + b_n`` and ``sigma > 0``; then (20)
  ``det(sI - A_c - Gamma c') = (s + sigma)(s^(n-1) + b_2 s^(n-2) + ... + b_n)`` and
  ``c'(sI - A_c - Gamma c')^-1 b = 1/(s + sigma)`` (strictly positive real).
- (23) ``s^(n-1) + (theta_2/theta_1) s^(n-2) + ... + theta_n/theta_1 = (s + theta)^(n-1)``,
  i.e. ``theta_(i+1) = theta_1 C(n-1, i) theta^i``: the equivalent dynamics (22) on the
  sliding surface have all their poles at ``-theta``.

``A_c`` is the upper shift matrix, ``c = e_1``. For the flexible-joint robot the paper
prints ``b = (s + 1)^3``, ``sigma = 10``, ``Gamma = [-13, -33, -31, -10]``, ``theta = 50``,
``theta_1 = 1``, ``Theta = [1, 150, 7500, 125000]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import comb

import numpy as np

from adaptctl.design.polynomials import check_hurwitz
from adaptctl.errors import DesignError


def shift_matrix(n: int) -> np.ndarray:
    """``A_c``: ones on the superdiagonal, shape (n, n)."""
    return np.eye(n, k=1)


def default_b(n: int) -> tuple[float, ...]:
    """``[1, b_2, ..., b_n]`` of ``(s + 1)^(n-1)``, the default of (18) (binomial)."""
    return tuple(float(comb(n - 1, k)) for k in range(n))


def observer_gamma(b: Sequence[float], sigma: float) -> np.ndarray:
    """Gamma of (18), shape (n,).

    Parameters
    ----------
    b : sequence of float, shape (n,)
        ``[1, b_2, ..., b_n]``; ``s^(n-1) + b_2 s^(n-2) + ... + b_n`` must be Hurwitz.
    sigma : float
        ``> 0``.

    Raises
    ------
    DesignError
        ``b_1 != 1``, ``sigma <= 0`` or a polynomial that is not Hurwitz.
    """
    b = np.asarray(b, dtype=float)
    if b.ndim != 1 or b.size < 1 or b[0] != 1.0 or not np.all(np.isfinite(b)):
        raise DesignError(f"b must be [1, b_2, ..., b_n] with b_1 = 1, got {list(b)}",
                          hint="e.g. [1, 3, 3, 1] for (s + 1)^3")
    if not (np.isfinite(sigma) and sigma > 0):
        raise DesignError(f"sigma must be > 0, got {sigma}")
    if b.size > 1:
        check_hurwitz(b[1:], "s^(n-1) + b_2 s^(n-2) + ... + b_n")
    n = b.size
    return -shift_matrix(n) @ b - sigma * b


def theta_gains(n: int, theta: float, theta_1: float = 1.0) -> np.ndarray:
    """``Theta = [theta_1, ..., theta_n]`` from (23): ``theta_(i+1) = theta_1 C(n-1, i) theta^i``."""
    if not (np.isfinite(theta) and theta > 0 and np.isfinite(theta_1) and theta_1 > 0):
        raise DesignError(f"theta and theta_1 must be > 0, got {theta}, {theta_1}")
    return np.array([theta_1 * comb(n - 1, i) * theta**i for i in range(n)], dtype=float)


def equivalent_matrix(Theta: Sequence[float]) -> np.ndarray:
    """``D`` of (22): first column ``-[theta_2, ..., theta_n] / theta_1``, ones above the
    diagonal; shape (n-1, n-1)."""
    th = np.asarray(Theta, dtype=float)
    m = th.size - 1
    D = np.eye(m, k=1)
    D[:, 0] -= th[1:] / th[0]
    return D
