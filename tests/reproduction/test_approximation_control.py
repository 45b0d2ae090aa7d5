"""Approximation-based adaptive control in closed loop (Khalil, Lecture 4, slides 48-61;
docs/approximation-control.md): the designed ultimate bound is met for every approximator
family, the weights stay in their projection set, G_hat stays away from zero, and output
feedback recovers state feedback as eps decreases.

One compiled loop per family (N fixed); the runs change parameter arrays only.
"""

import numpy as np
import pytest

from adaptctl.approx import FAMILIES
from adaptctl.scenarios import get
from adaptctl.sim import simulate

N = 40
T = 30.0


def _run(name, feedback="output", record="all", **over):
    sc = get(name)
    setup, values = sc.build({"N": N, "T": T, **over}, feedback)
    res = simulate(setup.loop, setup.t_final, dt_save=0.01, method=setup.method,
                   rtol=setup.rtol, atol=setup.atol, params=setup.params, record=record)
    return res, setup


@pytest.fixture(scope="module", params=list(FAMILIES))
def sk_run(request):
    # state feedback: the setting of the slide-60 guarantee (output feedback recovers it as
    # eps -> 0: the last test), with the certified gains
    return (request.param,) + _run("seshagiri-khalil", "state", approximator=request.param,
                                   design="certified")


def test_ultimate_bound_is_met_with_the_designed_mu_and_gamma(sk_run):
    fam, res, setup = sk_run
    assert res.ok, res.message
    d = setup.design
    b = d["ultimate_bound"]
    e = np.hypot(res.signal("e.1"), res.signal("e.2"))
    last = res.t >= T - 10.0
    assert np.max(e[last]) <= b, (fam, np.max(e[last]), b)
    # the inequality of slide 60 holds for the designed numbers
    lmin_P = np.linalg.eigvalsh(np.array(d["P"])).min()
    assert lmin_P * b ** 2 > d["theta_term"] + d["robust_term"]


def test_weights_stay_in_their_projection_set(sk_run):
    fam, res, setup = sk_run
    law = setup.loop.engine.component("law")
    lo = np.array(law.lo)
    hi = np.array(law.hi)
    d = np.r_[np.full(law.N, law.delta_f), law.delta_g]
    W = np.column_stack([res.state(f"w.{i + 1}") for i in range(law.N)]
                        + [res.state("theta_hat.g")])
    assert np.all(W >= lo - d - 1e-9) and np.all(W <= hi + d + 1e-9), fam
    # G_hat = theta_g >= g_lo - delta_g = k0 > lambda (slide 55)
    k0 = setup.loop.engine.component("controller").k0
    assert res.signal("G_hat").min() >= k0 - 1e-9 > 0


def test_farrell_polycarpou_keeps_g0_plus_g_hat_away_from_zero():
    res, setup = _run("farrell-polycarpou", feedback="state")
    assert res.ok, res.message
    g = res.signal("G_hat")  # g0 + g_hat, the divisor of u (slide 49)
    k0 = setup.loop.engine.component("controller").k0
    assert g.min() >= k0 - 1e-9 and k0 >= 0.45 - 1e-12
    e = res.tracking_error
    assert np.max(np.abs(e[res.t >= T - 10])) < 0.01  # measured 0.0015
    # what the loop learns without persistent excitation: the model error it must cancel
    # along the trajectory, (F - F_hat) + (G - G_hat) u (e' = A_m e + B times it), not F
    resid = np.abs(res.signal("approx_error") + res.signal("g_error") * res.signal("u"))
    assert np.mean(resid[res.t >= T - 10]) < 0.1 * np.mean(resid[res.t <= 10])


def test_output_feedback_recovers_state_feedback_as_eps_decreases():
    sc = get("seshagiri-khalil")
    sf, _ = sc.build({"N": N, "T": 10.0}, "state")
    ref = simulate(sf.loop, 10.0, dt_save=0.01, method="dopri5", rtol=1e-9, atol=1e-11,
                   record=("y",))
    of, _ = sc.build({"N": N, "T": 10.0}, "output")
    devs = []
    for eps in (0.01, 0.003, 0.001):
        r = simulate(of.loop, 10.0, dt_save=0.01, method="dopri5", rtol=1e-9, atol=1e-11,
                     params=of.loop.params(**{"observer.eps": eps}), record=("y",))
        assert r.ok, r.message
        devs.append(float(np.max(np.abs(r.signal("y") - ref.signal("y")))))
    assert devs[0] > devs[1] > devs[2], devs
    assert devs[2] < 0.2 * devs[0], devs  # measured: 0.114, 0.036, 0.010 (about linear)


def test_the_error_on_the_orbit_uses_the_final_weights(sk_run):
    """approx_error_rms_on_orbit at the last point alone is |F - F_hat| at t = T: in state
    feedback the approximator reads the true x, and F_hat(T) uses theta_f(T)."""
    from adaptctl.scenarios.approximation import PENDULUM, approx_error_on_orbit

    fam, res, setup = sk_run
    assert approx_error_on_orbit(res, setup, PENDULUM, last=0.0) == pytest.approx(
        abs(res.signal("approx_error")[-1]), rel=1e-9, abs=1e-12), fam
