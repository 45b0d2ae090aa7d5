"""The approximation-based design (spec A.13; C.25): approximator sizes, ridge and boundary
fits, the Seshagiri-Khalil sets and gains on the pendulum, and the robust-term inequality."""

import itertools
import json

import numpy as np
import pytest
import scipy.linalg
from scipy.stats import qmc

from adaptctl.approx import FAMILIES, BSplines, Domain, GaussianRBF, fit
from adaptctl.approx.fit import fit_points, sample_domain
from adaptctl.design import (
    approximation_setup,
    approximator_for,
    robust_rho,
    robust_term,
    seshagiri_khalil_design,
)
from adaptctl.errors import DesignError, ParameterError


def F(X):
    return -9.81 * np.sin(X[:, 0]) - 0.5 * X[:, 1] - np.tanh(2 * X[:, 1])


def F_PRIOR(X):
    return -(9.81 / 1.1) * np.sin(X[:, 0])


PENDULUM = dict(K=[4, 4], yr_bounds=[[-1, 1], [-1, 1]], e0_box=[(-0.5, 0.5), (-1, 1)],
                g_range=(0.5, 2.0), g_initial=0.689, b=0.1, F_prior=F_PRIOR, n_test=2000)
BOX = Domain((-2.05, -3.8), (2.05, 3.8))


@pytest.fixture(scope="module")
def design():
    return seshagiri_khalil_design(F, 1.0, family="poly", N=28, **PENDULUM)


# --- C.25: the robust term ------------------------------------------------------------------

def _robust_samples(n, seed):
    rng = np.random.default_rng(seed)
    k0 = rng.uniform(0.1, 5.0, n)
    lam = k0 * rng.uniform(0.0, 0.99, n)
    mu = 10.0 ** rng.uniform(-4, 1, n)
    w = rng.normal(0, 1, n) * 10.0 ** rng.uniform(-2, 2, n)
    rho = robust_rho(w, k0)
    z = rng.uniform(-3, 3, n)                        # rho s / (2 mu): both sides of saturation
    s = 2 * mu * z / rho
    return k0, lam, mu, w, rho, s


def test_c25_robust_term_bound_holds_and_is_attained():
    k0, lam, mu, w, rho, s = _robust_samples(400_000, 1)
    v1 = robust_term(s, rho, lam, k0, mu)
    lhs = 2 * s * v1 + 2 * np.abs(s) * (lam * rho + (lam / k0) * np.abs(v1))
    ratio = lhs / (lam * mu)
    assert ratio.max() <= 1 + 1e-12
    assert ratio.max() > 0.99                       # the sup lam mu is attained (|z| = 1/2)


def test_c25_bound_holds_for_every_admissible_error_and_gain():
    k0, lam, mu, w, rho, s = _robust_samples(400_000, 2)
    rng = np.random.default_rng(3)
    n = len(s)
    v1 = robust_term(s, rho, lam, k0, mu)
    d_f = lam * rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 1, n)
    d_g = lam * rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 1, n)
    G_hat = k0 * (1 + rng.exponential(0.05, n))
    v = (w + v1) / G_hat
    delta = d_f + d_g * v
    ratio = 2 * s * (v1 + delta) / (lam * mu)
    assert ratio.max() <= 1 + 1e-12
    # the worst case (delta = sign(s) (lam + lam |v|), G_hat = k0) reaches the bound
    worst = 2 * s * (v1 + np.sign(s) * lam * (1 + (np.abs(w) + np.abs(v1)) / k0)) / (lam * mu)
    assert worst.max() <= 1 + 1e-12 and worst.max() > 0.99


def test_robust_term_formula_at_hand_points():
    # unsaturated: z = rho s/(2 mu) = 0.25 -> v1 = -lam rho z / (1 - lam/k0)
    assert robust_rho(-3.0, 2.0) == pytest.approx(2.5)
    assert robust_term(0.1, 2.5, 0.5, 2.0, 0.5) == pytest.approx(-(0.5 * 2.5 / 0.75) * 0.25)
    # saturated: sign only
    assert robust_term(-10.0, 2.5, 0.5, 2.0, 0.5) == pytest.approx(0.5 * 2.5 / 0.75)
    assert robust_term(np.zeros(3), 1.0, 0.1, 1.0, 1.0).tolist() == [0.0, 0.0, 0.0]


# --- approximator_for -----------------------------------------------------------------------

