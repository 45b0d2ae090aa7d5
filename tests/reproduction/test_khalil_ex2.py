"""Example 2 of Khalil's Lecture 4 (slides 36-42; spec A.11, Part C items 22-23)."""

import numpy as np
import pytest

from adaptctl.scenarios import get

P = np.array([[39 / 20, 7 / 5, 1 / 4], [7 / 5, 99 / 40, 19 / 40], [1 / 4, 19 / 40, 13 / 40]])
K = np.array([2.0, 4.0, 3.0])


@pytest.fixture(scope="module")
def runs():
    sc = get("khalil-ex2")
    return {fb: sc.run(feedback=fb) for fb in ("output", "state")}


def _slides_37_39_rhs(t, x, feedback):
    """Slides 36-39 transcribed by hand: plant, psi, phi, projection, observer, u = int v."""
    xi1, xi2, xi3, eh1, eh2, eh3, u, th = x
    theta, eps, gamma, lo, hi, d = 1.0, 0.01, 10.0, 0.0, 2.0, 0.1
    yr = np.array([0.1 * np.sin(t), 0.1 * np.cos(t), -0.1 * np.sin(t), -0.1 * np.cos(t)])
    y, yd = xi1, xi2 + theta * xi1**2
    ydd = u + xi3 + 2 * theta * xi1 * yd
    e = np.array([eh1, eh2, eh3]) if feedback == "output" else np.array([y, yd, ydd]) - yr[:3]
    Y = e + yr[:3]
    w = Y[0] * Y[1] + Y[1] ** 2 + Y[0] * Y[2]
    psi = -K @ e - u - Y[0] + Y[2] - 2 * th * w + yr[3]
    phi = 4 * (e @ P[:, 2]) * w
    v = float(np.clip(psi, -75, 75))
    phis = float(np.clip(phi, -25, 25))
    dth = gamma * phis
    if th > hi and phis > 0:
        dth *= 1 + (hi - th) / d
    elif th < lo and phis < 0:
        dth *= 1 + (th - lo) / d
    e1 = y - yr[0]
    return np.array([xi2 + theta * xi1**2, u + xi3, -xi3 + xi1,
                     eh2 + 2 / eps * (e1 - eh1), eh3 + 4 / eps**2 * (e1 - eh1),
                     3 / eps**3 * (e1 - eh1), v, dth])


@pytest.mark.parametrize("feedback", ["output", "state"])
def test_vector_field_equals_the_slides(feedback):
    setup, _ = get("khalil-ex2").build(feedback=feedback)
    loop = setup.loop
    assert loop.state_names == ("plant.xi1", "plant.xi2", "plant.xi3", "e_hat.1", "e_hat.2",
                                "e_hat.3", "z.1", "theta_hat.theta")
    rng = np.random.default_rng(7)
    for _ in range(100):
        x = rng.uniform(-1, 1, 8)
        x[7] = rng.uniform(-0.1, 2.1)
        t = rng.uniform(0, 14)
        dx, _ = loop.dynamics(t, x)
        ref = _slides_37_39_rhs(t, x, feedback)
        assert np.allclose(dx, ref, rtol=1e-11, atol=1e-9)


def test_initial_condition_is_outside_E0():
    # xi(0) = (1, 0, 0): e(0) = (1, 0.9, 2), e'Pe = 10.48 > c1 = 2   (C.23)
    e0 = np.array([1.0, 0.9, 2.0])
    assert e0 @ P @ e0 == pytest.approx(10.48, abs=0.005)
    res, _, _ = get("khalil-ex2").run({"T": 0.01}, feedback="state")
    assert [res.signal(f"e.{i}")[0] for i in (1, 2, 3)] == pytest.approx(e0)
    # the second initial condition of the figure, xi_1(0) = 0.45, is inside E0 (spec: 0.62)
    e045 = np.array([0.45, 0.45**2 - 0.1, 2 * 0.45**3])
    assert e045 @ P @ e045 == pytest.approx(0.62, abs=0.01) and e045 @ P @ e045 < 2


def test_output_feedback_within_the_printed_axes(runs):
    # C.22: slide 40 e in [-0.5, 2], u in [-8, 2]; slide 41 v saturates at +-75 on [0, 0.3]
    # and stays in [-20, 20] afterwards
    res, _, _ = runs["output"]
    assert res.ok
    e, u, v, t = res.tracking_error, res.signal("u"), res.signal("v"), res.t
    assert -0.5 <= e.min() and e.max() <= 2.0
    assert -8.0 <= u.min() and u.max() <= 2.0
    early = t <= 0.3
    assert v[early].max() == pytest.approx(75.0) and v[early].min() == pytest.approx(-75.0)
    assert np.all(np.abs(v[t > 0.3]) <= 20.0)
    assert abs(e[-1]) < 0.01  # tracking at 14 s


def test_state_feedback_never_saturates_and_theta_converges_slowly(runs):
    res, _, _ = runs["state"]
    assert np.all(res.signal("psi") == res.signal("psi_s"))  # slide 16: saturation inactive
    assert np.max(np.abs(res.signal("v"))) < 75
    th = res.estimates["theta"]
    # weak excitation (w_r amplitude 0.022): theta_hat is still far from 1 at 14 s (slide 42)
    assert abs(th[-1] - 1.0) > 0.2 and 0.0 < th[-1] < 2.1


def test_output_feedback_approaches_state_feedback_after_the_transient(runs):
    of, _, _ = runs["output"]
    sf, _, _ = runs["state"]
    late = of.t >= 6.0
    assert np.max(np.abs(of.signal("y")[late] - sf.signal("y")[late])) < 0.02
    assert np.max(np.abs(of.signal("y") - sf.signal("y"))) > 0.1  # not close during the transient


def test_rk4_and_dopri5_agree():
    sc = get("khalil-ex2")
    a, _, _ = sc.run({"T": 6.0, "method": "dopri5", "rtol": 1e-6})
    b, _, _ = sc.run({"T": 6.0, "method": "rk4", "h": 2e-5})
    assert np.max(np.abs(a.signal("y") - b.signal("y"))) < 1e-4
