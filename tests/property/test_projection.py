"""Parameter projection (slides 12-13, spec A.5 and Part C items 1-2), by Hypothesis."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from adaptctl.components.adaptation import ProjectionLaw, projection
from adaptctl.design import Box

OMEGA = Box((-1.9, 1.1), (1.9, 2.9), ("a", "c"))
DELTA = 0.1
GAMMA = (10.0, 4.0)
OD = OMEGA.enlarged(DELTA)

fin = st.floats(-1e3, 1e3, allow_nan=False)


def in_box(box):
    return st.tuples(*[st.floats(a, b) for a, b in zip(box.lo, box.hi)])


@given(theta=in_box(OMEGA), theta_hat=in_box(OD), phi=st.tuples(fin, fin))
def test_projection_never_increases_V(theta, theta_hat, phi):
    """theta~' Gamma^-1 (Proj - Gamma phi) <= 0 for theta in Omega, theta_hat in Omega_delta."""
    pr = projection(theta_hat, phi, OMEGA, DELTA, GAMMA)
    tt = np.subtract(theta_hat, theta)
    val = tt @ ((pr - np.multiply(GAMMA, phi)) / GAMMA)
    assert val <= 1e-9 * (1 + np.abs(phi).max())


@given(phi=st.tuples(st.floats(1e-3, 1e3), st.floats(-1e3, -1e-3)))
def test_projection_is_continuous_at_the_edges(phi):
    """Factor 1 on the edge of Omega, 0 on the edge of Omega_delta (Part C item 2)."""
    g = np.asarray(GAMMA)
    at_b = projection((OMEGA.hi[0], OMEGA.lo[1]), phi, OMEGA, DELTA, GAMMA)
    assert np.allclose(at_b, g * np.asarray(phi))
    at_bd = projection((OD.hi[0], OD.lo[1]), phi, OMEGA, DELTA, GAMMA)
    assert np.allclose(at_bd, 0.0, atol=1e-9 * np.abs(phi).max())
    # just inside and just outside Omega the law differs by O(distance / delta)
    eps = 1e-7
    inside = projection((OMEGA.hi[0] - eps, OMEGA.lo[1] + eps), phi, OMEGA, DELTA, GAMMA)
    outside = projection((OMEGA.hi[0] + eps, OMEGA.lo[1] - eps), phi, OMEGA, DELTA, GAMMA)
    assert np.allclose(inside, outside, rtol=1e-5)


@settings(max_examples=25, deadline=None)  # 0.3 s each (3000 Python steps); 60 took 18 s
@given(theta0=in_box(OMEGA), amp=st.tuples(st.floats(1, 200), st.floats(1, 200)),
       freq=st.tuples(st.floats(0.1, 20), st.floats(0.1, 20)),
       phase=st.tuples(st.floats(0, 6.3), st.floats(0, 6.3)))
def test_estimates_stay_in_omega_delta(theta0, amp, freq, phase):
    """theta_hat(0) in Omega => theta_hat(t) in Omega_delta, for any bounded phi(t)."""
    law = ProjectionLaw(OMEGA, DELTA, GAMMA, theta0)
    th = np.array(theta0)
    h = 1e-4
    for k in range(3000):
        t = k * h
        phi = np.multiply(amp, np.sign(np.sin(np.multiply(freq, t) + phase)))
        # explicit midpoint: small enough steps that the discrete map respects the set
        k1 = law.dynamics(th, phi)
        th = th + h * law.dynamics(th + 0.5 * h * k1, phi)
        assert OD.contains(th, tol=1e-6), (t, th)
