"""SymPy models and plants (spec A.1-A.2, A.11, A.12; Part C items 21, 24)."""

import numpy as np
import pytest
import sympy as sp

from adaptctl.components import CertaintyEquivalenceController
from adaptctl.design import Box
from adaptctl.errors import DesignError, ParameterError
from adaptctl.models.flexible_joint import (
    THETA_OF_PHYSICAL,
    flexjoint_model,
    flexjoint_symbolic_plant,
)
from adaptctl.models.khalil_ex2 import ex2_model, ex2_symbolic_plant
from adaptctl.scenarios.khalil_ex1 import design, slide29_phi, slide29_psi
from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant, check_io_form


def test_ex2_third_derivative_identity():
    # slide 37: y''' = (u + y - y'') + 2 theta (y y' + y'^2 + y y'') + u'   (C.21)
    r = check_io_form(ex2_symbolic_plant(), ex2_model(), {"theta": "theta"})
    assert r["symbolic_zero"] is True
    assert r["max_residual"] < 1e-10


def test_ex2_zero_dynamics():
    # slide 37: zeta = z - y'', zeta' = -zeta - [y + 2 theta (y y' + y'^2 + y y'')]   (C.21)
    mdl = ex2_model()
    nf = mdl.normal_form()
    y, dy, d2y = mdl.X
    (u,) = mdl.Z
    (theta,) = mdl.theta
    z1 = nf["zeta"][0]
    assert sp.simplify(nf["definition"][0] - (u - d2y)) == 0
    expected = -z1 - (y + 2 * theta * (y * dy + dy**2 + y * d2y))
    assert sp.simplify(mdl.zero_dynamics() - expected) == 0


def test_flexible_joint_fourth_derivative_identity():
    # slide 8 / spec A.12: residual 0 with theta_i of the physical parameters (C.24)
    r = check_io_form(flexjoint_symbolic_plant(), flexjoint_model(), THETA_OF_PHYSICAL)
    assert r["symbolic_zero"] is True
    assert r["max_residual"] < 1e-9


def test_flexible_joint_wrong_parametrisation_is_detected():
    wrong = dict(THETA_OF_PHYSICAL, theta2="k/I")  # drop k/J
    r = check_io_form(flexjoint_symbolic_plant(), flexjoint_model(), wrong, simplify=False)
    assert r["max_residual"] > 1e-3


def _ex1_symbolic():
    return SymbolicIOModel(2, 0, f0="0", f={"a": "-dy", "c": "0"}, g0=0.0, g={"c": 1.0})


def test_ex1_general_machinery_equals_slide29():
    # psi, phi of Example 1 built from f0 = 0, f = [-y', 0], g = [0, 1] (slide 27) by the
    # general controller equal the hand-written slide-29 formulas to machine precision
    d = design(0.7, 1.0, 0.5)
    ctrl = CertaintyEquivalenceController(_ex1_symbolic().io_model, K=tuple(d["K"]), P=d["P"])
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        e = rng.uniform(-2, 2, 2)
        YR = rng.uniform(-1.5, 1.5, 3)
        th = np.array([rng.uniform(-2, 2), rng.uniform(1, 3)])
        out = ctrl.evaluate(e, YR, th)
        psi = slide29_psi(e, YR[1], YR[2], th[0], th[1])
        phi = slide29_phi(e, YR[1], psi)
        worst = max(worst, abs(out["psi"] - psi) / (1 + abs(psi)),
                    np.max(np.abs(out["phi"] - phi) / (1 + np.abs(phi))))
    assert worst < 1e-13


