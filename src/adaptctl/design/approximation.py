"""Design of approximation-based adaptive control: the approximator, the sets and the gains
of Seshagiri and Khalil (Khalil, Lecture 4 "Adaptive Control", slides 48-61; docs/equations.md,
spec A.13; docs/approximation-control.md).

Plant (m = 0, no dynamic extension)::

    x_i' = x_(i+1) (i < n),   x_n' = F(x) + G(x) u,   y = x_1,   e = x - Y_r

On a compact box X (slide 55)::

    F = theta_f*' phi_f + delta_f,   G = theta_g*' phi_g + delta_g,   |delta_f|, |delta_g| <= lambda
    F_hat = theta_hat_f' phi_f,      G_hat = theta_hat_g' phi_g >= k0 > lambda on X x Theta_hat

Here ``phi_f`` is one of the six approximators of :mod:`adaptctl.approx` and ``phi_g = 1``
(one weight: a constant G has ``delta_g = 0``; for a G(x) that varies, ``theta_g*`` is the
midpoint of G on X and ``lambda_g`` its half-range). Control and error dynamics (slide 56)::

    v = (-K e + y_r^(n) - F_hat + v1) / G_hat,   e' = (A - BK) e + B (-theta~' psi + v1 + delta)

Lyapunov function, adaptive law and robustifying term (slide 57; the slides' single gamma
generalised to ``Gamma = diag(gamma, ..., gamma, gamma_g)``)::

    V = e'Pe + 1/2 theta~' Gamma^-1 theta~
    theta_hat' = Proj(2 Gamma (e'PB) psi)          [X: the slide prints gamma psi]
    rho = 1 + |w| / k0,   w = -K e + y_r^(n) - F_hat                                   [R]
    v1 = -(lambda rho / (1 - lambda/k0)) sat(rho e'PB / (2 mu))                         [R]
    => 2 e'PB (v1 + delta) <= lambda mu  (C.25)  <=  lambda mu / (1 - lambda/k0)  (printed)

Sets (slides 58-60): ``e(0) in E0 within {e'Pe <= c0}``, ``c > c0``, ``V <= c => x in X``,
``1/2 theta~' Gamma^-1 theta~ <= c2_f/gamma + c2_g/gamma_g`` on Theta_hat, and::

    c > c2_f/gamma + c2_g/gamma_g + lambda mu / (k (1 - lambda/k0))                    (slide 59)
    lambda_min(P) b^2 > c2_f/gamma + c2_g/gamma_g + lambda mu / (k (1 - lambda/k0))    (slide 60)

with ``k = lambda_min(Q) / lambda_max(P)``; then ``{V <= c}`` is positively invariant and
``|e| <= b`` is reached in finite time.

Dynamic extension (slides 53-54, 58; spec A.2): for ``y^(n) = F(x, z) + G(x, z) u^(m)``
with the integrators ``z = (u, ..., u^(m-1))`` the approximation is on ``X x Z``; the
compact box ``Z`` (``z_box``) is the user's: slide 58 obtains it from the ISS of the zero
dynamics, which this design cannot check. The sets and gains above are unchanged (they
involve ``e`` and the weights only).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from math import comb

import numpy as np

from adaptctl.approx import FAMILIES, MAX_WEIGHTS, Approximator, Domain, fit
from adaptctl.approx._base import positive_int
from adaptctl.approx.fit import _values, fit_points
from adaptctl.approx.wavelet import wavelet_size
from adaptctl.design.lyapunov import lyapunov_P
from adaptctl.design.polynomials import check_hurwitz, tracking_matrix
from adaptctl.errors import DesignError, ParameterError

# family -> (size parameter, its smallest value, N(d, value, options))
_SIZES: dict[str, tuple[str, int, Callable[[int, int, dict], int]]] = {
    "poly": ("degree", 0, lambda d, p, o: comb(p + d, d)),
    "spline": ("intervals", 1, lambda d, m, o: (m + int(o.get("degree", 3))) ** d),
    "rbf": ("centres", 2, lambda d, m, o: m ** d),
    "fuzzy": ("sets", 2, lambda d, m, o: m ** d),
    "mlp": ("neurons", 1, lambda d, h, o: h + 1),
    "wavelet": ("levels", 1, lambda d, L, o: wavelet_size(d, L)),
}


def approximator_for(family: str, domain, N: int, **options) -> Approximator:
    """The family's approximator on ``domain`` whose size is closest to ``N``.

    Searches the family's size parameter: ``poly`` the total degree, ``spline`` the
    intervals per input (the same on every input; cubic unless ``degree=`` is given),
    ``rbf`` the centres per input, ``fuzzy`` the sets per input, ``mlp`` the neurons
    (``N = neurons + 1``), ``wavelet`` the levels. Ties go to the larger size.

    Parameters
    ----------
    family : str
        A key of :data:`adaptctl.approx.FAMILIES`.
    domain : Domain or sequence of (lo, hi)
    N : int
        Wanted number of weights; at least the family's smallest size on this domain.
    **options
        Passed to the constructor (e.g. ``width=``); not the size parameter itself.

    Returns
    -------
    Approximator
    """
    if family not in FAMILIES:
        raise ParameterError(f"unknown approximator family {family!r}",
                             hint=f"one of {', '.join(FAMILIES)}")
    domain = Domain.of(domain)
    N = positive_int(N, "N (number of weights)")
    if N > MAX_WEIGHTS:
        raise ParameterError(f"N = {N} is above the limit {MAX_WEIGHTS} weights")
    name, p, size = _SIZES[family]
    if name in options:
        raise ParameterError(f"{name}= is chosen from N for the {family} family; do not "
                             "pass it", hint=f"pass N, or build {FAMILIES[family].__name__} "
                             "directly")
    d = domain.dim
    smallest = size(d, p, options)
    if N < smallest:
        raise ParameterError(f"N = {N} is below the smallest {family} approximator on "
                             f"{d} input(s), N = {smallest} ({name}={p})",
                             hint=f"use N >= {smallest}")
    if family == "mlp":
        p = N - 1
    else:
        while size(d, p, options) < N:
            p += 1
        if size(d, p, options) > N and p > _SIZES[family][1]:
            below, above = size(d, p - 1, options), size(d, p, options)
            if N - below < above - N:
                p -= 1
    return FAMILIES[family](domain, **{name: p}, **options)


def _float(value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = np.nan
    if not np.isfinite(v):
        raise ParameterError(f"{what} must be a finite number, got {value!r}")
    return v


def _positive(value, what: str) -> float:
    v = _float(value, what)
    if v <= 0:
        raise ParameterError(f"{what} must be > 0, got {value!r}")
    return v


def _fraction(value, what: str) -> float:
    v = _float(value, what)
    if not 0 < v < 1:
        raise ParameterError(f"{what} must lie strictly between 0 and 1, got {value!r}")
    return v


@dataclass(frozen=True, eq=False)
class ApproximationSetup:
    """The approximator, its best weights and the parameter sets (slides 55, 58-59).

    Arrays are read-only; equality is identity (``eq=False``: arrays have no truth value).

    Attributes
    ----------
    family : str
    approximator : Approximator
        ``phi_f`` on ``X``; N = ``approximator.size``.
    X : Domain
        The compact box of the approximation.
    theta_star : numpy.ndarray, shape (N,)
        Ridge least-squares fit of F on X: the "best weights" theta_f*.
    theta_prior : numpy.ndarray, shape (N,)
        Ridge fit of F_prior on X (zeros without a prior): the centre of Theta_f and
        theta_hat_f(0).
    lam_f, rms_f : float
        Measured sup and RMS of ``|F - theta_star' phi|`` on the test set (boundary grid
        included).
    r : float
        Half-width of ``Theta_f = theta_prior +- r`` (the same on every weight).
    delta_f : float
        Projection margin of the F weights: ``Theta_hat_f = theta_prior +- (r + delta_f)``.
    theta_lo, theta_hi : numpy.ndarray, shape (N,)
        Theta_f.
    g_star, lam_g : float
        Constant fit of G on X: the midpoint and half-range of G on the test set.
    g_lo, g_hi, delta_g, g_initial : float
        ``Theta_g = [g_lo, g_hi]``, its projection margin, ``theta_hat_g(0)``.
    lam : float
        ``max(lam_f, lam_g)``, the lambda of slide 55.
    k0 : float
        ``g_lo - delta_g``: ``G_hat >= k0`` on Theta_hat (slide 55); ``lam < k0``.
    """

    family: str
    approximator: Approximator
    X: Domain
    theta_star: np.ndarray
    theta_prior: np.ndarray
    lam_f: float
    rms_f: float
    r: float
    delta_f: float
    theta_lo: np.ndarray
    theta_hi: np.ndarray
    g_star: float
    lam_g: float
    g_lo: float
    g_hi: float
    delta_g: float
    g_initial: float
    lam: float
    k0: float

    @property
    def N(self) -> int:
        """The number of F weights."""
        return self.approximator.size

    def summary(self) -> dict:
        """JSON-friendly numbers (no N-long lists)."""
        dev = self.theta_star - self.theta_prior
        return {
            "family": self.family, "N": self.N,
            "X": {"lo": list(self.X.lo), "hi": list(self.X.hi)},
            "lam_f": self.lam_f, "rms_f": self.rms_f, "lam_g": self.lam_g, "lam": self.lam,
            "k0": self.k0, "r": self.r, "delta_f": self.delta_f, "delta_g": self.delta_g,
            "g_star": self.g_star, "g_range": [self.g_lo, self.g_hi],
            "g_initial": self.g_initial,
            "theta_star": {"max_abs": float(np.max(np.abs(self.theta_star))),
                           "norm": float(np.linalg.norm(self.theta_star))},
            "theta_prior": {"max_abs": float(np.max(np.abs(self.theta_prior))),
                            "norm": float(np.linalg.norm(self.theta_prior))},
            "max_abs_theta_star_minus_prior": float(np.max(np.abs(dev))),
            "theta_range": [float(np.min(self.theta_lo)), float(np.max(self.theta_hi))],
        }


def approximation_setup(F, G, *, family: str, N: int, X, F_prior=None, g_range,
                        g_initial=None, r=None, r_margin=1.25, delta_f=None, delta_g=0.05,
                        ridge=1e-6, n_test=20000, boundary_grid=41, seed=0,
                        options=None, require_lambda_below_k0=True) -> ApproximationSetup:
    """Fit F and G on X and build the parameter sets of slides 55 and 58-59.

    Parameters
    ----------
    F : callable
        ``F(X) -> (M,)`` for points ``X`` of shape (M, n).
    G : float or callable
        The input gain: a constant, or a callable like F.
    family : str
        Approximator family of F (a key of :data:`adaptctl.approx.FAMILIES`).
    N : int
        Wanted number of F weights (see :func:`approximator_for`).
    X : Domain or sequence of (lo, hi)
        The compact box of the approximation.
    F_prior : callable, optional
        A model of F; its fit is the centre of Theta_f and theta_hat_f(0) (zeros if None).
    g_range : (float, float)
        ``Theta_g = [g_lo, g_hi]``, ``0 < g_lo < g_hi``; must contain
        ``[g_star - lam_g, g_star + lam_g]``.
    g_initial : float, optional
        ``theta_hat_g(0)`` in ``g_range``; default its midpoint.
    r : float, optional
        Half-width of Theta_f around the prior; default ``r_margin * max|theta_star -
        theta_prior|``. A smaller r is refused (Theta would not contain theta_star).
    r_margin : float, >= 1
    delta_f : float, optional
        Projection margin of the F weights; default ``0.1 r``.
    delta_g : float, > 0
        Projection margin of theta_g; ``k0 = g_lo - delta_g``.
    ridge : float
        Tikhonov weight of the fits (see :func:`adaptctl.approx.fit`).
    n_test, boundary_grid, seed : int
        Test set of the fits (the boundary grid is added to both sets).
    options : dict, optional
        Constructor options of the approximator (e.g. ``{"width": 2.0}``).
    require_lambda_below_k0 : bool
        Refuse ``lam >= k0`` (slide 55's assumption, needed by the robust term). A loop
        without the robust term (Farrell-Polycarpou) passes False: ``G_hat >= k0`` holds by
        projection whatever lambda, which then only limits the tracking accuracy.

    Returns
    -------
    ApproximationSetup

    Raises
    ------
    DesignError
        If r is too small, g_range does not contain the range of G, ``k0 <= 0``, or
        ``lam >= k0`` (the assumption ``G_hat >= k0 > lambda`` of slide 55 fails).
    """
    Xd = Domain.of(X)
    approx = approximator_for(family, Xd, N, **(options or {}))
    kw = dict(n_test=n_test, seed=seed, ridge=ridge, boundary_grid=boundary_grid)
    fr = fit(approx, F, **kw)
    theta_star = fr.theta
    theta_prior = np.zeros(approx.size) if F_prior is None else fit(approx, F_prior, **kw).theta

    dev = float(np.max(np.abs(theta_star - theta_prior)))
    r_margin = _float(r_margin, "r_margin")
    if r_margin < 1:
        raise ParameterError(f"r_margin must be >= 1, got {r_margin}",
                             hint="Theta_f = prior +- r_margin max|theta* - prior| must "
                                  "contain the best weights")
    if r is None:
        r = r_margin * dev
        if r <= 0:
            raise DesignError("Theta_f has zero width: the prior's weights equal the best "
                              "weights", hint="give r > 0")
    else:
        r = _positive(r, "r")
        if r < dev:
            raise DesignError(f"Theta does not contain the best weights: r = {r:.6g} < "
                              f"max|theta_star - theta_prior| = {dev:.6g}",
                              hint=f"use r >= {dev:.6g} (or leave r=None: "
                                   f"{r_margin} times that)")
    delta_f = 0.1 * r if delta_f is None else _positive(delta_f, "delta_f")

    if callable(G):
        Xte = fit_points(approx, positive_int(n_test, "n_test"), seed=seed + 1,
                         halton=False, boundary_grid=boundary_grid)
        g = _values(G, Xte)
        g_star, lam_g = 0.5 * (g.max() + g.min()), 0.5 * (g.max() - g.min())
    else:
        g_star, lam_g = _float(G, "G"), 0.0
    try:
        g_lo, g_hi = (_float(v, "g_range") for v in g_range)
    except (TypeError, ValueError):
        raise ParameterError(f"g_range must be two numbers (g_lo, g_hi), got {g_range!r}"
                             ) from None
    if not 0 < g_lo < g_hi:
        raise ParameterError(f"g_range must satisfy 0 < g_lo < g_hi, got {g_range!r}")
    if g_star - lam_g <= 0.0:
        raise DesignError(f"the input gain G reaches {g_star - lam_g:.6g} on X (its range "
                          f"there is [{g_star - lam_g:.6g}, {g_star + lam_g:.6g}]): these "
                          "designs need G >= g_lo > 0 on X (slide 55)",
                          hint="a G that vanishes on X cannot be inverted there; narrow X "
                               "(E0, the reference) or change the plant (a negative G: "
                               "flip the sign of u)")
    if not (g_lo <= g_star - lam_g and g_star + lam_g <= g_hi):
        raise DesignError(f"g_range [{g_lo:g}, {g_hi:g}] does not contain the range of G on "
                          f"X, [{g_star - lam_g:.6g}, {g_star + lam_g:.6g}]",
                          hint="widen g_range (or narrow X)")
    delta_g = _positive(delta_g, "delta_g")
    k0 = g_lo - delta_g
    if k0 <= 0:
        raise DesignError(f"k0 = g_lo - delta_g = {k0:.6g} is not > 0",
                          hint="use delta_g < g_lo")
    g_initial = g_lo + 0.5 * (g_hi - g_lo) if g_initial is None else _float(g_initial,
                                                                             "g_initial")
    if not g_lo <= g_initial <= g_hi:
        raise ParameterError(f"g_initial = {g_initial:g} is outside g_range "
                             f"[{g_lo:g}, {g_hi:g}]")
    lam = max(fr.max_error, lam_g)
    if require_lambda_below_k0 and lam >= k0:
        raise DesignError(f"approximation error lambda = {lam:.6g} is not below k0 = "
                          f"{k0:.6g}: increase N, or narrow X, or raise g_lo",
                          hint="slide 55 assumes G_hat >= k0 > lambda")
    for a in (theta_star, theta_prior):
        a.setflags(write=False)
    lo, hi = theta_prior - r, theta_prior + r
    lo.setflags(write=False)
    hi.setflags(write=False)
    return ApproximationSetup(
        family=family, approximator=approx, X=Xd, theta_star=theta_star,
        theta_prior=theta_prior, lam_f=fr.max_error, rms_f=fr.rms_error, r=float(r),
        delta_f=float(delta_f), theta_lo=lo, theta_hi=hi, g_star=float(g_star),
        lam_g=float(lam_g), g_lo=g_lo, g_hi=g_hi, delta_g=delta_g, g_initial=g_initial,
        lam=float(lam), k0=float(k0))


@dataclass(frozen=True, eq=False)
class SKDesign:
    """A Seshagiri-Khalil design (slides 53-61).

    ``V = e'Pe + 1/2 theta~' Gamma^-1 theta~`` with ``Gamma = diag(gamma, ..., gamma,
    gamma_g)``: the slides' single gamma generalised to one gain for the N F-weights and one
    for theta_g, chosen so that every weight contributes equally to the theta term.

    Attributes
    ----------
    setup : ApproximationSetup
    K : numpy.ndarray, shape (n,)
    Q, P : numpy.ndarray, shape (n, n)
        ``P (A - BK) + (A - BK)'P = -Q``.
    PB : numpy.ndarray, shape (n,)
        ``P B`` (the last column of P), so ``s = e'PB``.
    k : float
        ``lambda_min(Q) / lambda_max(P)``.
    lmin_P : float
    c0, c : float
        ``E0 within {e'Pe <= c0}``; ``{V <= c}`` is the invariant level.
    e_sat : numpy.ndarray, shape (n,)
        ``sqrt(c (P^-1)_ii)``: max ``|e_i|`` on ``{e'Pe <= c}``, the saturation levels of
        e_hat (slide 61).
    yr_bounds : numpy.ndarray, shape (n, 2)
        Bounds of ``Y_r = (y_r, ..., y_r^(n-1))``.
    b : float
        Ultimate bound on ``|e|``.
    gamma, gamma_g, mu : float
    c2_f, c2_g : float
        ``1/2 sum_i (2r + delta_f)^2`` over the N F-weights, ``1/2 (g_hi - g_lo + delta_g)^2``:
        the bounds of ``1/2 theta~_i^2`` summed over Theta_hat.
    theta_term : float
        ``c2_f/gamma + c2_g/gamma_g``.
    robust_term : float
        ``lam mu / (k (1 - lam/k0))``.
    """

    setup: ApproximationSetup
    K: np.ndarray
    Q: np.ndarray
    P: np.ndarray
    PB: np.ndarray
    k: float
    lmin_P: float
    c0: float
    c: float
    e_sat: np.ndarray
    yr_bounds: np.ndarray
    b: float
    gamma: float
    gamma_g: float
    mu: float
    c2_f: float
    c2_g: float
    theta_term: float
    robust_term: float
    m: int = 0
    gains: str = "certified"
    weights_hz: float | None = None
    u_scale: float | None = None

    @property
    def certified(self) -> bool:
        """Whether the three inequalities hold (always for ``gains="certified"``)."""
        return all(q["holds"] for q in self.inequalities().values())

    @property
    def certified_bound(self) -> float:
        """The smallest ``b`` that slide 60 certifies with these gains:
        ``sqrt((c2_f/gamma + c2_g/gamma_g + lam mu/(k(1 - lam/k0))) / lambda_min(P))``."""
        return float(np.sqrt((self.theta_term + self.robust_term) / self.lmin_P))

    def inequalities(self) -> dict:
        """The three design inequalities, each with both sides and whether it holds."""
        rhs = self.theta_term + self.robust_term
        ub = self.lmin_P * self.b ** 2
        v0 = self.c0 + self.theta_term
        return {
            "invariance (slide 59): c > c2/gamma + lam mu/(k(1-lam/k0))":
                {"lhs": self.c, "rhs": rhs, "holds": bool(self.c > rhs)},
            "ultimate bound (slide 60): lmin(P) b^2 > c2/gamma + lam mu/(k(1-lam/k0))":
                {"lhs": ub, "rhs": rhs, "holds": bool(ub > rhs)},
            "start inside (slide 58): c >= c0 + c2/gamma":
                {"lhs": self.c, "rhs": v0, "holds": bool(self.c >= v0)},
        }

    def summary(self) -> dict:
        """JSON-friendly numbers: the setup's summary, the gains and the inequalities
        (and ``m``, ``z_box`` with the dynamic extension)."""
        out = {
            "setup": self.setup.summary(), "ultimate_bound": self.b,
            "K": self.K.tolist(), "Q": self.Q.tolist(), "P": self.P.tolist(),
            "k": self.k, "lmin_P": self.lmin_P, "c0": self.c0, "c": self.c,
            "e_sat": self.e_sat.tolist(), "yr_bounds": self.yr_bounds.tolist(),
            "gamma": self.gamma, "gamma_g": self.gamma_g, "mu": self.mu,
            "c2_f": self.c2_f, "c2_g": self.c2_g, "theta_term": self.theta_term,
            "robust_term": self.robust_term, "inequalities": self.inequalities(),
            "gains": self.gains, "certified": self.certified,
            "certified_bound": self.certified_bound,
        }
        if self.gains == "smooth":
            out["weights_hz"] = self.weights_hz
            out["u_scale"] = self.u_scale
        if self.m:
            n = len(self.K)
            X = self.setup.X
            out["m"] = self.m
            out["z_box"] = [[X.lo[i], X.hi[i]] for i in range(n, n + self.m)]
        return out


def _pairs(value, n: int, what: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (n, 2) or not np.all(np.isfinite(a)) or np.any(a[:, 0] > a[:, 1]):
        raise ParameterError(f"{what} must be {n} finite (lo, hi) pairs with lo <= hi, got "
                             f"{value!r}", hint=f"one pair per error/state component (n = {n})")
    return a


def tracking_box(P, c: float, yr_bounds) -> tuple[np.ndarray, tuple, tuple]:
    """The box of slide 58 that ``{e'Pe <= c}`` keeps the state in.

    ``e_sat_i = sqrt(c (P^-1)_ii)`` is the largest ``|e_i|`` on the ellipsoid, so
    ``x = e + Y_r`` lies in ``[yr_lo_i - e_sat_i, yr_hi_i + e_sat_i]``.

    Returns
    -------
    e_sat : ndarray, shape (n,)
    lo, hi : tuple of float, shape (n,)
    """
    yr = np.asarray(yr_bounds, dtype=float)
    e_sat = np.sqrt(c * np.diag(np.linalg.inv(np.asarray(P, dtype=float))))
    return e_sat, tuple(yr[:, 0] - e_sat), tuple(yr[:, 1] + e_sat)


def seshagiri_khalil_design(F, G, *, family, N, K, yr_bounds, e0_box, g_range, b, Q=None,
                            c=None, F_prior=None, g_initial=None, r=None, split=0.5,
                            margin=0.9, g_share=None, z_box=None, gains="certified",
                            weights_hz=1.0, yrn_bound=0.0, **setup_options) -> SKDesign:
    """The Seshagiri-Khalil design of slides 53-61 for ``x_n' = F(x) + G(x) u``.

    Steps: ``P`` from ``P (A-BK) + (A-BK)'P = -Q`` (Q default I); ``c0 = max e'Pe`` over the
    vertices of ``e0_box`` (a convex quadratic peaks at a vertex); ``c`` (default ``2 c0``,
    > c0); ``e_sat``; the box ``X = yr_bounds +- e_sat`` so that ``V <= c => e'Pe <= c =>
    x in X`` (slide 58); the fits and sets of :func:`approximation_setup` on X. Then with the
    budget ``B = margin lambda_min(P) b^2`` (slide 60) the theta term gets ``split B``, shared
    so that every weight contributes equally (``Gamma = diag(gamma, ..., gamma, gamma_g)``,
    ``V = e'Pe + 1/2 theta~' Gamma^-1 theta~``)::

        c2_f/gamma = split B N/(N+1),   c2_g/gamma_g = split B/(N+1),
        mu = (1 - split) B k (1 - lam/k0) / lam     (robust term = (1 - split) B)

    or, with ``g_share`` given, ``c2_g/gamma_g = g_share split B`` and ``c2_f/gamma =
    (1 - g_share) split B``. The G weight's regressor is ``u``, which is 10-100 times
    larger than ``phi_f``. A larger share for it lowers ``gamma_g`` and the stiffness
    ``2 gamma_g |e'PB u| / delta_g`` of its projection (docs/approximation-control.md).

    These are the smallest gains that the slide-60 inequality certifies for ``b``. With
    ``gains="smooth"`` (issue 29) the gains are capped by a smoothness criterion instead:
    the linearised exchange between ``e_n`` and the weights (:func:`advised_eps`) must be
    no faster than ``weights_hz``, for the F weights at the largest ``||phi_f||^2`` on X
    and for the G weight at its regressor's scale ``u_scale``::

        gamma   = min(gamma_certified,   (2 pi weights_hz)^2 / (2 max||phi_f||^2 |(PB)_n|))
        gamma_g = min(gamma_g_certified, (2 pi weights_hz)^2 / (2 u_scale^2 |(PB)_n|))
        u_scale = (sum_i |K_i| e_sat_i + yrn_bound + max_X |theta_prior' phi_f|) / g_initial

    (``u_scale`` bounds ``|u|`` at the initial weights over the saturated error box). In
    output feedback the weights then cannot drive ``u`` at the observer's time scale: at
    the certified gains the exchange runs at 20-40 Hz and carries into ``u`` (spline,
    N = 100: 42 % of u's power above 5 Hz). ``mu`` stays the certified one. The
    inequalities are reported, not enforced: ``design.certified`` says whether they still
    hold and ``design.certified_bound`` is the ``b`` they certify with the smooth gains.

    Parameters
    ----------
    F, G : callable, callable or float
        As in :func:`approximation_setup`; points of shape (M, n), or (M, n + m) (columns
        ``x, z``) with ``z_box``.
    family : str
    N : int
    K : array_like, shape (n,)
        ``A - BK`` Hurwitz (``s^n + k_n s^(n-1) + ... + k_1``).
    yr_bounds : array_like, shape (n, 2)
        Bounds of ``y_r, ..., y_r^(n-1)``.
    e0_box : sequence of n (lo, hi) pairs
        The set E0 of initial errors.
    g_range : (float, float)
    b : float, > 0
        Wanted ultimate bound on ``|e|``.
    Q : array_like, shape (n, n), optional
        Default identity.
    c : float, optional
        Default ``2 c0``.
    F_prior, g_initial, r
        As in :func:`approximation_setup`.
    split : float in (0, 1)
        Share of the budget for the theta term.
    margin : float in (0, 1)
        The budget's fraction of ``lambda_min(P) b^2`` (the slide-60 inequality is strict).
    g_share : float in (0, 1), optional
        Share of the theta term for the G weight (default: ``1/(N+1)``, every weight alike).
    z_box : sequence of m (lo, hi) pairs, optional
        The compact set ``Z`` of the integrators ``z = (u, ..., u^(m-1))`` of the dynamic
        extension (slides 53, 58; bounded by the user from the ISS zero dynamics). Then
        ``X x Z`` is the approximator's domain (n + m inputs) and ``design.m = m``.
    gains : {"certified", "smooth"}
        The smallest gains slide 60 certifies for ``b`` (default), or those capped by the
        smoothness criterion above.
    weights_hz : float, > 0
        The smooth design's speed of the weights [Hz] (below the 5 Hz cut-off of
        ``u_hf_power_share``).
    yrn_bound : float, >= 0
        A bound of ``|y_r^(n)|``, for the smooth design's ``u_scale``.
    **setup_options
        Further keywords of :func:`approximation_setup` (ridge, n_test, options, ...).

    Returns
    -------
    SKDesign

    Raises
    ------
    DesignError
        A non-Hurwitz ``A - BK``, ``c <= c0``, a failed set-up, or a violated inequality
        (named, with both sides).
    """
    K = np.array(K, dtype=float).ravel()
    n = K.size
    if n < 1 or not np.all(np.isfinite(K)):
        raise ParameterError(f"K must be n >= 1 finite gains, got {K.tolist()}")
    check_hurwitz(K[::-1], "A - BK (s^n + k_n s^(n-1) + ... + k_1)")
    Q = np.eye(n) if Q is None else np.array(Q, dtype=float)
    if Q.shape != (n, n):
        raise ParameterError(f"Q must have shape ({n}, {n}), got {Q.shape}")
    P = lyapunov_P(tracking_matrix(K), Q)
    yr = _pairs(yr_bounds, n, "yr_bounds")
    E0 = _pairs(e0_box, n, "e0_box")
    b = _positive(b, "b (ultimate bound)")
    split = _fraction(split, "split")
    margin = _fraction(margin, "margin")
    if gains not in ("certified", "smooth"):
        raise ParameterError(f"gains must be 'certified' or 'smooth', got {gains!r}")

    c0 = max(float(v @ P @ v) for v in map(np.array, itertools.product(*E0)))
    if c is None:
        if c0 <= 0:
            raise ParameterError("e0_box is the single point e = 0, so c0 = 0",
                                 hint="give c > 0")
        c = 2.0 * c0
    c = _positive(c, "c")
    if c <= c0:
        raise DesignError(f"c = {c:.6g} must exceed c0 = {c0:.6g} (slide 58)",
                          hint="raise c or shrink e0_box")
    e_sat, lo, hi = tracking_box(P, c, yr)
    m = 0
    if z_box is not None:
        m = len(z_box) if hasattr(z_box, "__len__") else -1
        if m < 1:
            raise ParameterError(f"z_box must be m >= 1 (lo, hi) pairs, got {z_box!r}",
                                 hint="leave z_box=None for m = 0")
        Z = _pairs(z_box, m, "z_box")
        if np.any(Z[:, 0] >= Z[:, 1]):
            raise ParameterError(f"z_box must have lo < hi in every entry, got {Z.tolist()}")
        lo, hi = lo + tuple(Z[:, 0]), hi + tuple(Z[:, 1])
    X = Domain(lo, hi)
    setup = approximation_setup(F, G, family=family, N=N, X=X, F_prior=F_prior,
                                g_range=g_range, g_initial=g_initial, r=r, **setup_options)
    if setup.lam <= 0:
        raise DesignError("the approximation error lambda is 0, so the robust term and mu "
                          "are undefined", hint="the exact fit needs no robustifying term")
    eig_P = np.linalg.eigvalsh(P)
    lmin_P, lmax_P = float(eig_P[0]), float(eig_P[-1])
    k = float(np.linalg.eigvalsh(0.5 * (Q + Q.T))[0]) / lmax_P
    Nw = setup.N
    B = margin * lmin_P * b ** 2
    c2_f = 0.5 * Nw * (2 * setup.r + setup.delta_f) ** 2
    c2_g = 0.5 * (setup.g_hi - setup.g_lo + setup.delta_g) ** 2
    share = 1.0 / (Nw + 1) if g_share is None else _fraction(g_share, "g_share")
    gamma = c2_f / (split * B * (1 - share))
    gamma_g = c2_g / (split * B * share)
    a = setup.lam / setup.k0
    mu = (1 - split) * B * k * (1 - a) / setup.lam
    PB = P[:, -1].copy()
    u_scale = None
    if gains == "smooth":
        w2 = (2.0 * np.pi * _positive(weights_hz, "weights_hz")) ** 2
        pb = abs(float(PB[-1]))
        approx = setup.approximator
        phi = approx.basis(_halton_points(approx))
        F0 = phi @ np.asarray(setup.theta_prior)
        u_scale = float((np.abs(K) @ e_sat + abs(_float(yrn_bound, "yrn_bound"))
                         + np.max(np.abs(F0))) / setup.g_initial)
        gamma = min(gamma, w2 / (2.0 * _max_phi2(phi) * pb))
        gamma_g = min(gamma_g, w2 / (2.0 * u_scale ** 2 * pb))
    theta_term = c2_f / gamma + c2_g / gamma_g
    robust = setup.lam * mu / (k * (1 - a))
    for arr in (K, Q, P, e_sat, yr):
        arr.setflags(write=False)
    PB.setflags(write=False)
    d = SKDesign(setup=setup, K=K, Q=Q, P=P, PB=PB, k=k, lmin_P=lmin_P, c0=c0, c=c,
                 e_sat=e_sat, yr_bounds=yr, b=b, gamma=float(gamma), gamma_g=float(gamma_g),
                 mu=float(mu), c2_f=float(c2_f), c2_g=float(c2_g),
                 theta_term=float(theta_term), robust_term=float(robust), m=m, gains=gains,
                 weights_hz=float(weights_hz) if gains == "smooth" else None, u_scale=u_scale)
    hints = ["raise c (or shrink b)", "lower margin", "raise c, or shrink e0_box or b"]
    for (name, q), hint in zip(d.inequalities().items(), hints):
        if not q["holds"] and gains == "certified":
            raise DesignError(f"design inequality fails: {name}: {q['lhs']:.6g} vs "
                              f"{q['rhs']:.6g}", hint=hint)
    return d


def robust_rho(w, k0):
    """``rho = 1 + |w| / k0`` (slide 57, reconstructed [R]), ``w = -K e + y_r^(n) - F_hat``.

    With ``|delta_f|, |delta_g| <= lam`` and ``G_hat >= k0``:
    ``|delta| <= lam rho + (lam/k0) |v1|``. Vectorised: any shape.
    """
    return 1.0 + np.abs(w) / k0


def robust_term(s, rho, lam, k0, mu):
    """``v1 = -(lam rho / (1 - lam/k0)) sat(rho s / (2 mu))``, ``s = e'PB`` (slide 57 [R]).

    Then ``2 s v1 + 2 |s| (lam rho + (lam/k0) |v1|) <= lam mu`` (C.25), attained at
    ``rho |s| / (2 mu) = 1/2``. Vectorised: broadcasting shapes.
    """
    z = np.clip(rho * np.asarray(s) / (2.0 * mu), -1.0, 1.0)
    return -(lam * rho / (1.0 - lam / k0)) * z


#: output feedback recovers the design when the observer is much faster than the weights:
#: ``eps * adaptation_rate <= EPS_RATE`` [G] (measured on the pendulum of
#: docs/approximation-control.md: spline, N = 36, eps times rate 0.19 keeps ||e|| <= 0.08
#: over the last 10 s of 30; RBF, N = 36, at 8 loses the bound, ||e|| = 4)
EPS_RATE = 0.2


def _halton_points(approx, n_points: int = 2000) -> np.ndarray:
    """The ``n_points`` Halton points of the approximator's box (seed 0)."""
    from adaptctl.approx.fit import sample_domain

    return sample_domain(approx, int(n_points), seed=0, halton=True)


def _max_phi2(phi) -> float:
    """``max ||phi||^2`` over the rows of ``phi``."""
    return float(np.max(np.sum(phi ** 2, axis=1)))


def advised_eps(design: SKDesign, rate_factor: float = EPS_RATE, n_points: int = 2000) -> dict:
    """The weights' speed and the largest high-gain-observer eps advised for it.

    The speed is ``sqrt(2 gamma max||phi_f||^2 |(PB)_n|)`` (rad/s): the frequency of the
    linearised exchange between ``e_n`` and the weights, ``e' = A_m e - B phi' theta~``,
    ``theta~' = 2 gamma phi B'P e``, at the largest ``||phi_f||`` on X (``n_points`` Halton
    points). The observer must be faster (slides 23-25: the singular-perturbation
    argument needs ``eps`` small against the slow subsystem), so
    ``eps_advised = rate_factor / speed``.

    Returns
    -------
    dict
        ``adaptation_rate``, ``max_phi_norm2`` and ``eps_advised``.
    """
    a = design.setup.approximator
    phi2 = _max_phi2(a.basis(_halton_points(a, n_points)))
    rate = float(np.sqrt(2.0 * design.gamma * phi2 * abs(float(design.PB[-1]))))
    return {"adaptation_rate": rate, "max_phi_norm2": phi2,
            "eps_advised": _positive(rate_factor, "rate_factor") / rate}
