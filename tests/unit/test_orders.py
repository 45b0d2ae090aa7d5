"""The theorem measurements (adaptctl.analysis.orders) on signals whose answer is known, and
the lecture's statements measured on Example 1 by ``epsilon_study`` (issue 30, item 2)."""

import math

import numpy as np
import pytest

from adaptctl.analysis import orders


def test_decay_rate_recovers_a_known_rate_through_oscillation_and_stops_at_the_floor():
    t = np.linspace(0.0, 60.0, 60_001)
    # |e| = 3 exp(-0.3 t) |sin t| and an integrator floor of 1e-9 it never goes below
    a = 3.0 * np.exp(-0.3 * t) * np.abs(np.sin(t)) + 1e-9
    r = orders.decay_rate(t, a, 10.0)
    assert r.rate == pytest.approx(0.3, rel=0.02) and r.ci < 0.02
    assert abs(r.rate - 0.3) <= r.ci  # the interval holds the truth
    assert r.t0 == pytest.approx(10.0) and r.t1 < 10 + math.log(1e4) / 0.3 + 3  # the floor
    assert 3.5 < r.decades <= 4.1
    # a signal that does not decay has rate ~0, and an interval that says so
    flat = orders.decay_rate(t, 1.0 + 0.0 * t, 10.0)
    assert abs(flat.rate) < 1e-12
    # too few samples: NaN, never a number made up
    assert math.isnan(orders.decay_rate(t[:3], a[:3], 0.0).rate)


def test_the_regression_is_scipys():
    from scipy import stats

    rng = np.random.default_rng(3)
    x = np.linspace(2.0, 9.0, 17)
    y = -0.4 * x + 0.05 * rng.standard_normal(x.size)
    fit = stats.linregress(x, y)
    slope, se = orders._slope_and_error(x, y)
    assert slope == pytest.approx(fit.slope, rel=1e-12)
    assert se == pytest.approx(fit.stderr, rel=1e-10)


def test_decay_rate_ignores_what_an_early_stop_left_as_nan():
    t = np.linspace(0.0, 40.0, 4001)
    a = np.exp(-0.5 * t)
    cut = a.copy()
    cut[3000:] = np.nan
    r = orders.decay_rate(t, cut, 5.0)
    assert r.rate == pytest.approx(0.5, rel=1e-6) and r.t1 < 30.0


def test_tail_sup_is_the_least_non_increasing_envelope():
    a = np.array([1.0, -3.0, 2.0, 0.5, -0.7, 0.1])
    env = orders.tail_sup(a)
    np.testing.assert_array_equal(env, [3.0, 3.0, 2.0, 0.7, 0.7, 0.1])
    assert np.all(np.diff(env) <= 0) and np.all(env >= np.abs(a))


def test_monotone_range_and_order_fit():
    eps = np.array([1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2])
    q = 3.0 * eps
    q[5:] = [1.2e-3, 1.1e-3]  # not monotone above 2e-3 (the estimates on their bounds)
    assert orders.monotone_range(eps, q) == (0, 5)
    fit = orders.order_fit(eps[::-1], q[::-1])  # any order in
    assert fit.slope == pytest.approx(1.0, abs=1e-12)
    assert (fit.lo, fit.hi, fit.points, fit.total) == (1e-4, 2e-3, 5, 7)
    assert "over [0.0001, 0.002] (5 of 7 points; 1.00 at the smallest two)" in str(fit)
    # a fall first, then a rise: the longest rise is taken; ties go to the smallest x
    assert orders.monotone_range([1, 2, 3, 4, 5], [5, 4, 1, 2, 3]) == (2, 5)
    assert orders.monotone_range([1, 2, 3, 4], [1, 2, 0.5, 0.9]) == (0, 2)
    # NaN or zero breaks a run; no two rising points: no slope
    assert orders.monotone_range([1, 2, 3, 4], [1, np.nan, 2, 3]) == (2, 4)
    none = orders.order_fit([1, 2, 3], [3, 2, 1])
    assert math.isnan(none.slope) and "no monotone range" in str(none)
    # d = 0 has no logarithm: it is left out of an order in d
    d = orders.order_fit([0.0, 0.05, 0.1, 0.2], [7.0, 0.05, 0.1, 0.2])
    assert d.slope == pytest.approx(1.0) and d.total == 3


