"""A state-dependent high-frequency gain (Khalil, Lecture 4, slide 7) and the ellipsoidal
Omega of the design (Pomet and Praly, 1992).

Independent facts: psi and phi transcribed by hand from slides 10-11 at one point; the
closed forms over an ellipsoid (support function, c2) against dense samples of the set;
the gain's extremes over E1 x Y_R x Omega_delta against their closed form for
``g = c (1 + 0.5 cos(y)^2)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptctl.components import CertaintyEquivalenceController
from adaptctl.components.evaluate import controller_values, gain_values
from adaptctl.design import Box, Ellipsoid, c2_ellipsoid
from adaptctl.design.gain import gain_range
from adaptctl.errors import DesignError, ParameterError
from adaptctl.symbolic import SymbolicIOModel

P = np.array([[1.125, 0.125], [0.125, 0.15625]])  # K = (4, 4), Q = I
K = (4.0, 4.0)
E_ELL = ((0.0625, -0.05), (-0.05, 1.2345679))


@pytest.fixture(scope="module")
def model():
    # y'' = -b y' - a sin y + c (1 + 0.5 cos(y)^2) u, b = 0.5 known
    return SymbolicIOModel(2, 0, f0="-b*dy", f={"a": "-sin(y)", "c": "0"}, g0=0.0,
                           g={"c": "1 + 0.5*cos(y)**2"}, params={"b": 0.5})


def test_psi_and_phi_with_a_state_dependent_gain_match_a_hand_computation(model):
    io = model.io_model
    assert model.state_dependent_gain and io.state_dependent_gain
    ctrl = CertaintyEquivalenceController(io, K=K, P=P, S=30.0, S_phi=(1.0, 2.0))
    e, YR, th = np.array([0.3, -0.2]), np.array([0.4, 1.1, -0.7]), np.array([9.0, 1.7])
    y, dy = e + YR[:2]
    # slides 10-11, by hand
    gain = th[1] * (1.0 + 0.5 * math.cos(y) ** 2)
    num = -(K[0] * e[0] + K[1] * e[1]) + YR[2] - (-0.5 * dy) - th[0] * (-math.sin(y))
    psi = num / gain
    pbe = 2.0 * (P[0, 1] * e[0] + P[1, 1] * e[1])       # 2 e'Pb, b = (0, 1)
    phi = pbe * np.array([-math.sin(y), 0.0 + (1.0 + 0.5 * math.cos(y) ** 2) * psi])
    got = ctrl.evaluate(e, YR, th)
    assert got["psi"] == pytest.approx(psi, rel=1e-13)
    assert got["psi_s"] == pytest.approx(max(-30.0, min(30.0, psi)), rel=1e-13)
    np.testing.assert_allclose(got["phi"], phi, rtol=1e-13)
    np.testing.assert_allclose(got["phi_s"], np.clip(phi, [-1, -2], [1, 2]), rtol=1e-13)
    # the batch the design evaluates its maxima with, and the gain kernel itself
    out = controller_values(ctrl, e[None], np.zeros((1, 0)), YR[None], th[None])[0]
    np.testing.assert_allclose(out[[0, 2, 3]], [psi, *phi], rtol=1e-13)
    np.testing.assert_allclose(gain_values(io, [[y, dy]])[0],
                               [0.0, 0.0, 1.0 + 0.5 * math.cos(y) ** 2], rtol=1e-15)
    # the symbolic psi of controller_expressions agrees
    ex = model.controller_expressions(K, 2 * P @ np.array([0.0, 1.0]))
    sub = dict(zip(ex["e"], e)) | dict(zip(ex["yr"], YR)) | dict(zip(ex["theta_hat"], th))
    sub |= {s: 0.5 for s in model.param_symbols}
    assert float(ex["psi"].xreplace(sub)) == pytest.approx(psi, rel=1e-12)
    # no g0, g constants among the controller's parameters: they are signals now
    assert "g0" not in ctrl.param_names and "S.c" in ctrl.param_names


def test_constant_gains_written_as_text_keep_the_constant_model():
    mdl = SymbolicIOModel(2, 0, f0="0", f={"a": "-sin(y)", "c": "0"}, g0="0", g={"c": "2*1"})
    assert not mdl.state_dependent_gain and mdl.g0 == 0.0 and mdl.g == (0.0, 2.0)
    io = mdl.io_model
    assert io.gain is None and io.g == (0.0, 2.0)
    ctrl = CertaintyEquivalenceController(io, K=K, P=P)
    assert ctrl.param_names[4:7] == ("g0", "g.a", "g.c")


def test_a_gain_made_of_named_constants_is_a_constant_not_state_dependent():
    # "b" with params = {b = 2} has no signal in it (review of issue 30's work: it was
    # taken for a state-dependent gain, and m > 0 was refused with a wrong message)
    mdl = SymbolicIOModel(2, 1, f0="0", f={"c": "0"}, g0="b", g={"c": "2*b"},
                          params={"b": 2.0})
    assert not mdl.state_dependent_gain and mdl.g0 == 2.0 and mdl.g == (4.0,)


def test_a_state_dependent_gain_with_input_derivatives_is_refused():
    with pytest.raises(ParameterError, match="needs m = 0"):
        SymbolicIOModel(2, 1, f0="0", f={"c": "0"}, g={"c": "1 + y**2"})


def test_gain_range_over_the_sets_is_its_closed_form(model):
    # g0 + theta'g = c (1 + 0.5 cos(y)^2); over the ellipse c ranges over
    # 2 -+ sqrt(1.1 (E^-1)_22), and over E1 x Y_R |y| reaches past pi/2 and through 0
    od = Ellipsoid((10.0, 2.0), E_ELL, ("a", "c")).enlarged(0.1)
    r = math.sqrt(1.1 * np.linalg.inv(np.array(E_ELL))[1, 1])
    yb = [1.2, 1.72, 1.8]
    gr = gain_range(model.io_model, P, 0.6179, yb, od, n_samples=20_000)
    assert gr.lo == pytest.approx(2.0 - r, rel=1e-7)
    assert gr.hi == pytest.approx(1.5 * (2.0 + r), rel=1e-7)
    assert gr.g_min == gr.lo
    assert abs(math.cos(gr.at_lo["X"][0])) < 1e-3
    for at, val in ((gr.at_lo, gr.lo), (gr.at_hi, gr.hi)):  # the points are where they are
        assert od.value(at["theta"]) == pytest.approx(1.1, rel=1e-12)
        G = gain_values(model.io_model, [at["X"]])[0]
        assert G[0] + G[1:] @ at["theta"] == pytest.approx(val, rel=1e-12)
    # a box: the vertices in theta
    box = Box((6.0, 1.1), (14.0, 2.9), ("a", "c")).enlarged(0.1)
    gb = gain_range(model.io_model, P, 0.6179, yb, box, n_samples=20_000)
    assert gb.lo == pytest.approx(1.0, rel=1e-7) and gb.hi == pytest.approx(1.5 * 3.0, rel=1e-7)


def test_a_gain_that_crosses_zero_over_the_sets_is_refused_naming_the_points():
    mdl = SymbolicIOModel(2, 0, f0="0", f={"c": "0"}, g={"c": "cos(y)"})
    box = Box((1.0,), (3.0,), ("c",)).enlarged(0.1)
    with pytest.raises(DesignError) as err:
        gain_range(mdl.io_model, P, 0.6179, [1.2, 1.72, 1.8], box, n_samples=5_000)
    msg = err.value.message
    assert "changes sign" in msg and "E1 x Y_R x Omega_delta" in msg
    assert "X = (y = " in msg and "theta = (c = " in msg


def test_the_ellipsoid_closed_forms_against_samples():
    ell = Ellipsoid((10.0, 2.0), E_ELL, ("a", "c"))
    od = ell.enlarged(0.1)
    rng = np.random.default_rng(3)
    TH = od.from_cube(rng.uniform(-1, 1, (50_000, 2)))
    d = TH - np.array(ell.center)
    q = np.einsum("ij,jk,ik->i", d, np.array(E_ELL), d)
    assert q.max() <= 1.1 * (1 + 1e-12) and q.max() > 1.1 * (1 - 1e-6)  # onto the edge
    v = np.array([0.3, -2.0])
    lo, hi = od.support(v)
    assert lo <= (TH @ v).min() and (TH @ v).max() <= hi
    assert (TH @ v).max() == pytest.approx(hi, rel=1e-4)
    assert od.value(od.argmin(v)) == pytest.approx(1.1) and od.argmin(v) @ v == pytest.approx(lo)
    box = od.bounding_box()
    assert np.all(TH.min(axis=0) >= np.array(box.lo) - 1e-12)
    np.testing.assert_allclose(TH.min(axis=0), box.lo, atol=2e-3)
    # c2 of slide 14: max of 1/2 |theta_hat - theta|^2_(Gamma^-1), theta in Omega
    gam = np.array([200.0, 20.0])
    c2 = c2_ellipsoid(ell, 0.1, gam)
    A = ell.from_cube(rng.uniform(-1, 1, (600, 2)))
    B = od.from_cube(rng.uniform(-1, 1, (600, 2)))
    D = A[:, None, :] - B[None, :, :]
    sampled = (0.5 * np.einsum("ijk,k->ij", D ** 2, 1 / gam)).max()
    assert sampled <= c2 * (1 + 1e-12) and sampled > 0.97 * c2


@pytest.mark.parametrize("E, what", [(((1.0, 0.5), (0.4, 1.0)), "symmetric"),
                                     (((1.0, 2.0), (2.0, 1.0)), "positive definite"),
                                     (((1.0,),), "2 x 2")])
def test_a_bad_ellipsoid_is_refused(E, what):
    with pytest.raises(DesignError, match=what):
        Ellipsoid((0.0, 0.0), E, ("a", "c"))


def test_a_constant_gain_is_checked_over_the_ellipsoid_not_its_box():
    # g0 + theta'g = a + c on an ellipse elongated along (1, -1): 2 -+ 0.5 sqrt(2 (1 + delta))
    # keeps one sign, while the bounding box's corner (-1.25, -1.25) gives -2.5
    from adaptctl.components.convex_projection import EllipsoidProjectionLaw

    R = np.array([[1.0, 1.0], [-1.0, 1.0]]) / math.sqrt(2.0)   # columns: the axes
    E = R @ np.diag([1 / 9.0, 4.0]) @ R.T
    law = EllipsoidProjectionLaw((1.0, 1.0), E, 0.1, 1.0, (1.0, 1.0), ("a", "c"))
    mdl = SymbolicIOModel(2, 0, f0="0", f={"a": "0", "c": "0"}, g0=0.0, g={"a": 1.0, "c": 1.0})
    gr = gain_range(mdl.io_model, None, 1.0, np.zeros(3), law.ellipsoid)
    half = 0.5 * math.sqrt(2.0 * 1.1)
    assert (gr.lo, gr.hi) == (pytest.approx(2 - half, rel=1e-12), pytest.approx(2 + half, rel=1e-12))
    with pytest.raises(DesignError, match="vanishes on Omega_delta"):
        mdl.io_model.check_gain(law.omega_delta)
