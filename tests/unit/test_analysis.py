"""Design reports, zero dynamics and excitation (spec A.6, A.7, A.10, A.11; Part C 8-9, 14-20, 23)."""

import numpy as np
import pytest

from adaptctl.analysis import (
    excitation_level,
    khalil_design,
    regressor_along_reference,
    zero_dynamics_bound,
)
from adaptctl.components import LinearReferenceModel, MultiSineCommand, SinusoidReference
from adaptctl.design import Box
from adaptctl.design.maxima import ellipsoid_extent
from adaptctl.errors import DesignError
from adaptctl.models.flexible_joint import flexjoint_model, theta_of
from adaptctl.models.khalil_ex2 import ex2_model
from adaptctl.scenarios import get
from adaptctl.symbolic import SymbolicIOModel

P_EX2 = np.array([[39 / 20, 7 / 5, 1 / 4], [7 / 5, 99 / 40, 19 / 40], [1 / 4, 19 / 40, 13 / 40]])


@pytest.fixture(scope="module")
def ex2_report():
    return get("khalil-ex2").design_report()


@pytest.fixture(scope="module")
def ex1_report():
    return get("khalil-ex1-unknown").design_report()


def test_ex2_design_constants(ex2_report):
    r = ex2_report
    eig = sorted(r["eig(A_m)"], key=lambda z: z.imag)
    assert np.allclose(eig, [-1 - 1j, -1 + 0j, -1 + 1j], atol=1e-9)              # C.14
    assert np.allclose(r["P"], P_EX2, atol=1e-12)                                 # C.15
    assert np.allclose(r["2Pb"], [0.5, 0.95, 0.65])        # 4 e'Pb = e1 + 1.9 e2 + 1.3 e3
    assert r["c2"] == pytest.approx(0.2205, abs=1e-12)                            # C.16
    assert r["c1+c2"] == pytest.approx(2.2205) and r["c1+c2"] < r["c4"] == 2.4    # C.17
    assert np.allclose(r["eig(P)"], [0.2225, 0.8093, 3.7183], atol=1e-4)
    assert r["c0"] == pytest.approx(1 / 3.7183, abs=1e-4)
    assert r["e(0)'Pe(0) [1]"] == pytest.approx(10.48, abs=0.005)                 # C.23
    poles = sorted(np.asarray(r["observer poles"]) * 0.01, key=lambda z: z.imag)
    assert np.allclose(poles, [-0.5 - 1.658j, -1, -0.5 + 1.658j], atol=1e-3)     # C.20


def test_ex2_zero_dynamics_bound_and_saturation_levels(ex2_report):
    r = ex2_report
    zd = r.data["zero_dynamics"]
    assert zd["contracting"] and zd["rate"] == pytest.approx(1.0, abs=1e-6)
    assert zd["forcing_max"] == pytest.approx(12.90, abs=0.005)
    assert zd["x_ext_max"][0] == pytest.approx(3.31, abs=0.005)   # max |y''| on E1 x Y_R
    assert r["z_bound"][0] == pytest.approx(16.2, abs=0.01)       # C.18: exact sup ~ 16.2
    assert r["z_bound"][0] <= 33 and "printed bound is valid" in r.entry("z_bound").note
    assert max(zd["sim_z_max"]) <= r["z_bound"][0]                # the simulation stays inside
    assert r["S"] == pytest.approx(48.7, abs=0.05)                # C.19
    assert r["S_1"] == pytest.approx(7.15, abs=0.005)
    assert "valid bound" in r.entry("S").note and "valid bound" in r.entry("S_1").note


def test_ex1_saturation_maxima_and_the_printed_levels(ex1_report):
    r = ex1_report
    assert r["c1"] == pytest.approx(3.7) and r["c2"] == pytest.approx(0.941)      # C.5, C.6
    assert [r["S"], r["S_1"], r["S_2"]] == pytest.approx([12.06, 16.47, 52.54], abs=0.006)  # C.8
    for k in ("S", "S_1", "S_2"):
        assert "BELOW" in r.entry(k).note
        # the printed levels are the maxima over an ellipsoid about half of E1 (spec: ~2.57)
        assert 2.4 < r[f"c_eff({k})"] < 2.8
    assert np.allclose(r["max_E1|e_i|"], [1.819, 2.372], atol=1e-3)              # C.10
    assert r["max_E1|2e'Pb|"] == pytest.approx(4.382, abs=1e-3)


def test_zero_dynamics_bound_against_a_linear_case():
    # y'' = 2u - 2y' - y + theta y' + u'  =>  zeta = u - y', zeta' = -2 zeta + y - theta y'
    # contracting at rate 2; |zeta| <= max(|zeta(0)|, max|y - theta y'| / 2), |z| <= |zeta| + max|y'|
    mdl = SymbolicIOModel(2, 1, f0="2*u - 2*dy - y", f={"theta": "dy"}, g0=1.0,
                          g={"theta": 0.0}).io_model
    P = np.array([[2.0, 0.5], [0.5, 1.0]])
    c, yb = 1.5, [0.2, 0.3]
    omega = Box((0.5,), (1.5,), ("theta",))
    r = zero_dynamics_bound(mdl, P, c, yb, omega, n_samples=20_000)
    forcing = max(ellipsoid_extent(P, c, [1.0, -th]) + yb[0] + th * yb[1] for th in (0.5, 1.5))
    xext = ellipsoid_extent(P, c, [0.0, 1.0]) + yb[1]
    assert r.rate == pytest.approx(2.0, rel=1e-6)
    assert r.forcing_max == pytest.approx(forcing, rel=1e-6)
    assert r.z_max[0] == pytest.approx(max(xext, forcing / 2) + xext, rel=1e-6)
    assert r.sim_z_max[0] <= r.z_max[0]