SIZE_PARAM = {"poly": ("degree", 0), "spline": ("intervals", 1), "rbf": ("centres", 2),
              "fuzzy": ("sets", 2), "mlp": ("neurons", 1), "wavelet": ("levels", 1)}


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("dom", [[(-1, 1)], [(-1, 1), (0, 3)]], ids=["1d", "2d"])
def test_approximator_for_picks_the_closest_size(family, dom):
    name, p0 = SIZE_PARAM[family]
    sizes, p = [], p0
    while not sizes or sizes[-1] < 300:          # brute force: build every size up to 300
        sizes.append(FAMILIES[family](dom, **{name: p}).size)
        p += 1
    for N in range(sizes[0], 250):
        want = min(sizes, key=lambda s: (abs(s - N), -s))
        a = approximator_for(family, dom, N)
        assert type(a) is FAMILIES[family] and a.size == want, (family, N)
    with pytest.raises(ParameterError, match=str(sizes[0])):
        if sizes[0] > 1:
            approximator_for(family, dom, sizes[0] - 1)
        else:
            raise ParameterError(str(sizes[0]))   # poly's smallest size is 1: N >= 1 always


def test_approximator_for_ties_options_and_errors():
    dom = [(-1, 1), (0, 2)]
    assert approximator_for("poly", dom, 8).size == 10        # 6 and 10 tie: the larger
    assert approximator_for("rbf", dom, 12).size == 9         # 9 (3) is closer than 16 (4)
    a = approximator_for("rbf", dom, 25, width=1.5)
    assert a.width == 1.5 and a.centres == 5
    with pytest.raises(ParameterError, match="poly.*spline.*rbf.*mlp.*fuzzy.*wavelet"):
        approximator_for("chebyshev", dom, 10)
    with pytest.raises(ParameterError, match="N = 3 is below.*N = 4"):
        approximator_for("rbf", dom, 3)
    with pytest.raises(ParameterError, match="centres"):
        approximator_for("rbf", dom, 25, centres=4)


# --- fit(): ridge and boundary grid ---------------------------------------------------------

def _f(X):
    return np.exp(-X[:, 0] ** 2) * np.cos(2 * X[:, 1])


def test_fit_without_ridge_is_plain_least_squares_on_halton_points():
    a = BSplines([(-1, 1), (0, 2)], intervals=3)
    r = fit(a, _f, seed=4)
    Xtr = np.array([-1.0, 0.0]) + qmc.Halton(2, seed=4).random(r.n_train) * np.array([2.0, 2.0])
    theta = scipy.linalg.lstsq(a.basis(Xtr), _f(Xtr))[0]
    np.testing.assert_allclose(r.theta, theta, rtol=0, atol=1e-12)
    assert r.n_train == max(4 * a.size, 200) and r.n_test == 2000 and r.alpha == 0.0


def test_fit_ridge_matches_the_regularised_normal_equations():
    a = BSplines([(-1, 1), (0, 2)], intervals=3)
    r = fit(a, _f, seed=4, ridge=1e-3)
    Phi = a.basis(fit_points(a, r.n_train, seed=4, halton=True))
    y = _f(fit_points(a, r.n_train, seed=4, halton=True))
    alpha = 1e-3 * np.trace(Phi.T @ Phi) / a.size
    assert r.alpha == pytest.approx(alpha, rel=1e-12)
    theta = np.linalg.solve(Phi.T @ Phi + alpha * np.eye(a.size), Phi.T @ y)
    np.testing.assert_allclose(r.theta, theta, rtol=0, atol=1e-9)
    assert r.rank == a.size
    with pytest.raises(ParameterError, match="ridge"):
        fit(a, _f, ridge=-1.0)


def test_boundary_grid_adds_the_corners_and_faces_to_both_sets():
    a = BSplines([(-1, 1), (0, 2)], intervals=3)
    r0, r = fit(a, _f), fit(a, _f, boundary_grid=11)
    assert r.n_train == r0.n_train + 121 and r.n_test == r0.n_test + 121
    Xte = fit_points(a, 50, seed=1, halton=False, boundary_grid=11)
    for corner in itertools.product((-1.0, 1.0), (0.0, 2.0)):
        assert np.any(np.all(Xte == corner, axis=1))
    assert np.sum(Xte[:, 0] == -1.0) >= 11                    # a whole face
    a4 = GaussianRBF([(0, 1)] * 4, centres=2)                 # d > 3: ignored
    assert fit(a4, lambda X: X.sum(1), boundary_grid=5).n_train == max(4 * a4.size, 200)
    with pytest.raises(ParameterError, match="boundary_grid"):
        fit(a, _f, boundary_grid=1)


# --- the pendulum design --------------------------------------------------------------------

