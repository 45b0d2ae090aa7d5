"""Offline least-squares fit: the universal-approximation check (Khalil, Lecture 4, slide 48:
the error can be made arbitrarily small on a compact set).

    theta* = argmin_theta sum_k (f(x_k) - theta' phi(x_k))^2

over a low-discrepancy (scrambled Halton) training set on the box, solved by
:func:`scipy.linalg.lstsq` (SVD, the minimum-norm solution for the redundant frames). The
error is measured on an *independent* uniform random test set: ``max_error`` is an estimate
of ``sup_D |f - f_hat|``, the lambda of slides 55-58, and ``rms_error`` its mean-square
counterpart.

Two options for fits that feed a design (:mod:`adaptctl.design.approximation`):

- ``ridge``: Tikhonov regularisation, ``min |Phi theta - y|^2 + alpha |theta|^2`` with
  ``alpha = ridge * mean(diag(Phi'Phi))`` (scale-free), solved as the least-squares problem
  of the augmented system ``[Phi; sqrt(alpha) I] theta = [y; 0]`` (never through the normal
  equations, which square the condition number). Redundant or ill-conditioned frames (RBF,
  fuzzy, wavelets) otherwise give weights of 1e5-1e8 that cancel; their size enters the
  parameter set Theta and the adaptation gain of a design.
- ``boundary_grid``: the sup of the error of a least-squares fit sits on the boundary of the
  box, where random points are sparse; ``boundary_grid = m > 0`` adds the uniform grid of
  ``m^d`` points (corners and faces included) to both the training and the test set
  (``d <= 3`` only; ignored above, where ``m^d`` grows too fast).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.stats import qmc

from adaptctl.approx._base import Approximator, positive_int
from adaptctl.errors import ParameterError

#: the least-squares matrix may take at most this many bytes (M x N doubles)
MAX_FIT_BYTES = 2 * 1024 ** 3


@dataclass(frozen=True)
class FitResult:
    """A least-squares fit.

    Attributes
    ----------
    theta : numpy.ndarray, shape (N,)
    max_error, rms_error : float
        On the test set.
    n_train, n_test : int
        Points actually used, the boundary grid included.
    rank : int
        Numerical rank of the training matrix ``Phi`` (< N for redundant frames), without
        the regularisation rows.
    alpha : float
        The Tikhonov weight used (0 without ridge).
    """

    theta: np.ndarray
    max_error: float
    rms_error: float
    n_train: int
    n_test: int
    rank: int
    alpha: float = 0.0


def _values(f, X: np.ndarray) -> np.ndarray:
    try:
        y = np.asarray(f(X), dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"the function to fit failed on points of shape {X.shape}: {exc}",
                             hint="f must take an array of shape (M, d) and return shape (M,)"
                             ) from None
    if y.shape != (len(X),) or not np.all(np.isfinite(y)):
        raise ParameterError(f"the function to fit must return {len(X)} finite values for "
                             f"points of shape {X.shape}, got shape {y.shape}",
                             hint="f must take an array of shape (M, d) and return shape (M,)")
    return y


def sample_domain(approx: Approximator, n: int, *, seed: int, halton: bool) -> np.ndarray:
    """n points on the box, shape (n, d): scrambled Halton or uniform random."""
    d = approx.dim
    u = (qmc.Halton(d, seed=seed).random(n) if halton
         else np.random.default_rng(seed).uniform(size=(n, d)))
    lo, hi = approx.domain.lo_array, approx.domain.hi_array
    return lo + u * (hi - lo)


def boundary_points(domain, m: int) -> np.ndarray:
    """The uniform grid of ``m^d`` points on the box, corners and faces included.

    Parameters
    ----------
    domain : Domain
    m : int, >= 2
        Points per input.

    Returns
    -------
    numpy.ndarray, shape (m^d, d)
    """
    m = positive_int(m, "boundary_grid", minimum=2)
    axes = [np.linspace(lo, hi, m) for lo, hi in zip(domain.lo, domain.hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, domain.dim)


def fit_points(approx: Approximator, n: int, *, seed: int, halton: bool,
               boundary_grid: int = 0) -> np.ndarray:
    """The training (``halton``) or test set of :func:`fit`: n sampled points, plus the
    boundary grid when ``boundary_grid > 0`` and ``d <= 3``; shape (M, d)."""
    X = sample_domain(approx, n, seed=seed, halton=halton)
    if boundary_grid and approx.dim <= 3:
        X = np.vstack([X, boundary_points(approx.domain, boundary_grid)])
    return X


def fit(approx: Approximator, f, *, n_train: int | None = None, n_test: int = 2000,
        seed: int = 0, ridge: float = 0.0, boundary_grid: int = 0) -> FitResult:
    """Fit ``theta`` to ``f`` by least squares on the domain of ``approx``.

    Parameters
    ----------
    approx : Approximator
    f : callable
        ``f(X) -> y`` with ``X`` shape (M, d), ``y`` shape (M,).
    n_train : int, optional
        Training points; default ``max(4 N, 200)``.
    n_test : int
        Independent test points (uniform random).
    seed : int
        Seeds both sets (the test set with ``seed + 1``).
    ridge : float, >= 0
        Tikhonov weight relative to ``mean(diag(Phi'Phi))``; 0 (default) is plain least
        squares (the minimum-norm solution).
    boundary_grid : int
        0 (default) or ``m >= 2``: add the ``m^d`` grid (corners and faces included) to
        both sets when ``d <= 3``.

    Returns
    -------
    FitResult
    """
    N = approx.size
    n_train = positive_int(max(4 * N, 200) if n_train is None else n_train, "n_train")
    n_test = positive_int(n_test, "n_test")
    try:
        ridge = float(ridge)
    except (TypeError, ValueError):
        ridge = np.nan
    if not (np.isfinite(ridge) and ridge >= 0):
        raise ParameterError(f"ridge must be a finite number >= 0, got {ridge!r}",
                             hint="e.g. ridge=1e-6 (relative to the mean of diag(Phi'Phi))")
    if boundary_grid != 0:
        boundary_grid = positive_int(boundary_grid, "boundary_grid", minimum=2,
                                     hint="0 (no grid) or the points per input, >= 2")
    n_grid = boundary_grid ** approx.dim if boundary_grid and approx.dim <= 3 else 0
    if 8 * (n_train + n_grid + (N if ridge > 0 else 0)) * N > MAX_FIT_BYTES:
        raise ParameterError(f"the least-squares matrix would be {n_train} x {N} "
                             f"({8 * n_train * N / 1e9:.1f} GB)",
                             hint="reduce N or n_train")
    Xtr = fit_points(approx, n_train, seed=seed, halton=True, boundary_grid=boundary_grid)
    Xte = fit_points(approx, n_test, seed=seed + 1, halton=False, boundary_grid=boundary_grid)
    Phi, y = approx.basis(Xtr), _values(f, Xtr)
    alpha = 0.0
    if ridge > 0:
        alpha = ridge * float(np.mean(np.einsum("ij,ij->j", Phi, Phi)))
        A = np.vstack([Phi, np.sqrt(alpha) * np.eye(N)])
        theta = scipy.linalg.lstsq(A, np.concatenate([y, np.zeros(N)]))[0]
        rank = np.linalg.matrix_rank(Phi)
    else:
        theta, _, rank, _ = scipy.linalg.lstsq(Phi, y)
    err = approx.evaluate(Xte, theta) - _values(f, Xte)
    return FitResult(theta=theta, max_error=float(np.max(np.abs(err))),
                     rms_error=float(np.sqrt(np.mean(err ** 2))), n_train=len(Xtr),
                     n_test=len(Xte), rank=int(rank), alpha=alpha)
