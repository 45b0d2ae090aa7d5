"""Zero dynamics of the dynamically extended model: boundedness and the set ``Z``.

Khalil, Lecture 4, slide 6 (normal form, minimum-phase assumption) and slide 14 ("find a
compact ``Z`` such that ``z(0) in Z0`` and ``e in E`` imply ``z(t) in Z``); spec A.2, A.6,
A.11. With ``g = g0 + theta'g`` and ``x = e + Y_r``::

    zeta_i = z_i - x_(n-m+i) / g,      zeta_i' = zeta_(i+1)  (i < m),
    zeta_m' = F(zeta, x, theta) = -(f0(x, z) + theta'f(x, z)) / g,   z_i = zeta_i + x_(n-m+i)/g.

``F`` is evaluated with the model's own kernels, so this works for numeric and symbolic
models alike. The check (a report, not a guess):

1. ``J = dF/dzeta`` by central differences at sampled ``(zeta, e, Y_r, theta)`` in
   ``[-R, R]^m x E1 x Y_R x Omega``; the companion matrix ``A(J)`` of the ``zeta`` chain
   gets a weight ``P0`` from the Lyapunov equation at the mean Jacobian, and
   ``mu = max mu_P0(A(J))`` (the matrix measure in the ``P0``-norm) over the samples;
2. if ``mu < 0`` the zeta-system is contracting at rate ``c = -mu``, so
   ``|zeta(t)|_P0 <= max(|zeta(0)|_P0, sup|F(0, x, theta)| |e_m|_P0 / c)``; the sup of the
   forcing is the cross-checked maximum of :func:`adaptctl.design.maxima.maximize_abs`;
3. ``|z_i| <= |zeta_i| + max|x_(n-m+i)| / min|g|`` gives the box ``Z``;
4. the bound must cover the ``R`` used in step 1 (else ``R`` grows and step 1 repeats), and
   a simulation of the zeta-system under random piecewise-constant ``x(t)`` in the set
   must stay inside it (cross-check).

The contraction test is sufficient, not necessary: when it fails the report says so and
gives the simulated growth instead of a bound.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adaptctl.design.maxima import ellipsoid_extent, maximize_abs, sample_set
from adaptctl.design.sets import Box
from adaptctl.errors import DesignError
from adaptctl.components.evaluate import model_values


@dataclass(frozen=True)
class ZeroDynamicsReport:
    """Result of :func:`zero_dynamics_bound` (all bounds are componentwise absolute values)."""

    contracting: bool
    rate: float                 # c = -max mu_P0(J); <= 0 when not contracting
    forcing_max: float          # sup |F(0, x, theta)| over E1 x Y_R x Omega
    zeta0_max: tuple            # bound on |zeta_i(0)|
    zeta_max: tuple             # bound on |zeta_i(t)| (inf when not contracting)
    x_ext_max: tuple            # bound on |x_(n-m+i)| / |g| over E1 x Y_R x Omega
    z_max: tuple                # bound on |z_i(t)|: the set Z
    sim_zeta_max: tuple         # simulated max |zeta_i| (cross-check)
    sim_z_max: tuple            # simulated max |z_i|
    n_samples: int
    method: str

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def _gain(model, TH):
    return model.g0 + TH @ np.asarray(model.g)


def zeta_rhs(model, zeta, X, TH) -> np.ndarray:
    """``F(zeta, x, theta)`` (the last zeta equation) at many points.

    Parameters
    ----------
    zeta : shape (N, m); X : shape (N, n); TH : shape (N, p). Returns shape (N,).
    """
    n, m = model.n, model.m
    g = _gain(model, TH)
    Z = zeta + X[:, n - m:] / g[:, None]
    f0, f = model_values(model, X, Z)
    return -(f0 + np.sum(TH * f, axis=1)) / g


def _companion(Jrow):
    """Companion matrices of the zeta chain: shape (N, m, m), last row ``Jrow``."""
    N, m = Jrow.shape
    A = np.zeros((N, m, m))
    for i in range(m - 1):
        A[:, i, i + 1] = 1.0
    A[:, m - 1, :] = Jrow
    return A


def zero_dynamics_bound(model, P, c: float, yr_bounds: Sequence[float], omega: Box,
                        z0_bounds: Sequence[float] | None = None, *, n_samples: int = 40_000,
                        n_sim: int = 200, t_sim: float = 20.0, seed: int = 0) -> ZeroDynamicsReport:
    """Bound ``z(t)`` for ``e in E1 = {e'Pe <= c}``, ``|y_r^(k)| <= yr_bounds[k]``, ``theta in Omega``.

    Parameters
    ----------
    model : IOModel with ``m >= 1``
    P : ndarray, shape (n, n)
    c : float
        Level of ``E1``.
    yr_bounds : sequence of float, shape (n,)
        Bounds on ``|y_r|, ..., |y_r^(n-1)|``.
    omega : Box
        The set of the true parameter (the zero dynamics are the plant's).
    z0_bounds : sequence of float, shape (m,), optional
        ``Z0 = {|z_i(0)| <= z0_bounds[i]}`` (default: ``z(0) = 0``).
    """
    import scipy.linalg  # deferred: not needed by `adaptctl list` or `params`

    n, m = model.n, model.m
    if m == 0:
        raise DesignError("the model has m = 0: there are no input integrators and no zero "
                          "dynamics to bound")
    yb = np.asarray(yr_bounds, dtype=float).ravel()
    z0 = np.zeros(m) if z0_bounds is None else np.asarray(z0_bounds, dtype=float).ravel()
    if yb.size not in (1, n) or z0.size not in (1, m) or np.any(yb < 0) or np.any(z0 < 0):
        raise DesignError(f"zero-dynamics sets: need {n} bounds |y_r^(k)| <= b_k (k < n) and "
                          f"{m} bounds |z_i(0)| <= z0_i, all >= 0; got {yb.tolist()} and "
                          f"{z0.tolist()}")
    yb = np.broadcast_to(yb, (n,))
    z0 = np.broadcast_to(z0, (m,))
    lo_w = np.concatenate([-yb, omega.lo])
    hi_w = np.concatenate([yb, omega.hi])
    gmin = model.check_gain(omega)
    # |x_k| <= max_{E1} |e_k| + |y_r^(k-1)|, then divided by min |g|  (x_ext for zeta <-> z)
    xk = np.array([ellipsoid_extent(P, c, np.eye(n)[k]) + yb[k] for k in range(n)])
    x_ext = xk[n - m:] / gmin

    def forcing(E, W):
        X = E + W[:, :n]
        return zeta_rhs(model, np.zeros((E.shape[0], m)), X, W[:, n:])

    (fmax,) = maximize_abs(forcing, P, c, lo_w, hi_w, n_samples=n_samples, seed=seed)
    zeta0 = z0 + x_ext
    R = float(np.max(zeta0) + fmax.value)
    E, W = sample_set(P, c, lo_w, hi_w, n_samples, seed + 1)
    rng = np.random.default_rng(seed + 2)
    X, TH = E + W[:, :n], W[:, n:]
    contracting, rate, zeta_max = False, -np.inf, np.full(m, np.inf)
    for _ in range(4):
        zs = rng.uniform(-R, R, (n_samples, m))
        J = np.empty((n_samples, m))
        for j in range(m):
            h = 1e-6 * (1.0 + np.abs(zs[:, j]))
            zp, zm = zs.copy(), zs.copy()
            zp[:, j] += h
            zm[:, j] -= h
            J[:, j] = (zeta_rhs(model, zp, X, TH) - zeta_rhs(model, zm, X, TH)) / (2 * h)
        A = _companion(J)
        A_mean = A.mean(axis=0)
        if np.max(np.linalg.eigvals(A_mean).real) >= 0:
            break
        P0 = scipy.linalg.solve_continuous_lyapunov(A_mean.T, -np.eye(m))
        S = np.real(scipy.linalg.sqrtm(P0))
        Si = np.linalg.inv(S)
        B = S @ A @ Si
        mu = np.max(np.linalg.eigvalsh(0.5 * (B + np.transpose(B, (0, 2, 1)))), axis=1)
        rate = float(-np.max(mu))
        if rate <= 0:
            break
        em = np.sqrt(P0[m - 1, m - 1])
        z0n = np.sqrt(np.abs(zeta0) @ np.abs(P0) @ np.abs(zeta0))
        rho = max(z0n, fmax.value * em / rate)
        zeta_max = rho * np.sqrt(np.diag(np.linalg.inv(P0)))
        if np.all(zeta_max <= R):
            contracting = True
            break
        R = 1.5 * float(np.max(zeta_max))
    # simulation cross-check: random piecewise-constant x(t) in the set, RK4
    Es, Ws = sample_set(P, c, lo_w, hi_w, 64 * n_sim, seed + 3)
    Xs, THs = Es + Ws[:, :n], Ws[:, n:]
    theta_traj = THs[rng.integers(0, THs.shape[0], n_sim)]  # theta is constant per run
    g_traj = _gain(model, theta_traj)[:, None]

    def F(zt, Xc):
        out = np.empty_like(zt)
        out[:, :-1] = zt[:, 1:]
        out[:, -1] = zeta_rhs(model, zt, Xc, theta_traj)
        return out

    Xc = Xs[rng.integers(0, Xs.shape[0], n_sim)]
    zeta = rng.uniform(-1, 1, (n_sim, m)) * z0 - Xc[:, n - m:] / g_traj
    zmax = np.abs(zeta)
    zz = np.abs(zeta + Xc[:, n - m:] / g_traj)
    dt, hold = 0.01, 50
    for k in range(int(t_sim / dt)):
        if k % hold == 0:
            Xc = Xs[rng.integers(0, Xs.shape[0], n_sim)]
        k1 = F(zeta, Xc)
        k2 = F(zeta + 0.5 * dt * k1, Xc)
        k3 = F(zeta + 0.5 * dt * k2, Xc)
        k4 = F(zeta + dt * k3, Xc)
        zeta = zeta + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(zeta)):
            break
        zmax = np.maximum(zmax, np.abs(zeta))
        zz = np.maximum(zz, np.abs(zeta + Xc[:, n - m:] / g_traj))
    sim_zeta = tuple(float(v) for v in zmax.max(axis=0))
    sim_z = tuple(float(v) for v in zz.max(axis=0))
    z_bound = tuple(float(v) for v in (zeta_max + x_ext)) if contracting else (np.inf,) * m
    method = (f"F(0, x, theta) maximised as in maximize_abs ({fmax.method}); "
              f"dF/dzeta by central differences at {n_samples} samples with |zeta_i| <= {R:.4g}; "
              f"contraction in the P0-norm (P0 from the Lyapunov equation at the mean Jacobian); "
              f"cross-checked by {n_sim} RK4 runs of {t_sim:g} s under random piecewise-constant x(t)")
    return ZeroDynamicsReport(
        contracting=contracting, rate=rate, forcing_max=fmax.value,
        zeta0_max=tuple(float(v) for v in zeta0),
        zeta_max=tuple(float(v) for v in zeta_max) if contracting else (np.inf,) * m,
        x_ext_max=tuple(float(v) for v in x_ext), z_max=z_bound, sim_zeta_max=sim_zeta,
        sim_z_max=sim_z, n_samples=n_samples, method=method)
