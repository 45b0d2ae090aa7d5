"""The model-uncertainty bounds (15)-(16) of the sliding paper, by sampling and maximisation.

Assumption A.3.4 of the sliding observer-controller paper (docs/sliding.md; spec B.1)
bounds the difference between the true model and the observer's nominal ("hat") model in
the coordinates of form (11),

    Delta(x, x_hat, u) = psi_o(T(x), y, u) - psi_hat_o(T_hat(x_hat), y, u),

with ``psi_oi = L_g L_f^(i-1) h u`` (``i < n``; zero for ``i < rho``) and
``psi_on = L_f^n h + L_g L_f^(n-1) h u``, each at the true parameters and ``x`` (the
plant) or at the nominal ones and ``x_hat`` (the observer), by

    (15)  ||[0, ..., 0, Delta_rho, ..., Delta_(n-1)]|| < alpha,
    (16)  |Delta_n| < epsilon ||T(x) - T_hat(x_hat)|| + varphi.

**The region** (:class:`Region`) is the one a run visits: the box of the plant's state
``x(t)``, the box of the observer's ``z_hat_2..z_hat_n(t)`` and the range of ``u(t)``,
each widened by ``margin`` times its width on both sides. The observer evaluates its model
at ``x_hat = T_hat^-1(y, z_hat_2, ..., z_hat_n)`` (the measured ``y`` in the first slot,
``SlidingDesign.measured_in_inverse``), so ``h(x_hat) = y = h(x)`` and
``T(x) - T_hat(x_hat) = (0, T_2(x) - z_hat_2, ..., T_n(x) - z_hat_n)``: on the sliding
surface this is the observer error ``z~`` of (21).

**The bounds** are maxima over that region, computed as ``adaptctl design`` computes
Khalil's saturation levels (:func:`adaptctl.design.maxima.maximize_abs`: dense samples,
SLSQP refinement of the best, the agreeing starts counted); ``u`` is its one-dimensional
"ellipsoid" ``u = u_mid + u_half e``, ``|e| <= 1``:

- ``alpha`` of (15): ``max ||[Delta_rho..Delta_(n-1)]||``.
- ``varphi(epsilon)`` of (16): for a given ``epsilon``, the smallest ``varphi``,
  ``max (|Delta_n| - epsilon ||T(x) - T_hat(x_hat)||)^+``; a curve, since the pair is not
  unique.
- The Lipschitz pair ``(epsilon_L, varphi_L)``: ``varphi_L = max |Delta_n|`` at
  ``T_hat(x_hat) = T(x)`` (the mismatch of the two models at the same point) and
  ``epsilon_L = max ||d psi_hat_on / d(z_2..z_n)||`` over the box ``Z`` that holds
  ``T_2..T_n`` of the state box and the ``z_hat`` box (convex, so the mean-value theorem
  gives ``|Delta_n| <= epsilon_L ||T(x) - T_hat(x_hat)|| + varphi_L`` on the region).

:func:`perturbation_check` turns them into what the paper's conditions imply and a run can
check: on ``S_o = 0`` the remaining errors ``w = (z~_2..z~_n)`` obey the equivalent
dynamics (22), ``w' = D w + [Delta_2..Delta_n]``, ``D`` Hurwitz with every pole at
``-theta`` (23). With ``D'P + PD = -I``, ``V = w'Pw`` decreases outside
``||w|| = 2 lambda_max(P) (alpha + varphi) / (1 - 2 lambda_max(P) epsilon)`` when
``epsilon < 1/(2 lambda_max(P))`` (Khalil, *Nonlinear Systems*, 3rd ed., Lemma 9.2), so
``|z~_2|`` is ultimately below ``b = that radius * sqrt(lambda_max/lambda_min)``, and the
sliding condition (21) is guaranteed by this argument when ``theta_1 > b``. The paper's
own proof constants (24)-(31) are not recoverable (docs/sliding.md), so this standard
sufficient condition stands in for them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp

from adaptctl.design.maxima import MaxResult, maximize_abs
from adaptctl.errors import DesignError

__all__ = ["Region", "UncertaintyBounds", "delta", "delta_along_run", "perturbation_check",
           "region_of_run", "uncertainty_bounds"]

_U = sp.Symbol("u", real=True)


@dataclass(frozen=True)
class Region:
    """Where (15)-(16) are evaluated, in the coordinates of form (11).

    The points are ``(z, z~, u)``: the true ``z = T(x)`` in the box ``[z_lo, z_hi]``, the
    observer error ``z~_2..z~_n = z_2..z_n - z_hat_2..z_hat_n`` in ``[e_lo, e_hi]`` and
    ``u`` in ``[u_lo, u_hi]``; then ``x = T^-1(z)`` (true parameters) and
    ``x_hat = T_hat^-1(z_1, z_2 - z~_2, ..., z_n - z~_n)`` (nominal ones).

    Attributes
    ----------
    z_lo, z_hi : ndarray, shape (n,)
    e_lo, e_hi : ndarray, shape (n - 1,)
    u_lo, u_hi : float
    margin : float
        The widening applied to the run's ranges (each side, times the width).
    source : str
        How the boxes were obtained, in one sentence.
    """

    z_lo: np.ndarray
    z_hi: np.ndarray
    e_lo: np.ndarray
    e_hi: np.ndarray
    u_lo: float
    u_hi: float
    margin: float = 0.0
    source: str = "given"

    def as_dict(self) -> dict:
        return {"z": [[float(a), float(b)] for a, b in zip(self.z_lo, self.z_hi)],
                "z_tilde_2..n": [[float(a), float(b)] for a, b in zip(self.e_lo, self.e_hi)],
                "u": [float(self.u_lo), float(self.u_hi)], "margin": self.margin,
                "source": self.source}


def _run_arrays(res, model, true):
    X = np.column_stack([res.state(f"plant.{s}") for s in model.state_names])
    Z = _T(model, X, _pv(model, true))
    ZH = np.column_stack([res.state(f"z_hat.{i + 1}") for i in range(1, model.n)])
    return Z, Z[:, 1:] - ZH, res.signal("u")


def _widen(lo, hi, margin):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    w = margin * (hi - lo)
    return lo - w, hi + w


def region_of_run(res, model, true, margin: float = 0.1, u_limit: float = 0.0) -> Region:
    """The region a run visits (module docstring), from a sliding loop's result.

    Parameters
    ----------
    res : SimulationResult
        Of a :class:`~adaptctl.loops.SlidingLoop` (states ``plant.<name>``, ``z_hat.*``,
        signal ``u``).
    model : AffineModel
    true : mapping parameter -> float
        The plant's parameters (``z = T(x)`` is computed with them).
    margin : float
        Each range is widened by ``margin`` times its width on both sides.
    u_limit : float
        ``|u| <= u_limit`` (the controller's limit; 0: none): the widened ``u`` range is
        clipped to it, since the plant never receives more.
    """
    Z, E, u = _run_arrays(res, model, true)
    ok = np.isfinite(Z).all(axis=1) & np.isfinite(E).all(axis=1) & np.isfinite(u)
    if not ok.any():
        raise DesignError("the run has no finite state to take the region from")
    z_lo, z_hi = _widen(Z[ok].min(0), Z[ok].max(0), margin)
    e_lo, e_hi = _widen(E[ok].min(0), E[ok].max(0), margin)
    u_lo, u_hi = _widen(u[ok].min(), u[ok].max(), margin)
    if u_limit > 0:
        u_lo, u_hi = max(u_lo, -u_limit), min(u_hi, u_limit)
    return Region(z_lo, z_hi, e_lo, e_hi, float(u_lo), float(u_hi), margin,
                  f"min/max over the run's {int(ok.sum())} saved points of z = T(x) (true "
                  f"parameters), of z~_2..n = z_2..n - z_hat_2..n and of u, each widened by "
                  f"{margin:g} of its width on both sides"
                  + (f" (u clipped to |u| <= {u_limit:g})" if u_limit > 0 else ""))


# ------------------------------------------------------------------ the model, numerically

def _vec(f, args, N):
    return np.broadcast_to(np.asarray(f(*args), dtype=float), (N,))


@lru_cache(maxsize=8)
def _functions(model):
    """Lambdified, each one numpy call: ``Delta`` in ``(z, z~_2..n, u, p, p_hat)``,
    ``psi_on(T_hat^-1(z)) - psi_on(T^-1(z))`` pieces for the Lipschitz pair, ``T`` in
    ``(x, p)`` and ``d psi_on(T_hat^-1(z)) / d(z_2..z_n)`` in ``(z, u, p_hat)``."""
    n = model.n
    inv = model.inverse
    if inv is None:
        raise DesignError("the uncertainty bounds (15)-(16) need a closed-form T^-1",
                          hint="this model's T^-1 is computed by Newton's iteration")
    z = tuple(model.z)
    e = tuple(sp.Symbol(f"zt{i + 1}", real=True) for i in range(1, n))
    p = model.param_symbols
    ph = tuple(sp.Symbol(f"{s}_hat", real=True) for s in p)
    hat = dict(zip(p, ph))
    psi = [model.lie_g_lie_f[i] * _U for i in range(n)]
    psi[n - 1] = model.lie_f[n] + model.lie_g_lie_f[n - 1] * _U
    inv_hat = [ex.xreplace(hat) for ex in inv]
    zh = (z[0],) + tuple(zi - ei for zi, ei in zip(z[1:], e))
    x_of_z = dict(zip(model.x, inv))
    xh_of_zh = dict(zip(model.x, [ex.xreplace(dict(zip(z, zh))) for ex in inv_hat]))
    dl = [ps.xreplace(x_of_z) - ps.xreplace(hat).xreplace(xh_of_zh) for ps in psi]
    psi_hat_z = psi[n - 1].xreplace(hat).xreplace(dict(zip(model.x, inv_hat)))
    grad = [sp.diff(psi_hat_z, zi) for zi in z[1:]]
    lam = sp.lambdify
    return (lam(z + e + (_U,) + p + ph, dl, "numpy", cse=True),
            lam(model.x + p, list(model.T), "numpy"),
            lam(z + (_U,) + ph, grad, "numpy", cse=True))


def _pv(model, values):
    return [float(values[k]) if k in values else model.params[k] for k in model.params]


def _cols(out, N):
    return np.column_stack([np.broadcast_to(np.asarray(c, dtype=float), (N,)) for c in out])


def _T(model, X, p):
    return _cols(_functions(model)[1](*np.atleast_2d(X).T, *p), X.shape[0])


def delta(model, true, nominal, Z, E, u) -> np.ndarray:
    """``Delta`` of A.3.4 at points ``(z, z~_2..n, u)``.

    Parameters
    ----------
    model : AffineModel
    true, nominal : mapping parameter -> float
        The plant's parameters and the observer's (missing names: the model's values).
    Z : ndarray, shape (N, n)
        ``z = T(x)``, true parameters: ``x = T^-1(z)``.
    E : ndarray, shape (N, n - 1)
        ``z~_2..z~_n``; the observer's estimate is ``z_hat = (z_1, z_2 - z~_2, ...)`` and
        ``x_hat = T_hat^-1(z_hat)`` (nominal parameters; ``z_hat_1 = y``, as the observer
        puts the measured ``y`` into its inverse).
    u : ndarray, shape (N,)

    Returns
    -------
    ndarray, shape (N, n)
        ``psi_o(T(x), y, u) - psi_hat_o(T_hat(x_hat), y, u)``.
    """
    Z, E = np.atleast_2d(Z), np.atleast_2d(E)
    u = np.broadcast_to(np.asarray(u, float), (Z.shape[0],))
    out = _functions(model)[0](*Z.T, *E.T, u, *_pv(model, true), *_pv(model, nominal))
    return _cols(out, Z.shape[0])


# ------------------------------------------------------------------ the maxima

@dataclass(frozen=True)
class UncertaintyBounds:
    """The bounds (15)-(16) over a :class:`Region`.

    Attributes
    ----------
    alpha : MaxResult
        (15): ``max ||[Delta_rho..Delta_(n-1)]||`` (0 with ``rho = n``).
    varphi : tuple of (float, MaxResult)
        (16): ``(epsilon, varphi(epsilon))`` pairs, the smallest ``varphi`` for each.
    epsilon_L, varphi_L : MaxResult
        The Lipschitz pair of (16) (module docstring).
    max_abs_delta_n : MaxResult
        ``max |Delta_n|`` (``varphi(0)``).
    z_box : ndarray, shape (n - 1, 2)
        The box of ``z_2..z_n`` and ``z_hat_2..z_hat_n`` over which ``epsilon_L`` is taken.
    region : Region
    rho : int
    """

    alpha: MaxResult
    varphi: tuple
    epsilon_L: MaxResult
    varphi_L: MaxResult
    max_abs_delta_n: MaxResult
    z_box: np.ndarray
    region: Region
    rho: int

    def pairs(self) -> list[tuple[float, float]]:
        """Every ``(epsilon, varphi)`` pair, the Lipschitz one last."""
        return ([(float(e), float(r.value)) for e, r in self.varphi]
                + [(float(self.epsilon_L.value), float(self.varphi_L.value))])

    def as_dict(self) -> dict:
        return {"alpha": self.alpha.as_dict(),
                "varphi_of_epsilon": [{"epsilon": float(e), **r.as_dict()}
                                      for e, r in self.varphi],
                "epsilon_L": self.epsilon_L.as_dict(), "varphi_L": self.varphi_L.as_dict(),
                "max_abs_delta_n": self.max_abs_delta_n.as_dict(),
                "z_box": self.z_box.tolist(), "region": self.region.as_dict(),
                "rho": self.rho}


def uncertainty_bounds(model, true, nominal, region: Region, *, epsilons=None,
                       n_samples: int = 40_000, n_starts: int = 8,
                       seed: int = 0) -> UncertaintyBounds:
    """Compute ``alpha`` (15), ``varphi(epsilon)`` and the Lipschitz pair of (16).

    Parameters
    ----------
    model : AffineModel
    true, nominal : mapping parameter -> float
    region : Region
    epsilons : sequence of float, optional
        The ``epsilon`` at which ``varphi(epsilon)`` is computed (default: 0 and 1/8, 1/4,
        1/2, 1 times ``epsilon_L``).
    n_samples, n_starts, seed
        Passed to :func:`~adaptctl.design.maxima.maximize_abs` for each maximum.

    Returns
    -------
    UncertaintyBounds
    """
    n, rho = model.n, model.relative_degree
    um, uh = 0.5 * (region.u_lo + region.u_hi), 0.5 * (region.u_hi - region.u_lo)
    lo = np.concatenate([region.z_lo, region.e_lo])
    hi = np.concatenate([region.z_hi, region.e_hi])
    kw = dict(n_samples=n_samples, n_starts=n_starts, seed=seed)
    P1 = np.eye(1)
    ph = _pv(model, nominal)

    def dl(E, W):
        return delta(model, true, nominal, W[:, :n], W[:, n:], um + uh * E[:, 0])

    def f_alpha(E, W):
        if rho >= n:
            return np.zeros(E.shape[0])
        return np.linalg.norm(dl(E, W)[:, rho - 1:n - 1], axis=1)

    alpha = maximize_abs(f_alpha, P1, 1.0, lo, hi, **kw)[0]
    dmax = maximize_abs(lambda E, W: dl(E, W)[:, n - 1], P1, 1.0, lo, hi, **kw)[0]

    # the Lipschitz pair: Delta_n at z_hat = z, and the slope of psi_hat_on over the hull
    # of z and z_hat = z - z~
    zb = np.column_stack([np.minimum(region.z_lo[1:], region.z_lo[1:] - region.e_hi),
                          np.maximum(region.z_hi[1:], region.z_hi[1:] - region.e_lo)])
    grad = _functions(model)[2]

    def f_grad(E, W):
        g = _cols(grad(*W.T, um + uh * E[:, 0], *ph), E.shape[0])
        return np.linalg.norm(g, axis=1)

    eps_L = maximize_abs(f_grad, P1, 1.0, np.r_[region.z_lo[0], zb[:, 0]],
                         np.r_[region.z_hi[0], zb[:, 1]], **kw)[0]
    def f_matched(E, W):  # Delta_n with z_hat = z (z~ = 0)
        return dl(E, np.column_stack([W, np.zeros((len(W), n - 1))]))[:, n - 1]

    phi_L = maximize_abs(f_matched, P1, 1.0, region.z_lo, region.z_hi, **kw)[0]

    if epsilons is None:
        epsilons = [0.0] + [c * float(eps_L.value) for c in (0.125, 0.25, 0.5, 1.0)]
    curve = []
    for eps in epsilons:
        if eps == 0.0:
            curve.append((0.0, dmax))
            continue

        def f_phi(E, W, eps=float(eps)):
            d = np.abs(dl(E, W)[:, n - 1]) - eps * np.linalg.norm(W[:, n:], axis=1)
            return np.maximum(d, 0.0)

        curve.append((float(eps), maximize_abs(f_phi, P1, 1.0, lo, hi, **kw)[0]))
    return UncertaintyBounds(alpha=alpha, varphi=tuple(curve), epsilon_L=eps_L,
                             varphi_L=phi_L, max_abs_delta_n=dmax, z_box=zb, region=region,
                             rho=rho)


def delta_along_run(model, true, nominal, res) -> dict:
    """``Delta`` and ``||z~|| = ||T(x) - T_hat(x_hat)||`` along a run: values the bounds
    must cover.

    Returns
    -------
    dict
        ``alpha_run`` (max of the (15) norm), ``max_abs_delta_n``, ``max_distance``,
        ``max_abs_z_tilde`` (per component ``z~_2..z~_n``) and the arrays ``delta``
        (N, n) and ``distance`` (N,).
    """
    n, rho = model.n, model.relative_degree
    Z, E, u = _run_arrays(res, model, true)
    D = delta(model, true, nominal, Z, E, u)
    d = np.linalg.norm(E, axis=1)
    a = np.linalg.norm(D[:, rho - 1:n - 1], axis=1) if rho < n else np.zeros(len(u))
    return {"alpha_run": float(a.max()), "max_abs_delta_n": float(np.abs(D[:, -1]).max()),
            "max_distance": float(d.max()), "max_abs_z_tilde": np.abs(E).max(0).tolist(),
            "delta": D, "distance": d}


def perturbation_check(Theta, alpha: float, pairs, theta_1: float | None = None) -> dict:
    """What (15)-(16) imply on the sliding surface (module docstring; Khalil Lemma 9.2).

    Parameters
    ----------
    Theta : sequence of float, shape (n,)
        The gains (23); ``D`` of (22) is built from them.
    alpha : float
    pairs : sequence of (epsilon, varphi)
    theta_1 : float, optional
        Default ``Theta[0]``.

    Returns
    -------
    dict
        ``lambda_max_P``, ``lambda_min_P``, ``epsilon_star = 1/(2 lambda_max(P))`` and per
        pair ``epsilon``, ``varphi``, ``epsilon_ok`` (``epsilon < epsilon_star``), ``bound``
        (the ultimate bound ``b`` on ``|z~_2|``, ``inf`` when ``epsilon`` is too large) and
        ``sliding_ok`` (``theta_1 > b``).
    """
    import scipy.linalg

    from adaptctl.design.sliding import equivalent_matrix

    D = equivalent_matrix(Theta)
    P = scipy.linalg.solve_continuous_lyapunov(D.T, -np.eye(D.shape[0]))
    lam = np.linalg.eigvalsh(0.5 * (P + P.T))
    lm, lM = float(lam[0]), float(lam[-1])
    th1 = float(Theta[0] if theta_1 is None else theta_1)
    out = {"lambda_max_P": lM, "lambda_min_P": lm, "epsilon_star": 1.0 / (2.0 * lM),
           "theta_1": th1, "pairs": []}
    for eps, phi in pairs:
        k = 1.0 - 2.0 * lM * eps
        b = 2.0 * lM * (alpha + phi) / k * np.sqrt(lM / lm) if k > 0 else float("inf")
        out["pairs"].append({"epsilon": float(eps), "varphi": float(phi), "epsilon_ok": k > 0,
                             "bound": float(b), "sliding_ok": bool(th1 > b)})
    return out
