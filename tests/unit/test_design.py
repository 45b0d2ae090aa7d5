"""Design helpers against independent facts: closed forms, scipy, the lecture's numbers."""

import numpy as np
import pytest
import scipy.signal

from adaptctl.design import (
    Box,
    c1_box,
    c2_box,
    chain_matrices,
    check_gain_nonvanishing,
    gain_for_polynomial,
    is_hurwitz,
    lyapunov_P,
    observer_poles,
)
from adaptctl.errors import DesignError


@pytest.mark.parametrize("coeffs,expected", [([1, 1], True), ([3, 3, 1], True), ([2, 4, 3], True),
                                             ([-1, 1], False), ([0, 1], False), ([1, 0], False),
                                             ([1, 2, 3], False)])
def test_is_hurwitz(coeffs, expected):
    # s^3 + s^2 + 2s + 3: Routh 1*2 < 3 -> unstable
    assert is_hurwitz(coeffs) is expected


def test_gain_matches_scipy_place_poles_on_distinct_poles():
    poles = np.array([-1.0, -2.0, -3.0])
    coeffs = np.poly(poles)[1:]
    A, b, _ = chain_matrices(3)
    K = gain_for_polynomial(coeffs)
    K_sp = scipy.signal.place_poles(A, b[:, None], poles).gain_matrix.ravel()
    assert np.allclose(K, K_sp)


def test_ex2_gain_eigenvalues():
    # spec Part C item 14: K = [2, 4, 3] places A - bK at -1, -1 +- j
    K = gain_for_polynomial([3, 4, 2])
    assert np.allclose(K, [2, 4, 3])
    A, b, _ = chain_matrices(3)
    ev = np.linalg.eigvals(A - np.outer(b, K))
    for want in (-1, -1 + 1j, -1 - 1j):
        assert np.min(np.abs(ev - want)) < 1e-9


def test_non_hurwitz_is_refused_with_roots_in_message():
    with pytest.raises(DesignError, match="not Hurwitz"):
        gain_for_polynomial([-1.0, 2.0])


def test_ex2_lyapunov_P_matches_spec_fractions():
    # spec A.11 / Part C item 15
    A, b, _ = chain_matrices(3)
    Am = A - np.outer(b, [2, 4, 3])
    P = lyapunov_P(Am, np.eye(3))
    expected = np.array([[39 / 20, 7 / 5, 1 / 4], [7 / 5, 99 / 40, 19 / 40], [1 / 4, 19 / 40, 13 / 40]])
    assert np.allclose(P, expected, atol=1e-12)


@pytest.mark.parametrize("alpha,eps", [((1, 1), 0.01), ((2, 4, 3), 0.01), ((3, 3, 1), 0.05),
                                       ((4, 6, 4, 1), 0.002)])
def test_observer_poles_are_roots_over_eps(alpha, eps):
    # compare characteristic polynomials: repeated roots (e.g. (s+1)^4) are ill-conditioned
    # as points, their symmetric functions are not
    got = np.poly(observer_poles(alpha, eps)).real
    n = len(alpha)
    want = np.poly(np.roots([1, *alpha]) / eps).real
    assert np.allclose(got, want, rtol=1e-8)
    assert np.allclose(got[1:], np.asarray(alpha) / eps ** np.arange(1, n + 1), rtol=1e-8)


def test_box_sets_and_constants_ex1():
    omega = Box((-1.9, 1.1), (1.9, 2.9), ("a", "c"))
    od = omega.enlarged(0.1)
    assert np.allclose(od.lo, (-2, 1)) and np.allclose(od.hi, (2, 3))
    P = np.array([[1.7, 0.5], [0.5, 1.0]])
    assert c1_box(P, [1, 1]) == pytest.approx(3.7)  # 7.4 alpha, slide 30
    assert c2_box(omega, 0.1, 10.0) == pytest.approx(0.941)  # 9.41 / gamma
    assert check_gain_nonvanishing(0.0, (0.0, 1.0), od) == pytest.approx(1.0)


def test_ex2_c2():
    assert c2_box(Box((0.0,), (2.0,)), 0.1, 10.0) == pytest.approx(0.2205)  # spec C.16


def test_vanishing_gain_names_corner():
    box = Box((-2.0, -0.5), (2.0, 3.0), ("a", "c"))
    with pytest.raises(DesignError, match=r"corner \(a=.*c=-0.5\)"):
        check_gain_nonvanishing(0.0, (0.0, 1.0), box)


def test_box_errors():
    with pytest.raises(DesignError):
        Box((1.0,), (0.0,))
    with pytest.raises(DesignError):
        Box((0.0,), (1.0,)).enlarged(0.0)
    with pytest.raises(DesignError, match="a = 5"):
        Box((0.0,), (1.0,), ("a",)).check_contains([5.0], "theta")
