"""The sign condition on the high-frequency gain over the design's sets (Khalil, Lecture 4, slides 3 and 7).

The controller divides by the gain, so the lecture assumes

    g0(X, z) + theta'g(X, z) >= g_min > 0   (or <= -g_min)

for every ``theta`` in ``Omega_delta`` and every ``(X, z)`` the closed loop can visit
before the saturation is needed: ``X = e + Y_r``, ``e in E1 = {e'Pe <= c4}``,
``|y_r^(k)| <= b_k`` (slides 14-15). A constant gain (slide 2) is affine in ``theta``
alone, and its range over a box is spanned by the vertices
(:func:`adaptctl.design.sets.check_gain_nonvanishing`). A state-dependent gain (slide 7)
is affine in ``theta`` for each ``X``, so the extremes over ``theta`` are exact:

- box ``[lo, hi]``: ``g0(X) + sum_i min(lo_i g_i(X), hi_i g_i(X))`` (and ``max``);
- ellipsoid ``{(theta - c)'E(theta - c) <= r}``:
  ``g0(X) + c'g(X) -+ sqrt(r g(X)'E^-1 g(X))``;

and the extremes over ``X`` are found as the saturation levels are, by sampling
``E1 x Y_R`` and refining with SLSQP (:func:`adaptctl.design.maxima.maximize_abs`; not
certified, like the levels). :func:`gain_range` returns both extremes and where they are
attained; a range that contains 0 is refused, with the points.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adaptctl.design.maxima import maximize_abs
from adaptctl.design.sets import Box, Ellipsoid
from adaptctl.errors import DesignError

__all__ = ["GainRange", "gain_range"]


@dataclass(frozen=True, eq=False)
class GainRange:
    """The range ``[lo, hi]`` of ``g0 + theta'g`` over ``E1 x Y_R x Omega_delta``.

    Attributes
    ----------
    lo, hi : float
    at_lo, at_hi : dict
        Where each is attained: ``X`` (shape (n,)) and ``theta`` (shape (p,)).
    g_min : float
        ``min |g0 + theta'g|``: ``lo`` for a positive gain, ``-hi`` for a negative one.
    method : str
    """

    lo: float
    hi: float
    at_lo: dict
    at_hi: dict
    g_min: float
    method: str

    def as_dict(self) -> dict:
        def plain(d):
            return {k: [float(x) for x in v] for k, v in d.items()}
        return {"lo": self.lo, "hi": self.hi, "at_lo": plain(self.at_lo),
                "at_hi": plain(self.at_hi), "g_min": self.g_min, "method": self.method}


def _theta_extremes(G, omega):
    """``(low, high, theta_low, theta_high)`` of ``g0 + theta'g`` over ``omega`` for each row
    ``G = [g0, g]``, shape (N, 1 + p): exact (affine in theta)."""
    g0, g = G[:, 0], G[:, 1:]
    if isinstance(omega, Ellipsoid):
        return omega.extremes(g, offset=g0)
    lo, hi = np.asarray(omega.lo), np.asarray(omega.hi)
    th_lo = np.where(g > 0, lo, hi)
    th_hi = np.where(g > 0, hi, lo)
    return (g0 + np.einsum("ij,ij->i", g, th_lo), g0 + np.einsum("ij,ij->i", g, th_hi),
            th_lo, th_hi)


def _fmt(names, v) -> str:
    return "(" + ", ".join(f"{k} = {x:.4g}" for k, x in zip(names, v)) + ")"


def gain_range(model, P, c4: float, yr_bounds: Sequence[float], omega_delta,
               *, n_samples: int = 50_000, seed: int = 0, refuse: bool = True) -> GainRange:
    """The range of ``g0 + theta'g`` over ``E1 x Y_R x Omega_delta`` (module docstring).

    Parameters
    ----------
    model : IOModel
    P : ndarray, shape (n, n)
    c4 : float
        ``E1 = {e'Pe <= c4}``.
    yr_bounds : sequence of float, shape (n + 1,)
    omega_delta : Box or Ellipsoid
    n_samples, seed : int
        Sampling of :func:`~adaptctl.design.maxima.maximize_abs` (state-dependent gain).
    refuse : bool
        Raise when the range contains 0 (the default).

    Raises
    ------
    DesignError
        When ``g0 + theta'g`` takes the value 0 (or both signs) over the sets: the message
        gives the smallest and largest values and the ``(X, theta)`` of each.
    """
    from adaptctl.components.evaluate import gain_values
    from adaptctl.symbolic.signals import output_symbols

    n, p = model.n, model.p
    xnames = [str(s) for s in output_symbols(n)]
    od = omega_delta
    if not model.state_dependent_gain:
        G = np.concatenate([[model.g0], model.g])[None, :]
        if isinstance(od, Box):
            vals = model.g0 + od.corners() @ np.asarray(model.g)
            k_lo, k_hi = int(np.argmin(vals)), int(np.argmax(vals))
            lo, hi = float(vals[k_lo]), float(vals[k_hi])
            t_lo, t_hi = od.corners()[k_lo], od.corners()[k_hi]
            method = f"exact: affine in theta, the {2 ** p} vertices of Omega_delta"
        else:
            a, b, ta, tb = _theta_extremes(G, od)
            lo, hi, t_lo, t_hi = float(a[0]), float(b[0]), ta[0], tb[0]
            method = "exact: g0 + c'g -+ sqrt(r g'E^-1 g) over the ellipsoid Omega_delta"
        at_lo, at_hi = {"theta": t_lo}, {"theta": t_hi}
        where = {"lo": f"theta = {_fmt(od.names, t_lo)}", "hi": f"theta = {_fmt(od.names, t_hi)}"}
    else:
        yb = np.broadcast_to(np.asarray(yr_bounds, dtype=float), (n + 1,))

        def ext(E, W):
            return _theta_extremes(gain_values(model, E + W[:, :n]), od)

        # bounds of the envelopes from a first sample, so that the shifted objectives are
        # positive and maximize_abs's |.| is their value
        from adaptctl.design.maxima import sample_set

        Es, Ws = sample_set(P, c4, -yb, yb, 2000, seed=seed)
        a0, b0, _, _ = ext(Es, Ws)
        span = float(np.max(b0) - np.min(a0)) + 1.0
        top, bottom = float(np.max(b0)) + span, float(np.min(a0)) - span
        r_lo = maximize_abs(lambda E, W: top - ext(E, W)[0], P, c4, -yb, yb,
                            n_samples=n_samples, n_starts=8, seed=seed)[0]
        r_hi = maximize_abs(lambda E, W: ext(E, W)[1] - bottom, P, c4, -yb, yb,
                            n_samples=n_samples, n_starts=8, seed=seed)[0]
        lo, hi = top - r_lo.value, r_hi.value + bottom
        X_lo, X_hi = r_lo.e + r_lo.w[:n], r_hi.e + r_hi.w[:n]
        t_lo = ext(r_lo.e[None, :], r_lo.w[None, :])[2][0]
        t_hi = ext(r_hi.e[None, :], r_hi.w[None, :])[3][0]
        at_lo, at_hi = {"X": X_lo, "theta": t_lo}, {"X": X_hi, "theta": t_hi}
        where = {k: f"X = {_fmt(xnames, X)}, theta = {_fmt(od.names, t)}"
                 for k, X, t in (("lo", X_lo, t_lo), ("hi", X_hi, t_hi))}
        exact = ("box vertices" if isinstance(od, Box)
                 else "g0 + c'g -+ sqrt(r g'E^-1 g)")
        method = (f"over theta exact ({exact}); over X = e + Y_r, e'Pe <= {c4:.4g}, "
                  f"|y_r^(k)| <= b_k: {n_samples} samples refined by SLSQP "
                  f"({r_lo.n_agree}/{r_lo.n_starts} and {r_hi.n_agree}/{r_hi.n_starts} agree)")
    if refuse and lo <= 0.0 <= hi:
        sets = (f"Omega_delta = {od}" if not model.state_dependent_gain else
                f"E1 x Y_R x Omega_delta (E1 = {{e'Pe <= {c4:.4g}}}, |y_r^(k)| <= "
                f"{[float(f'{b:.4g}') for b in np.ravel(yr_bounds)]}, Omega_delta = {od})")
        raise DesignError(
            f"the high-frequency gain g0 + theta'g changes sign (or vanishes) over {sets}: "
            f"it is {lo:.4g} at {where['lo']} and {hi:.4g} at {where['hi']}",
            hint="slides 3 and 7 need g0 + theta'g >= g_min > 0 (or <= -g_min) there: shrink "
                 "Omega or delta, or E0 (c4) and the reference, or change g0, g")
    g_min = lo if lo > 0 else (-hi if hi < 0 else 0.0)
    return GainRange(float(lo), float(hi), at_lo, at_hi, float(g_min), method)
