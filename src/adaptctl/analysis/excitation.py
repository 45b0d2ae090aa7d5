"""Persistent excitation of the regressor along the reference (Khalil, Lecture 4, slides 17-20, 27, 36, 43; spec A.7).

Under state feedback the estimates converge to the true ``theta`` when the regressor
evaluated along the reference,

    w_r(t) = f(Y_r, z_bar) + g / (g0 + theta'g) [y_r^(n) - f0(Y_r, z_bar) - theta'f(Y_r, z_bar)],

is persistently exciting: ``int_t^(t+T) w_r w_r' dtau >= alpha I`` for some ``T, alpha > 0``
and all ``t``. ``z_bar`` is the input-integrator trajectory when the output follows the
reference exactly (``e = 0``, ``theta_hat = theta``), i.e.
``z_bar' = A_2 z_bar + b_2 psi(0, z_bar, Y_R, theta)`` from ``z_bar(0) = 0``, so that
``z_bar_i = zeta_bar_i + y_r^(n-m+i-1) / (g0 + theta'g)`` (slide 18).

:func:`regressor_along_reference` computes ``w_r`` on a time grid and
:func:`excitation_level` the windowed level: the smallest eigenvalue of
``(1/T) int_t^(t+T) w_r w_r'`` over sliding windows. The level is what limits the speed
of parameter convergence: for Example 2, ``w_r = 0.02 (sin 2t / 2 + cos 2t)`` has
amplitude 0.0224 and a level ``2.5e-4``, which is why ``theta_hat`` is far from ``theta``
after 14 s (slide 42).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from adaptctl.analysis.reference_set import reference_bounds, reference_trajectory
from adaptctl.errors import DesignError
from adaptctl.components.evaluate import gain_values, model_values

__all__ = ["ExcitationLevel", "excitation_level", "reference_bounds", "regressor_along_reference"]


def regressor_along_reference(model, theta: Sequence[float] | Mapping[str, float], reference,
                              t: np.ndarray, z0: Sequence[float] | None = None):
    """``w_r(t)`` of slide 18 on the grid ``t``.

    Parameters
    ----------
    model : IOModel
    theta : sequence of float, shape (p,), or mapping name -> value
        The true parameter.
    reference : a reference component (``evaluate(t, x, n)``)
    t : ndarray, shape (N,)
    z0 : sequence of float, shape (m,), optional
        ``z_bar(0)`` (default 0).

    Returns
    -------
    w : ndarray, shape (N, p)
    YR : ndarray, shape (N, n + 1)
    zbar : ndarray, shape (N, m)
    """
    from scipy.integrate import solve_ivp  # deferred: ~0.3 s of start-up otherwise

    n, m, p = model.n, model.m, model.p
    if isinstance(theta, Mapping):
        theta = [theta[k] for k in model.theta_names]
    th = np.asarray(theta, dtype=float).reshape(p)
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise DesignError("t must be an increasing grid of at least 2 times")
    if model.state_dependent_gain:  # slide 7 (m = 0): the gain along the reference
        YR = reference_trajectory(reference, t, n)
        G = gain_values(model, YR[:, :n])
        gn = G[:, 0] + G[:, 1:] @ th
        if np.any(gn == 0):
            raise DesignError("g0 + theta'g = 0 along the reference at the given theta")
        f0, f = model_values(model, YR[:, :n])
        w = f + G[:, 1:] * ((YR[:, n] - f0 - f @ th) / gn)[:, None]
        return w, YR, np.zeros((t.size, 0))
    gn = model.g0 + th @ np.asarray(model.g)
    if gn == 0:
        raise DesignError("g0 + theta'g = 0 at the given theta: the model is not controllable there")
    YR = reference_trajectory(reference, t, n)
    if m > 0:
        yr_fun = lambda tk: np.array([np.interp(tk, t, YR[:, i]) for i in range(n + 1)])  # noqa: E731

        def rhs(tk, z):
            y = yr_fun(tk)
            f0, f = model_values(model, y[None, :n], z[None, :])
            v = (y[n] - f0[0] - th @ f[0]) / gn
            return np.concatenate([z[1:], [v]])

        zs = solve_ivp(rhs, (t[0], t[-1]), np.zeros(m) if z0 is None else np.asarray(z0, float),
                       t_eval=t, method="DOP853", rtol=1e-9, atol=1e-11, max_step=np.min(np.diff(t)) * 4)
        zbar = zs.y.T
    else:
        zbar = np.zeros((t.size, 0))
    f0, f = model_values(model, YR[:, :n], zbar)
    w = f + np.outer((YR[:, n] - f0 - f @ th) / gn, np.asarray(model.g))
    return w, YR, zbar


@dataclass(frozen=True)
class ExcitationLevel:
    """Windowed excitation of ``w`` (see :func:`excitation_level`)."""

    window: float
    level: float                 # min over windows of lambda_min((1/T) int w w')
    level_max: float             # max over windows of lambda_max (the strongest direction)
    weakest_direction: tuple     # unit eigenvector of the weakest window's lambda_min
    amplitude: tuple             # max |w_i| over the grid
    exciting: bool
    t_start: np.ndarray          # window starts
    lambda_min: np.ndarray       # per window

    def as_dict(self) -> dict:
        return {"window": self.window, "level": self.level, "level_max": self.level_max,
                "weakest_direction": list(self.weakest_direction),
                "amplitude": list(self.amplitude), "exciting": self.exciting,
                "alpha_over_window": self.level * self.window}


def excitation_level(t: np.ndarray, w: np.ndarray, window: float, *, t_skip: float = 0.0,
                     rtol: float = 1e-6) -> ExcitationLevel:
    """Smallest eigenvalue of ``(1/T) int_t^(t+T) w w' dtau`` over sliding windows.

    Parameters
    ----------
    t : ndarray, shape (N,)
    w : ndarray, shape (N, p)
    window : float
        ``T``; take at least one period of the reference.
    t_skip : float
        Ignore ``t < t_skip`` (the transient of ``z_bar``).
    rtol : float
        ``w`` counts as exciting when the level exceeds ``rtol`` times the largest
        eigenvalue (numerically zero otherwise).

    Returns
    -------
    ExcitationLevel
        ``level * window`` is the ``alpha`` of the PE definition for that ``T``.
    """
    t = np.asarray(t, dtype=float)
    w = np.asarray(w, dtype=float).reshape(t.size, -1)
    keep = t >= t_skip
    t, w = t[keep], w[keep]
    if not window > 0 or t[-1] - t[0] < window:
        raise DesignError(f"the window T = {window:g} must be > 0 and fit in the grid "
                          f"[{t[0]:g}, {t[-1]:g}]", hint="simulate longer or shorten the window")
    # running integral of w w' (trapezoid), then differences over the window
    ww = w[:, :, None] * w[:, None, :]
    dt = np.diff(t)[:, None, None]
    C = np.concatenate([np.zeros((1,) + ww.shape[1:]), np.cumsum(0.5 * dt * (ww[1:] + ww[:-1]), axis=0)])
    ends = np.searchsorted(t, t + window)
    valid = ends < t.size
    starts = np.flatnonzero(valid)
    M = (C[ends[valid]] - C[starts]) / window
    lam, vec = np.linalg.eigh(M)
    lmin = lam[:, 0]
    k = int(np.argmin(lmin))
    level, top = float(lmin[k]), float(lam[:, -1].max())
    return ExcitationLevel(window=float(window), level=level, level_max=top,
                           weakest_direction=tuple(float(x) for x in vec[k, :, 0]),
                           amplitude=tuple(float(x) for x in np.max(np.abs(w), axis=0)),
                           exciting=bool(level > rtol * max(top, 1e-300)),
                           t_start=t[starts], lambda_min=lmin)