def test_pendulum_lyapunov_sets_and_box(design):
    P = design.P
    Am = np.array([[0.0, 1.0], [-4.0, -4.0]])
    np.testing.assert_allclose(P @ Am + Am.T @ P, -np.eye(2), atol=1e-12)
    np.testing.assert_allclose(P, scipy.linalg.solve_continuous_lyapunov(Am.T, -np.eye(2)),
                               atol=1e-12)
    np.testing.assert_allclose(design.PB, P @ np.array([0.0, 1.0]), atol=0)
    ev = np.linalg.eigvalsh(P)
    assert design.lmin_P == pytest.approx(ev[0]) and design.k == pytest.approx(1 / ev[-1])
    # c0: the max of e'Pe over a dense grid of E0 is reached at a vertex
    g = np.stack(np.meshgrid(np.linspace(-0.5, 0.5, 101), np.linspace(-1, 1, 101)), -1)
    E = g.reshape(-1, 2)
    assert design.c0 == pytest.approx(np.max(np.einsum("ij,jk,ik->i", E, P, E)), rel=1e-12)
    assert design.c == pytest.approx(2 * design.c0)
    # e_sat: max |e_i| over points of the ellipse e'Pe = c
    t = np.linspace(0, 2 * np.pi, 200_001)
    L = np.linalg.cholesky(P)
    ell = np.sqrt(design.c) * np.linalg.solve(L.T, np.stack([np.cos(t), np.sin(t)]))
    np.testing.assert_allclose(design.e_sat, np.abs(ell).max(axis=1), rtol=1e-8)
    X = design.setup.X
    np.testing.assert_allclose(X.lo, -1 - design.e_sat, atol=1e-12)
    np.testing.assert_allclose(X.hi, 1 + design.e_sat, atol=1e-12)


def test_pendulum_weights_errors_and_gain_set(design):
    s = design.setup
    assert s.N == 28 and s.family == "poly"
    # lam_f against an independent dense grid of X (boundary included)
    g = [np.linspace(lo, hi, 301) for lo, hi in zip(s.X.lo, s.X.hi)]
    Xg = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 2)
    sup = np.abs(s.approximator.evaluate(Xg, s.theta_star) - F(Xg)).max()
    assert 0.95 * s.lam_f <= sup <= 1.05 * s.lam_f
    dev = np.abs(s.theta_star - s.theta_prior).max()
    assert s.r == pytest.approx(1.25 * dev) and s.delta_f == pytest.approx(0.1 * s.r)
    assert np.all(s.theta_lo < s.theta_star) and np.all(s.theta_star < s.theta_hi)
    # the prior's fit is close to -8.92 sin x1 on X
    assert np.abs(s.approximator.evaluate(Xg, s.theta_prior) - F_PRIOR(Xg)).max() < 0.5
    assert (s.g_star, s.lam_g, s.g_initial) == (1.0, 0.0, 0.689)
    assert s.k0 == pytest.approx(0.45) and s.lam == s.lam_f < s.k0


def test_pendulum_inequalities_from_independent_numbers(design):
    s, d = design.setup, design
    lmin_P = np.linalg.eigvalsh(d.P)[0]
    k = 1.0 / np.linalg.eigvalsh(d.P)[-1]
    c2_f = 0.5 * s.N * (2 * s.r + s.delta_f) ** 2
    c2_g = 0.5 * (2.0 - 0.5 + 0.05) ** 2
    theta_term = c2_f / d.gamma + c2_g / d.gamma_g
    robust = s.lam * d.mu / (k * (1 - s.lam / s.k0))
    assert c2_f / d.gamma / s.N == pytest.approx(c2_g / d.gamma_g)   # equal contributions
    assert theta_term + robust == pytest.approx(0.9 * lmin_P * 0.1 ** 2)
    assert d.c > theta_term + robust                                   # slide 59
    assert lmin_P * 0.1 ** 2 > theta_term + robust                     # slide 60
    assert d.c >= d.c0 + theta_term                                    # V(0) <= c
    assert d.theta_term == pytest.approx(theta_term) and d.robust_term == pytest.approx(robust)
    summ = json.loads(json.dumps(d.summary()))
    assert summ["ultimate_bound"] == 0.1 and summ["setup"]["N"] == 28
    assert all(q["holds"] for q in summ["inequalities"].values())


def test_lambda_falls_with_N_for_splines_and_polynomials():
    for family, Ns in [("spline", [16, 36, 100]), ("poly", [10, 28, 66])]:
        lam = [approximation_setup(F, 5.5, family=family, N=N, X=BOX, g_range=(5, 6),
                                   n_test=2000).lam_f for N in Ns]
        assert lam[0] > lam[1] > lam[2], (family, lam)
        assert lam[2] < 0.25 * lam[0]


