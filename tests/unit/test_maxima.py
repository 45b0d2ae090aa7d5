"""Maxima over an ellipsoid x box, each against an independent fact.

Facts: the closed form ``max_{e'Pe<=c} |w'e| = sqrt(c w'P^-1 w)``; the separable maximum of
a linear function over a product set; the spec's Example 1 saturation maxima (A.10 and
Part C items 8-10: 12.06 / 16.47 / 52.54 on ``E1(4.8)``, 9.84 / 9.58 / 30.35 on
``E1(2.4)``); a bump whose maximum is an interior point known by construction.
"""

import json

import numpy as np
import pytest

from adaptctl.design.maxima import MaxResult, ellipsoid_extent, maximize_abs
from adaptctl.errors import DesignError

P_EX1 = np.array([[1.7, 0.5], [0.5, 1.0]])  # spec A.10, alpha = 0.5, omega = 1, zeta = 0.7


def _feasible(r: MaxResult, P, c, lo, hi) -> bool:
    return (r.e @ P @ r.e <= c * (1 + 1e-9)
            and np.all(r.w >= np.asarray(lo) - 1e-12) and np.all(r.w <= np.asarray(hi) + 1e-12))


def _random_spd(rng, n):
    A = rng.standard_normal((n, n))
    return A @ A.T + 0.5 * np.eye(n)


# --------------------------------------------------------------------------- 1. closed form

@pytest.mark.parametrize("w,expected", [([1, 0], 1.819), ([0, 1], 2.372), ([1, 2], 4.382)])
def test_ellipsoid_extent_matches_spec_example1(w, expected):
    # spec Part C item 10: max over E1(4.8) of |e1|, |e2|, |e1 + 2 e2|
    assert abs(ellipsoid_extent(P_EX1, 4.8, w) - expected) < 1e-3


def test_maximize_abs_matches_ellipsoid_extent_on_linear_forms():
    Wf = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 2.0]])  # columns: e1, e2, e1 + 2 e2
    res = maximize_abs(lambda E, W: E @ Wf, P_EX1, 4.8, [], [], n_samples=50_000, n_starts=8)
    assert len(res) == 3
    for j, r in enumerate(res):
        exact = ellipsoid_extent(P_EX1, 4.8, Wf[:, j])
        assert r.value == pytest.approx(exact, rel=1e-6)
        assert r.w.shape == (0,) and r.e.shape == (2,)


# --------------------------------------------------------------------------- 2. separable linear

def test_linear_function_on_product_set():
    # f = a'e + b'w separates: max f = s + sum max(b_i lo_i, b_i hi_i) and
    # min f = -s + sum min(b_i lo_i, b_i hi_i), s = sqrt(c a'P^-1 a); max|f| = max(max f, -min f)
    rng = np.random.default_rng(7)
    P = _random_spd(rng, 4)
    c = 1.3
    a = rng.standard_normal(4)
    b = np.array([0.7, -1.2, 2.0])
    lo, hi = np.array([-0.5, -2.0, 0.4]), np.array([1.5, 1.0, 0.4])  # last one fixed
    s = np.sqrt(c * a @ np.linalg.solve(P, a))
    top = s + np.maximum(b * lo, b * hi).sum()
    bottom = -s + np.minimum(b * lo, b * hi).sum()
    exact = max(top, -bottom)

    (r,) = maximize_abs(lambda E, W: E @ a + W @ b, P, c, lo, hi,
                        n_samples=100_000, n_starts=8, seed=3)
    assert r.value == pytest.approx(exact, rel=1e-7)
    assert r.value >= r.sampled
    assert r.n_agree >= 2
    assert _feasible(r, P, c, lo, hi)
    assert r.w[2] == 0.4


# --------------------------------------------------------------------------- 3. Example 1

def _ex1(E, W):
    # spec A.10: K = [omega^2, 2 zeta omega] = [1, 1.4], alpha = 0.5, omega = 1
    e1, e2 = E.T
    yr_d1, yr_d2, a_hat, c_hat = W.T
    alpha = 0.5
    psi = (-(1.0 * e1 + 1.4 * e2) + yr_d2 + a_hat * (e2 + yr_d1)) / c_hat
    s = e1 + 2.0 * e2
    return np.column_stack([psi, -2 * alpha * s * (e2 + yr_d1), 2 * alpha * s * psi])


EX1_LO, EX1_HI = [-1.5, -1.5, -2.0, 1.0], [1.5, 1.5, 2.0, 3.0]


@pytest.mark.parametrize("c,expected", [(4.8, (12.06, 16.47, 52.54)),
                                        (2.4, (9.84, 9.58, 30.35))])
