"""The robust modifications of the approximation law (components/approx_law.py): each
against its formula written out here (Ioannou and Sun 1996, 8.5; Farrell and Polycarpou
2006, ch. 5), combined with the projection; and the projection alone is unchanged."""

import numpy as np
import pytest

from adaptctl.components.approx_law import ApproximationLaw
from adaptctl.errors import ParameterError

LO = np.array([-1.0, -2.0, 0.5])
HI = np.array([1.0, 2.0, 2.0])
C = 0.5 * (LO + HI)
G = np.array([5.0, 5.0, 0.5])  # gamma for the F weights, gamma_g for the G weight


def law(**kw):
    return ApproximationLaw((0.0, 0.0, 1.0), tuple(LO), tuple(HI), gamma=5.0, gamma_g=0.5,
                            delta_f=0.1, delta_g=0.05, **kw)


def proj(th, tau):
    """The projection of slide 13, component-wise (margins 0.1, 0.1, 0.05)."""
    d = np.array([0.1, 0.1, 0.05])
    f = np.ones_like(th)
    up = (th > HI) & (tau > 0)
    dn = (th < LO) & (tau < 0)
    f[up] = 1 + (HI - th)[up] / d[up]
    f[dn] = 1 + (th - LO)[dn] / d[dn]
    return f * tau


PHI = np.array([0.3, -0.7])
U = 2.5
TH = np.array([0.4, -2.05, 1.7])  # the second outside [lo, hi]: the projection acts


@pytest.mark.parametrize("s", [0.02, -0.03, 4e-4])
def test_each_modification_is_its_formula_under_the_projection(s):
    psi = np.r_[PHI, U]
    tau = 2 * G * s * psi
    want = {
        "projection": tau,
        "sigma": tau - G * 0.3 * (TH - C),
        "emod": tau - G * 2.0 * 2 * abs(s) * (TH - C),
        "deadzone": 2 * G * (np.sign(s) * max(abs(s) - 1e-3, 0.0)) * psi,
    }
    for mode, raw in want.items():
        got = law(robust=mode, sigma=0.3, nu=2.0, s0=1e-3).dynamics(TH, PHI, U, s)
        np.testing.assert_allclose(got, proj(TH, raw), rtol=1e-13, atol=1e-15, err_msg=mode)


def test_the_projection_alone_ignores_the_robust_gains():
    a = law().dynamics(TH, PHI, U, 0.02)
    b = law(sigma=3.0, nu=5.0, s0=1.0).dynamics(TH, PHI, U, 0.02)
    assert np.array_equal(a, b)


def test_inside_the_dead_zone_the_weights_stop():
    assert not np.any(law(robust="deadzone", s0=0.1).dynamics(TH, PHI, U, 0.05))


def test_leakage_pulls_towards_the_centre_without_error():
    d = law(robust="sigma", sigma=1.0).dynamics(np.array([0.4, -1.0, 1.0]), PHI, U, 0.0)
    assert d[0] < 0 and d[1] > 0 and d[2] > 0  # centres 0, 0, 1.25


@pytest.mark.parametrize("kw", [{"robust": "leak"}, {"sigma": -1.0}, {"s0": float("nan")}])
def test_bad_settings_are_refused(kw):
    with pytest.raises(ParameterError):
        law(**kw)