def test_unstable_zero_dynamics_are_reported():
    # zeta' = +zeta - y: not minimum phase
    mdl = SymbolicIOModel(2, 1, f0="-u + dy + y", f={"theta": "0"}, g0=1.0).io_model
    r = zero_dynamics_bound(mdl, np.eye(2), 1.0, [0.1, 0.1], Box((0.0,), (1.0,), ("theta",)),
                            n_samples=5_000, n_sim=20, t_sim=5.0)
    assert not r.contracting and np.isinf(r.z_max[0])
    assert r.sim_zeta_max[0] > 10  # grows like e^t
    with pytest.raises(DesignError, match="zero dynamics were not shown bounded"):
        khalil_design(mdl, K=[1.0, 2.0], omega=Box((0.0,), (1.0,), ("theta",)), delta=0.1,
                      gamma=10.0, yr_bounds=[0.1] * 3, c1=0.5, n_samples=5_000)


def test_design_refuses_bad_levels():
    mdl = ex2_model().io_model
    with pytest.raises(DesignError, match="c4 = 2 must exceed c1 \\+ c2"):
        khalil_design(mdl, K=[2, 4, 3], omega=Box((0.0,), (2.0,), ("theta",)), delta=0.1,
                      gamma=10, yr_bounds=[0.1] * 4, c1=2.0, c4=2.0, z_bound=[33])
    with pytest.raises(DesignError, match="not Hurwitz"):
        khalil_design(mdl, K=[2, 4, -3], omega=Box((0.0,), (2.0,), ("theta",)), delta=0.1,
                      gamma=10, yr_bounds=[0.1] * 4, c1=2.0, c4=2.4, z_bound=[33])


@pytest.mark.parametrize("over,msg", [
    ({"E0": [1.0, 1.0, 1.0]}, "E0 must give 2 half-widths"),
    ({"yr_bounds": [1.5, 1.5]}, "yr_bounds must give"),
    ({"gamma": -1.0}, "gamma must be > 0"),
    ({"gamma": [1.0, 2.0, 3.0]}, "one per parameter"),
    ({"Q": np.eye(3)}, "Q must be a finite 2 x 2 matrix"),
    ({"Q": [[1.0, 2.0], [0.0, 1.0]]}, "Q must be symmetric positive definite"),
    ({"P": [[1.0, 0.0], [0.0, -1.0]]}, "P must be symmetric positive definite"),
])
def test_design_refuses_malformed_inputs(over, msg):
    from adaptctl.models.servo import servo_model

    base = dict(K=[1.0, 1.4], omega=Box((-1.9, 1.1), (1.9, 2.9), ("a", "c")), delta=0.1,
                gamma=10.0, yr_bounds=[1.5] * 3, E0=[1.0, 1.0], c4=4.8, n_samples=2000)
    with pytest.raises(DesignError, match=msg):
        khalil_design(servo_model(), **{**base, **over})


def test_ex2_regressor_along_the_reference_is_the_closed_form():
    # spec A.11: y_r = 0.1 sin t gives w_r = 0.02 (sin 2t / 2 + cos 2t), amplitude 0.0224
    t = np.linspace(0, 20, 4001)
    w, _, zbar = regressor_along_reference(ex2_model().io_model, [1.0], SinusoidReference(0.1, 1.0), t)
    assert np.max(np.abs(w[:, 0] - 0.02 * (0.5 * np.sin(2 * t) + np.cos(2 * t)))) < 1e-15
    ex = excitation_level(t, w, window=np.pi)  # one period of w_r
    assert ex.exciting
    assert ex.amplitude[0] == pytest.approx(0.02 * np.sqrt(1.25), rel=1e-9)
    assert ex.level == pytest.approx((0.02**2 * 1.25) / 2, rel=1e-5)   # mean of w_r^2
    # z_bar solves z' = psi(0, z, Y_R, theta) from 0: u = y''' - f0 - theta f1 along y_r
    assert zbar.shape == (t.size, 1) and np.all(np.isfinite(zbar))


def test_flexible_joint_needs_more_than_one_sinusoid():
    # along y_r = A sin(wt) filtered, y_r'''' ~ y_r'', so w_r4 is in the span of w_r1..3
    mdl = flexjoint_model().io_model
    th = list(theta_of(1, 0.5, 0.2, 1, 1).values())
    t = np.linspace(0, 80, 16001)
    lam = 4.0

    def level(amps, freqs):
        ref = LinearReferenceModel((4 * lam, 6 * lam**2, 4 * lam**3, lam**4), lam**4,
                                   MultiSineCommand(amps, freqs))
        w, _, _ = regressor_along_reference(mdl, th, ref, t)
        return excitation_level(t, w, 20.0, t_skip=20.0)

    one = level((1.0,), (1.0,))
    three = level((2.5, 1.0, 0.5), (0.7, 1.7, 3.1))
    assert not one.exciting and one.level < 1e-9 * one.level_max
    assert three.exciting and three.level > 1e-3 * three.level_max


def test_excitation_level_scales_quadratically():
    t = np.linspace(0, 10, 2001)
    w = np.column_stack([np.sin(t), np.cos(3 * t)])
    a = excitation_level(t, w, 2 * np.pi).level
    b = excitation_level(t, 3 * w, 2 * np.pi).level
    assert b == pytest.approx(9 * a, rel=1e-12)
    with pytest.raises(DesignError, match="window"):
        excitation_level(t, w, 20.0)