def test_example1_saturation_maxima(c, expected):
    res = maximize_abs(_ex1, P_EX1, c, EX1_LO, EX1_HI)
    for r, want in zip(res, expected, strict=True):
        assert abs(r.value - want) < 0.006
        assert r.n_agree >= 2
        assert r.value >= r.sampled
        assert _feasible(r, P_EX1, c, EX1_LO, EX1_HI)
        assert "SLSQP" in r.method and str(r.n_samples) in r.method
        json.dumps(r.as_dict())


# --------------------------------------------------------------------------- 4. interior max

def test_interior_maximum_is_found_by_refinement():
    # f = 3 - |e - m|^2 - |w - w0|^2 with m inside the ellipsoid and w0 inside the box:
    # f <= 3 with equality only at (m, w0), and f >= 3 - 3.2 - 0.45 > -3 on the set,
    # so max |f| = 3 exactly, at an interior point of both sets.
    P = np.diag([1.0, 2.0, 0.5])
    c = 1.0
    m = np.array([0.2, -0.1, 0.3])
    lo, hi = [0.0, -0.5], [0.6, 0.2]
    w0 = np.array([0.3, -0.4])
    assert m @ P @ m < c

    def f(E, W):
        return 3.0 - np.sum((E - m) ** 2, axis=1) - np.sum((W - w0) ** 2, axis=1)

    (r,) = maximize_abs(f, P, c, lo, hi, n_samples=50_000, n_starts=8)
    assert r.value == pytest.approx(3.0, abs=1e-9)
    assert r.sampled < r.value  # the samples alone miss the exact point
    np.testing.assert_allclose(r.e, m, atol=1e-4)
    np.testing.assert_allclose(r.w, w0, atol=1e-4)
    assert r.n_agree >= 2


# --------------------------------------------------------------------------- 5. bad input

def _lin(E, W):
    return E[:, 0] + W[:, 0]


@pytest.mark.parametrize("kwargs,match", [
    (dict(P=[[1.0, 2.0], [2.0, 1.0]]), "positive definite"),
    (dict(P=[[1.0, 0.3], [0.0, 1.0]]), "symmetric"),
    (dict(P=[[1.0, 0.0, 0.0]]), "square"),
    (dict(c=0.0), "c of the ellipsoid"),
    (dict(c=-1.0), "c of the ellipsoid"),
    (dict(c=np.inf), "c of the ellipsoid"),
    (dict(lo=[1.0], hi=[0.0]), "lo <= hi"),
    (dict(lo=[0.0, 0.0], hi=[1.0]), "same length"),
    (dict(fun=lambda E, W: np.zeros((E.shape[0], 2, 1))), "shape"),
    (dict(fun=lambda E, W: np.zeros(E.shape[0] - 1)), "shape"),
    (dict(fun=lambda E, W: E[:, :1] / (W[:, :1] - 1.0)), "non-finite"),  # vanishes at w = hi
])
def test_bad_input_raises_design_error(kwargs, match):
    args = dict(fun=_lin, P=np.eye(2), c=1.0, lo=[0.0], hi=[1.0]) | kwargs
    with np.errstate(divide="ignore", invalid="ignore"):
        with pytest.raises(DesignError, match=match):
            maximize_abs(args["fun"], args["P"], args["c"], args["lo"], args["hi"],
                         n_samples=1_000, n_starts=2)


def test_non_finite_message_names_the_point():
    with np.errstate(divide="ignore", invalid="ignore"), \
            pytest.raises(DesignError, match=r"w = \[1\]"):
        maximize_abs(lambda E, W: 1.0 / (W[:, 0] - 1.0), np.eye(2), 1.0, [0.0], [1.0],
                     n_samples=1_000, n_starts=2)


def test_ellipsoid_extent_rejects_non_spd():
    with pytest.raises(DesignError, match="positive definite"):
        ellipsoid_extent([[1.0, 2.0], [2.0, 1.0]], 1.0, [1.0, 0.0])


# --------------------------------------------------------------------------- 6. reproducibility

def test_same_seed_same_result():
    kw = dict(n_samples=20_000, n_starts=4, seed=11, batch=7_000)
    r1 = maximize_abs(_ex1, P_EX1, 4.8, EX1_LO, EX1_HI, **kw)
    r2 = maximize_abs(_ex1, P_EX1, 4.8, EX1_LO, EX1_HI, **kw)
    for a, b in zip(r1, r2, strict=True):
        assert a.as_dict() == b.as_dict()