def test_last_saturated_and_the_scaled_observer_error():
    t = np.arange(6) * 0.1
    psi = np.array([9.0, 7.0, 1.0, 1.0, 1.0, 1.0])
    psi_s = np.array([5.0, 5.0, 1.0, 1.0, 1.0, 1.0])
    phi = np.array([0.0, 0.0, 0.0, 4.0, 0.0, np.nan])
    phi_s = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 1.0])
    assert orders.last_saturated(t, [(psi, psi_s), (phi, phi_s)]) == pytest.approx(0.3)
    assert orders.last_saturated(t, [(psi_s, psi_s)]) == 0.0
    e = np.array([[1e-6, 2e-6], [1e-3, 0.0], [0.5, 0.1]])  # n = 3
    e_hat = np.array([[0.0, 0.0], [0.0, 0.0], [0.2, 0.1]])
    # eta_1 = e~_1 / eps^2, eta_2 = e~_2 / eps, eta_3 = e~_3
    np.testing.assert_allclose(orders.scaled_observer_error(e, e_hat, 0.01),
                               [max(1e-6 / 1e-4, 1e-3 / 1e-2, 0.3), 2e-6 / 1e-4])


@pytest.fixture(scope="module")
def ex1_study():
    from adaptctl.scenarios import get
    from adaptctl.studies import epsilon_study

    return epsilon_study(get("khalil-ex1-unknown"), [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4],
                         overrides={"T": "30"})


def test_example_1_measures_the_lectures_statements(ex1_study):
    st = ex1_study
    rows = sorted(st.rows, key=lambda r: r["eps"])
    sf = st.settings["state_feedback"][0.0]
    # slide 16: under state feedback the saturations are never active; slide 29: under
    # output feedback only during the peaking, which shrinks with eps
    assert sf["T1"] == 0.0
    t1 = [r["T1"] for r in rows]
    assert all(0 < a < b for a, b in zip(t1, t1[1:])) and t1[-1] < 0.1
    # slides 23-25: eta and the gap to state feedback after t_skip are O(eps)
    assert 0.7 <= st.order("eta_after").slope <= 1.2 and st.order("eta_after").points == 5
    assert rows[0]["eta_after"] / rows[1]["eta_after"] == pytest.approx(0.5, rel=0.1)
    assert st.order("sup_dev_y_after").slope == pytest.approx(1.0, abs=0.25)
    # slide 30: exponential convergence under PE, at a rate that tends to state feedback's
    for key in ("rate_e", "rate_theta"):
        best = rows[0]
        assert best[key] > 0.1
        assert abs(best[key] - sf[key]) <= best[f"{key}_ci"] + sf[f"{key}_ci"]


def test_without_excitation_e_converges_and_theta_tilde_does_not():
    """Slides 43-45: with r = 0 tracking needs no PE; e decays, theta~ stops (rate ~0)."""
    from adaptctl.scenarios import get
    from adaptctl.studies import epsilon_study

    st = epsilon_study(get("khalil-ex1-no-pe"), [1e-3], overrides={"T": "30"})
    (r,) = st.rows
    assert r["rate_e"] > 0.1 and r["rate_e"] > 10 * r["rate_e_ci"]
    assert abs(r["rate_theta"]) < 1e-3 and r["ball_theta"] > 0.4


def test_the_fits_refuse_what_has_no_slope():
    with pytest.raises(ValueError, match="min_points"):
        orders.decay_rate(np.arange(10.0), np.ones(10), 0.0, min_points=2)
    with pytest.raises(ValueError, match="each x once"):
        orders.order_fit([1e-3, 1e-3, 2e-3], [1.0, 2.0, 3.0])