@pytest.mark.parametrize("family", ["rbf", "fuzzy"])
def test_ridge_bounds_the_weights_of_redundant_frames(family):
    a = approximator_for(family, BOX, 100)
    plain = fit(a, F, boundary_grid=41)
    s = approximation_setup(F, 1.0, family=family, N=100, X=BOX, g_range=(0.5, 2),
                            n_test=2000)
    assert np.abs(plain.theta).max() > 1e5          # the cancelling weights of plain lstsq
    assert np.abs(s.theta_star).max() < 1e3
    assert s.lam_f < 2 * plain.max_error + 0.1      # at a modest price in accuracy


def test_varying_G_gives_midpoint_and_half_range():
    s = approximation_setup(F, lambda X: 1 + 0.2 * np.sin(X[:, 0]), family="poly", N=28,
                            X=BOX, g_range=(0.5, 2), n_test=2000)
    # sin on [-2.05, 2.05] spans [-1, 1] (pi/2 < 2.05): G spans [0.8, 1.2]
    assert s.g_star == pytest.approx(1.0, abs=1e-3) and s.lam_g == pytest.approx(0.2, abs=1e-3)
    assert s.g_initial == 1.25


def test_design_errors():
    with pytest.raises(DesignError, match="lambda = .* is not below k0 = 0.05"):
        seshagiri_khalil_design(F, 1.0, family="poly", N=3, **{**PENDULUM,
                                                                "g_range": (0.1, 2)})
    with pytest.raises(DesignError, match="Theta does not contain the best weights: r = 0.001"):
        seshagiri_khalil_design(F, 1.0, family="poly", N=28, r=1e-3, **PENDULUM)
    with pytest.raises(DesignError, match="does not contain the range of G"):
        approximation_setup(F, 1.0, family="poly", N=28, X=BOX, g_range=(1.5, 2))
    with pytest.raises(DesignError, match="slide 59"):               # b too large for c
        seshagiri_khalil_design(F, 1.0, family="poly", N=28, **{**PENDULUM, "b": 5.0})
    with pytest.raises(DesignError, match="c0"):
        seshagiri_khalil_design(F, 1.0, family="poly", N=28, c=0.5, **PENDULUM)
    with pytest.raises(DesignError, match="Hurwitz"):
        seshagiri_khalil_design(F, 1.0, family="poly", N=28, **{**PENDULUM, "K": [-1, 4]})
    with pytest.raises(ParameterError, match="g_initial"):
        seshagiri_khalil_design(F, 1.0, family="poly", N=28, **{**PENDULUM, "g_initial": 3})


def test_smooth_gains_cap_the_weights_speed_and_report_the_certificate(design):
    """gains="smooth" (issue 29): the F and G weights' linearised speed is capped at
    2 pi weights_hz; mu is the certified one; the inequalities are reported, not raised."""
    from adaptctl.design.approximation import advised_eps

    sm = seshagiri_khalil_design(F, 1.0, family="poly", N=28, gains="smooth",
                                 weights_hz=0.5, yrn_bound=1.0, **PENDULUM)
    assert sm.gamma < design.gamma and sm.gamma_g < design.gamma_g and sm.mu == design.mu
    assert advised_eps(sm)["adaptation_rate"] == pytest.approx(2 * np.pi * 0.5, rel=1e-12)
    # u_scale: sum |K_i| e_sat_i + |y_r''| + max |F_prior fit| over X, divided by g_initial
    phi = sm.setup.approximator.basis(
        sample_domain(sm.setup.approximator, 2000, seed=0, halton=True))
    u = (4 * sm.e_sat.sum() + 1.0 + np.abs(phi @ sm.setup.theta_prior).max()) / 0.689
    assert sm.u_scale == pytest.approx(u, rel=1e-12)
    pb = abs(sm.P[-1, -1])
    assert 2 * sm.gamma_g * u ** 2 * pb == pytest.approx((2 * np.pi * 0.5) ** 2, rel=1e-12)
    theta_term = sm.c2_f / sm.gamma + sm.c2_g / sm.gamma_g
    assert sm.certified_bound == pytest.approx(np.sqrt((theta_term + sm.robust_term)
                                                       / sm.lmin_P), rel=1e-12)
    assert not sm.certified and sm.certified_bound > 0.1
    assert design.certified and design.certified_bound < 0.1
    summ = sm.summary()
    assert summ["gains"] == "smooth" and summ["weights_hz"] == 0.5 and not summ["certified"]
    with pytest.raises(ParameterError):
        seshagiri_khalil_design(F, 1.0, family="poly", N=28, gains="fast", **PENDULUM)
