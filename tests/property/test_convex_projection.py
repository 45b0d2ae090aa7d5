"""The smooth projection of Pomet and Praly on an ellipsoid (slides 12-13), by Hypothesis.

Independent facts: for theta in Omega and theta_hat in Omega_delta the law never increases
the Lyapunov term, theta~' Gamma^-1 (Proj - Gamma phi) <= 0; on the edge of Omega_delta
its component along grad P is never outward, and a trajectory driven outward stays in
Omega_delta (scipy's solve_ivp on the law's own vector field); on the edge of Omega it is
Gamma phi (continuity).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from adaptctl.components.convex_projection import EllipsoidProjectionLaw
from adaptctl.errors import ParameterError

E = np.array([[1.0 / 0.8**2, 0.3], [0.3, 1.0 / 0.5**2]])
LAW = EllipsoidProjectionLaw(center=(0.5, 2.0), E=E, delta=0.2, gamma=(10.0, 4.0),
                             theta0=(0.5, 2.0), names=("a", "c"))
G = np.asarray(LAW.gamma)
fin = st.floats(-1e3, 1e3, allow_nan=False)


def _point(u, v, level):
    """A point of {P <= level} from two numbers in [0, 1) (a direction and a radius)."""
    ang, rad = 2 * np.pi * u, np.sqrt(v)
    d = np.array([np.cos(ang), np.sin(ang)])
    s = np.sqrt((1.0 + level) / (d @ E @ d)) * rad
    return np.asarray(LAW.center) + s * d


unit = st.floats(0.0, 0.999)


@given(u1=unit, v1=unit, u2=unit, v2=unit, phi=st.tuples(fin, fin))
def test_the_law_never_increases_V(u1, v1, u2, v2, phi):
    theta = _point(u1, v1, 0.0)          # in Omega
    theta_hat = _point(u2, v2, LAW.delta)  # in Omega_delta
    pr = LAW.dynamics(theta_hat, phi)
    val = (theta_hat - theta) @ ((pr - G * np.asarray(phi)) / G)
    assert val <= 1e-9 * (1 + np.abs(phi).max())


@given(u=unit, phi=st.tuples(fin, fin))
def test_on_the_edge_of_omega_delta_it_never_points_out(u, phi):
    theta_hat = _point(u, 0.999999999, LAW.delta)  # on the edge, to rounding
    grad = 2 * E @ (theta_hat - np.asarray(LAW.center))
    assert grad @ LAW.dynamics(theta_hat, phi) <= 1e-6 * (1 + np.abs(phi).max()) * np.abs(
        grad).max()


@given(u=unit, phi=st.tuples(fin, fin))
def test_on_the_edge_of_omega_it_is_gamma_phi(u, phi):
    theta_hat = _point(u, 0.999999999, 0.0)
    assert np.allclose(LAW.dynamics(theta_hat, phi), G * np.asarray(phi), rtol=1e-6,
                       atol=1e-6 * (1 + np.abs(phi).max()))


@settings(max_examples=6, deadline=None)
@given(ang=st.floats(0, 2 * np.pi), strength=st.floats(1.0, 100.0))
def test_a_trajectory_pushed_out_stays_in_omega_delta(ang, strength):
    push = strength * np.array([np.cos(ang), np.sin(ang)])

    def rhs(t, th):
        return LAW.dynamics(th, push * (1 + 0.5 * np.sin(3 * t)))

    sol = solve_ivp(rhs, (0.0, 2.0), LAW.theta0, rtol=1e-9, atol=1e-12, max_step=0.02)
    P = np.array([LAW.P(th) for th in sol.y.T])
    assert P.max() <= LAW.delta + 1e-6
    assert P[-1] > 0  # it did leave Omega: the test pushes hard enough


def test_bad_sets_are_refused_and_the_bounding_box_holds_omega_delta():
    with pytest.raises(ParameterError, match="positive definite"):
        EllipsoidProjectionLaw((0.0, 0.0), ((1.0, 0.0), (0.0, -1.0)), 0.1, 1.0, (0.0, 0.0),
                               ("a", "b"))
    with pytest.raises(ParameterError, match="must lie in Omega"):
        EllipsoidProjectionLaw((0.0, 0.0), np.eye(2), 0.1, 1.0, (2.0, 0.0), ("a", "b"))
    box = LAW.bounding_box()
    for u in np.linspace(0, 1, 50, endpoint=False):
        p = _point(u, 0.999999, LAW.delta)
        assert np.all(p >= np.asarray(box.lo) - 1e-9) and np.all(p <= np.asarray(box.hi) + 1e-9)


def test_the_ellipsoid_law_in_example_1s_loop():
    # any component in any assembly: Example 1's loop with the box law replaced, at the
    # engine level (the Khalil design itself is computed over boxes, the module docstring)
    from adaptctl.scenarios import get
    from adaptctl.sim import ClosedLoop, simulate

    setup, _ = get("khalil-ex1-unknown").build({"T": "20"})
    eng = setup.loop.engine
    # Omega: the ellipse inscribed in the box [-1.9, 1.9] x [1.1, 2.9]
    law = EllipsoidProjectionLaw(center=(0.0, 2.0), E=np.diag([1 / 1.9**2, 1 / 0.9**2]),
                                 delta=0.1, gamma=10.0, theta0=(0.0, 1.2), names=("a", "c"))
    comps = tuple(law if c.name == "law" else c for c in eng.components)
    loop = ClosedLoop(comps, feedback=eng.feedback, context=eng.context, record=eng.record)
    r = simulate(loop, 20.0, dt_save=1e-3, method="rodas5p", rtol=1e-8, atol=1e-10)
    assert r.ok
    th = np.column_stack([r.state("theta_hat.a"), r.state("theta_hat.c")])
    P = np.array([law.P(x) for x in th])
    assert P.max() <= law.delta + 1e-6 and P.max() > 0  # it used the layer, never left it
    assert np.abs(r.signal("y") - r.signal("yr"))[r.t > 15].max() < 0.05


def test_the_ellipsoid_law_fills_a_khalil_scenarios_adaptation_slot():
    from adaptctl.scenarios import get

    sc = get("khalil-ex1-unknown")
    law = EllipsoidProjectionLaw(center=(0.0, 2.0), E=np.diag([1 / 1.9**2, 1 / 0.9**2]),
                                 delta=0.1, gamma=10.0, theta0=(0.0, 1.2), names=("a", "c"))
    setup, _ = sc.build({"T": "10"}, adaptation=law)
    r = sc.simulate(setup)
    assert r.ok and type(setup.loop.adaptation).__name__ == "EllipsoidProjectionLaw"
    th = np.column_stack([r.state("theta_hat.a"), r.state("theta_hat.c")])
    assert max(law.P(x) for x in th) <= law.delta + 1e-6
    with pytest.raises(ParameterError, match="no discrete-time form"):
        sc.build({"T": "1", "Ts": "1e-3", "discrete_law": "1"}, adaptation=law)