def test_ex1_symbolic_psi_matches_slide29_symbolically():
    d = design(0.7, 1.0, 0.5)
    ce = _ex1_symbolic().controller_expressions(d["K"], 2 * d["P"] @ np.array([0.0, 1.0]))
    e1, e2 = ce["e"]
    _, yr1, yr2 = ce["yr"]
    ah, ch = ce["theta_hat"]
    slide = (-(e1 + sp.Rational(7, 5) * e2) + yr2 + ah * (e2 + yr1)) / ch
    assert sp.simplify(ce["psi"] - slide) == 0
    assert sp.simplify(ce["phi"][0] - (-(e1 + 2 * e2) * (e2 + yr1))) == 0


def test_printed_kernels_equal_the_expressions():
    mdl = ex2_model()
    f = sp.lambdify(mdl.X + mdl.Z, [mdl.f0] + list(mdl.f))
    rng = np.random.default_rng(0)
    for _ in range(50):
        X, z = rng.normal(size=3), rng.normal(size=1)
        f0, fv = mdl.io_model.evaluate(X, z)
        ref = f(*X, *z)
        assert f0 == pytest.approx(ref[0], rel=1e-14, abs=1e-14)
        assert fv[0] == pytest.approx(ref[1], rel=1e-14, abs=1e-14)


def test_plant_derivatives_equal_finite_differences_of_the_trajectory():
    # y, y', y'' from the Lie derivatives agree with differentiating a simulated output
    from scipy.integrate import solve_ivp

    sp_plant = ex2_symbolic_plant()
    plant = sp_plant.plant(3, 1)
    u_of = lambda t: 0.3 * np.sin(2 * t)  # noqa: E731

    def rhs(t, x):
        dx = np.empty(3)
        plant.rhs(t, x, u_of(t), plant.param_vector(), dx)
        return dx

    sol = solve_ivp(rhs, (0, 1.0), [0.2, -0.1, 0.05], dense_output=True, rtol=1e-12, atol=1e-13)
    t0, h = 0.5, 1e-3
    ys = np.array([sol.sol(t0 + k * h)[0] for k in (-2, -1, 0, 1, 2)])
    d1 = (ys[3] - ys[1]) / (2 * h)
    d2 = (ys[3] - 2 * ys[2] + ys[1]) / h**2
    out = np.empty(3)
    plant.output_derivatives(t0, sol.sol(t0), np.array([u_of(t0)]), plant.param_vector(), out)
    assert out[0] == pytest.approx(ys[2], abs=1e-12)
    assert out[1] == pytest.approx(d1, abs=1e-6)
    assert out[2] == pytest.approx(d2, abs=1e-5)


def test_unknown_symbol_is_refused_with_the_valid_names():
    with pytest.raises(ParameterError, match="unknown symbol.*ydot") as ei:
        SymbolicIOModel(2, 0, f0="ydot", f={"a": "-dy"})
    assert "dy" in ei.value.hint


def test_bad_names_and_syntax():
    with pytest.raises(ParameterError, match="not a valid identifier"):
        SymbolicIOModel(2, 0, f0="0", f={"2a": "dy"})
    with pytest.raises(ParameterError, match="cannot parse"):
        SymbolicIOModel(2, 0, f0="y +* 2", f={"a": "dy"})
    with pytest.raises(ParameterError, match="0 <= m < n"):
        SymbolicIOModel(2, 2, f0="0", f={"a": "dy"})


def test_relative_degree_mismatch_is_refused():
    # y' = u: with n = 2, m = 0 the output's first derivative already contains u
    pl = SymbolicPlant(["x"], ["u"], "x")
    with pytest.raises(DesignError, match="relative degree"):
        pl.output_derivatives(2, 0)


def test_vanishing_high_frequency_gain_is_refused():
    # g0 + theta'g = theta changes sign on Omega_delta = [-1.1, 1.1]   (item 8)
    mdl = SymbolicIOModel(2, 0, f0="0", f={"b": "0"}, g0=0.0, g={"b": 1.0}).io_model
    with pytest.raises(DesignError, match="vanishes on Omega_delta.*b=-1.1"):
        mdl.check_gain(Box((-1.0,), (1.0,), ("b",)).enlarged(0.1))
