"""Example 1 of Khalil's Lecture 4 (slides 26-35; spec A.10, Part C items 3-13)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adaptctl.errors import DesignError, ParameterError
from adaptctl.scenarios import get
from adaptctl.scenarios.khalil_ex1 import design, python_closed_loop
from adaptctl.sim import simulate


@pytest.fixture(scope="module")
def unknown():
    return get("khalil-ex1-unknown").run()


@pytest.fixture(scope="module")
def known():
    return get("khalil-ex1-known-c").run()


def test_design_numbers():
    d = design(0.7, 1.0, 0.5)
    assert np.allclose(d["K"], [1.0, 1.4])
    # the slide-28 closed form P = alpha [[2w(1+z), 1], [1, 2/w]]
    assert np.allclose(d["P"], [[1.7, 0.5], [0.5, 1.0]], atol=1e-12)
    assert np.allclose(d["Q"], np.diag([1.0, 1.8]))


@pytest.mark.parametrize("zeta,omega,alpha", [(0.7, 1.0, 0.5), (0.5, 2.0, 1.0), (1.2, 0.3, 2.0)])
def test_P_solves_lyapunov_and_equals_slide_formula(zeta, omega, alpha):
    d = design(zeta, omega, alpha)
    P_slide = alpha * np.array([[2 * omega * (1 + zeta), 1], [1, 2 / omega]])
    assert np.allclose(d["P"], P_slide, rtol=1e-10)


def test_invariant_set_constants(unknown):
    _, setup, _ = unknown
    info = setup.design
    assert info["c1"] == pytest.approx(7.4 * 0.5)
    assert info["c2"] == pytest.approx(9.41 / 10)
    assert info["c1"] + info["c2"] == pytest.approx(4.641)
    assert info["c1_plus_c2_below_c4"]
    assert info["c0"] == pytest.approx(1 / 1.9603, rel=1e-4)


def test_zeta_quarter_is_refused():
    with pytest.raises(DesignError, match="zeta"):
        get("khalil-ex1-unknown").build({"zeta": "0.2"})


def test_known_c_sim1(known):
    res, _, _ = known
    assert res.ok
    assert res.estimates["a"][-1] == pytest.approx(1.0, abs=1e-3)
    e = res.tracking_error
    assert e.min() >= -0.15 and e.max() <= 0.05  # slide 32 axis


def test_unknown_sim2_convergence(unknown):
    res, _, _ = unknown
    assert res.ok
    assert res.estimates["a"][-1] == pytest.approx(-1.0, abs=1e-3)
    assert res.estimates["c"][-1] == pytest.approx(2.0, abs=1e-3)
    assert np.max(np.abs(res.tracking_error[res.t > 40])) < 1e-3


def test_unknown_sim2_peaking_saturates_then_not(unknown):
    res, _, _ = unknown
    u = res.signal("u")
    early = res.t <= 0.3
    assert np.max(np.abs(u[early])) == pytest.approx(10.1)
    assert np.any(np.isclose(u[early], 10.1)) and np.any(np.isclose(u[early], -10.1))
    assert np.max(np.abs(u[res.t >= 1.0])) < 10.1
    # e_hat_2 peaks inside the slide-35 axis [-20, 60]
    eh2 = res.state("e_hat.2")[early]
    assert 40 < eh2.max() < 60 and -20 < eh2.min() < 0


def test_estimates_touch_projection_bounds_but_stay_in_omega_delta(unknown):
    res, _, _ = unknown
    a = res.estimates["a"]
    assert a[res.t < 1].min() < -1.9  # left Omega during peaking
    for name, lo, hi in (("a", -2.0, 2.0), ("c", 1.0, 3.0)):
        th = res.estimates[name]
        assert th.min() >= lo - 1e-9 and th.max() <= hi + 1e-9


@pytest.fixture(scope="module")
def python_reference():
    """The plain-Python slides 26-29 integrated by scipy's DOP853 at tight tolerance.

    rtol 1e-12: at 1e-10 scipy 1.17's DOP853 is itself 2.1e-5 off in theta_hat.a at
    t = 0.04 s (during peaking; Radau at 1e-11 and DOP853 at 1e-12 agree with adaptctl's
    dopri5 at 1e-12 to 4e-10), more than the 1e-5 this test allows.
    """
    _, values = get("khalil-ex1-unknown").build({})
    rhs, _, x0 = python_closed_loop(values)
    grid = np.linspace(0, 10, 1001)
    ref = solve_ivp(rhs, (0, 10), x0, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=grid)
    return grid, ref.y.T


def test_dopri5_matches_independent_python_solution(python_reference):
    grid, ref = python_reference
    setup, _ = get("khalil-ex1-unknown").build({"T": "10"})
    res = simulate(setup.loop, t_eval=grid, method="dopri5", rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(res.states - ref)) < 1e-5


def test_default_rk4_is_figure_accurate_and_converges(python_reference):
    """RK4's order drops at the saturation/projection kinks, but it converges.

    At the default step (0.1 eps / max|root|) the error must stay below the 1e-3 that a
    figure can show; a tenth of the step must do better than 1e-5. (Before, the runs took
    the default method, Rodas4, with h as its first step: the name said RK4, the test did
    not; measured now: 3.7e-4 at the default step, 2.1e-7 at 1e-4.)
    """
    grid, ref = python_reference
    setup, _ = get("khalil-ex1-unknown").build({"T": "10"})
    runs = [simulate(setup.loop, t_eval=grid, method="rk4", h=h) for h in (None, 1e-4)]
    assert [r.stats["method"] for r in runs] == ["rk4", "rk4"]
    assert runs[0].stats["h"] == pytest.approx(1e-3)  # 0.1 eps / max|roots(alpha)|
    err = [np.max(np.abs(r.states[:, 0] - ref[:, 0])) for r in runs]
    assert err[0] < 1e-3
    assert err[1] < 1e-5
@pytest.mark.parametrize("override,match", [({"eps": "0"}, "epsilon"),
                                            ({"alpha1": "-1"}, "Hurwitz"),
                                            ({"a_hat0": "3"}, "outside"),
                                            ({"c_min": "-1", "c_hat0": "0.5"}, "vanishes"),
                                            ({"T": "-1"}, "horizon")])
def test_bad_input_is_refused_clearly(override, match):
    with pytest.raises((DesignError, ParameterError), match=match):
        get("khalil-ex1-unknown").build(override)


def test_without_excitation_the_error_vanishes_and_the_estimates_stop_elsewhere():
    # slides 17-20: with r = 0 the regressor along y_r = 0 is zero (not persistently
    # exciting); the tracking error still converges (slide 14), the estimates do not
    from adaptctl.scenarios import get

    sc = get("khalil-ex1-no-pe")
    setup, values = sc.build({})
    res = sc.simulate(setup)
    assert res.ok
    last = res.t >= res.t[-1] - 10
    assert np.abs(res.tracking_error[last]).max() < 1e-6
    m = sc.metrics(res, setup, values)
    assert m["excitation"]["exciting"] is False and m["excitation"]["level"] == 0.0
    assert m["excitation"]["verdict"].startswith("insufficient")
    assert max(abs(v) for v in m["parameter_error"].values()) > 0.1
    # the estimates have stopped: no drift over the last 10 s
    for v in res.estimates.values():
        assert np.ptp(v[last]) < 1e-6
