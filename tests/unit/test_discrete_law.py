"""The fully discrete controller (``discrete_law=1``): the one the generated C code runs.

Independent facts checked here: the Tustin reference model against a dense solve of the
trapezoidal rule and its O(Ts^2) convergence to the exact continuous response
(``scipy.signal.lsim``); the projected Euler law keeps theta_hat in Omega_delta at a period
where sampling ruins the tracking; row k of the recorded trajectory holds the u that the
controller computes from that row's e_hat, Y_R and theta_hat; u is held for m > 0; the
loop tends to the continuous-law loop as Ts -> 0; ``Call.held`` orders sample calls.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lsim

from adaptctl.components import (ConstantCommand, DiscreteLinearReference,
                                 DiscreteProjectionLaw, LinearReferenceModel, SineCommand)
from adaptctl.components.adaptation import ProjectionLaw
from adaptctl.design.sets import Box
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import Call, simulate
from adaptctl.components.reference import _no_command


def _companion(den, b0):
    k = len(den)
    A = np.diag(np.ones(k - 1), 1)
    A[-1, :] = -np.asarray(den[::-1])
    B = np.zeros(k)
    B[-1] = b0
    return A, B


@pytest.mark.parametrize("den, b0", [((1.4, 1.0), 1.0), ((4.0, 6.0, 4.0, 1.0), 1.0),
                                     ((8.0, 24.0, 32.0, 16.0), 16.0), ((3.0,), 3.0)])
def test_tustin_reference_is_the_trapezoidal_rule(den, b0):
    ref = DiscreteLinearReference(LinearReferenceModel(den, b0, SineCommand(1.0, 2.0)))
    A, B = _companion(den, b0)
    k, Ts = len(den), 0.05
    x = np.linspace(0.3, -0.2, k)
    r0, r1 = 0.4, -0.7
    got = ref.step(x, r0, r1, Ts)
    c = Ts / 2
    want = np.linalg.solve(np.eye(k) - c * A, (np.eye(k) + c * A) @ x + c * B * (r0 + r1))
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14)


def test_tustin_reference_converges_as_ts_squared():
    den, b0 = (1.4, 1.0), 1.0
    cmd = SineCommand(1.0, 1.0)
    base = LinearReferenceModel(den, b0, cmd)
    ref = DiscreteLinearReference(base)
    A, B = _companion(den, b0)
    T = 5.0
    errs = []
    for Ts in (0.02, 0.01, 0.005):
        t = np.arange(0.0, T + Ts / 2, Ts)
        r = np.sin(t)
        _, _, xs = lsim((A, B[:, None], np.eye(2), np.zeros((2, 1))), r, t, X0=[0.0, 0.0],
                        interp=True)
        x = np.zeros(2)
        for k in range(1, t.size):
            x = ref.step(x, r[k - 1], r[k], Ts)
        errs.append(np.abs(x - xs[-1]).max())
    # lsim's own error with linear interpolation of r is O(Ts^2) too; the ratios say 2nd order
    assert 3.3 < errs[0] / errs[1] < 4.7 and 3.3 < errs[1] / errs[2] < 4.7, errs


def test_reference_starts_at_x0_and_a_constant_command_settles_on_the_dc_gain():
    base = LinearReferenceModel((1.4, 1.0), 1.0, ConstantCommand(2.0), x0=(0.5, 0.0))
    ref = DiscreteLinearReference(base)
    assert ref.declare({"n": 2}).x0 == (0.5, 0.0, 0.0, 0.0)
    x = np.array([0.5, 0.0])
    for _ in range(4000):
        x = ref.step(x, 2.0, 2.0, 0.01)
    np.testing.assert_allclose(x, [2.0, 0.0], atol=1e-10)


def test_projected_euler_step():
    law = ProjectionLaw(Box((-1.0,), (1.0,), ("a",)), delta=0.1, gamma=10.0, theta0=(0.0,))
    dl = DiscreteProjectionLaw(law)
    assert dl.step([0.0], [0.5], 0.01) == pytest.approx([0.05])  # inside: gamma phi Ts
    # on the edge of Omega_delta pushed out: clipped to 1.1 exactly
    assert dl.step([1.099], [100.0], 0.1)[0] == 1.1
    # between Omega and Omega_delta, pushed out: the reduced rate of slide 13
    th = 1.05
    want = th + 0.01 * 10.0 * (1 + (1.0 - th) / 0.1) * 0.2
    assert dl.step([th], [0.2], 0.01)[0] == pytest.approx(want, rel=1e-14) and want < 1.1


@pytest.fixture(scope="module")
def ex1_discrete():
    setup, _ = get("khalil-ex1-unknown").build({"T": "5", "Ts": "0.002", "discrete_law": "1"})
    return setup


def test_sample_order_runs_the_law_on_the_held_regressor_before_the_controller(ex1_discrete):
    order = [(c.component, c.kernel.name) for c in ex1_discrete.loop.engine.plan.sample_calls]
    assert order.index(("law", "_proj_step")) < order.index(("controller", "_ce_control"))
    assert order[0] == ("reference", "_tustin_reference_update")


def test_row_k_holds_the_u_computed_from_row_k(ex1_discrete):
    loop = ex1_discrete.loop
    Ts = 0.002
    r = simulate(loop, 1.0, dt_save=Ts, params=ex1_discrete.params)
    ctrl = loop.engine.component("controller").base
    e_hat = np.column_stack([r.state("e_hat.1"), r.state("e_hat.2")])
    YR = np.column_stack([r.signal(f"yr.d{i}") for i in range(3)])
    th = np.column_stack([r.state("theta_hat.a"), r.state("theta_hat.c")])
    u = r.signal("u")
    for k in (0, 1, 7, 250, 499):
        want = ctrl.evaluate(e_hat[k], YR[k], th[k])["psi_s"]
        assert u[k] == pytest.approx(want, rel=1e-13, abs=1e-13)
    # at the first sample the law has no regressor yet: theta_hat(0) unchanged
    np.testing.assert_array_equal(th[0], loop.adaptation.theta0)


def test_discrete_law_stays_in_omega_delta_where_sampling_ruins_tracking():
    setup, _ = get("khalil-ex1-unknown").build({"T": "20", "Ts": "0.2", "discrete_law": "1"})
    r = simulate(setup.loop, 20.0, dt_save=0.2, params=setup.params)
    law = setup.loop.adaptation
    od = law.omega_delta
    for i, name in enumerate(law.names):
        v = r.state(f"theta_hat.{name}")
        assert v.min() >= od.lo[i] and v.max() <= od.hi[i]
    lo, hi = np.array(law.omega.lo), np.array(law.omega.hi)
    left = [np.any((r.state(f"theta_hat.{n}") > hi[i]) | (r.state(f"theta_hat.{n}") < lo[i]))
            for i, n in enumerate(law.names)]
    assert any(left), "the test needs a run whose estimates leave Omega"


def test_discrete_law_tends_to_the_continuous_law_as_ts_shrinks():
    # known c: the estimate stays inside Omega (in the layer Omega_delta \ Omega the law's
    # rate gamma S / delta = 1000 1/s makes the Euler step's error depend on Ts gamma S /
    # delta instead, docs/sampled_data.md)
    sc = get("khalil-ex1-known-c")
    diffs = []
    for Ts in (2e-3, 1e-3, 5e-4):
        runs = []
        for dl in ("0", "1"):
            setup, _ = sc.build({"T": "10", "Ts": str(Ts), "discrete_law": dl})
            runs.append(simulate(setup.loop, 10.0, dt_save=0.02, params=setup.params))
        diffs.append(np.abs(runs[0].state("theta_hat.a") - runs[1].state("theta_hat.a")).max())
    assert diffs[1] < diffs[0] / 2.5 and diffs[2] < diffs[1] / 2.5, diffs  # >= first order


def test_dynamic_extension_holds_u_over_the_period():
    Ts = 0.01
    setup, _ = get("khalil-ex2").build({"T": "2", "Ts": str(Ts), "discrete_law": "1"})
    r = simulate(setup.loop, 2.0, dt_save=Ts / 4, params=setup.params)
    u = r.signal("u").reshape(-1)[:-1].reshape(-1, 4)
    np.testing.assert_array_equal(u, u[:, :1].repeat(4, axis=1))  # constant on [t_k, t_k+1)
    # z_1 integrates the held v exactly (m = 1): u_(k+1) = u_k + Ts v_k
    rs = simulate(setup.loop, 2.0, dt_save=Ts, params=setup.params)
    u, v = rs.signal("u"), rs.signal("v")
    np.testing.assert_allclose(u[1:], u[:-1] + Ts * v[:-1], rtol=1e-13, atol=1e-15)


def test_discrete_law_is_refused_without_a_period_and_for_a_continuous_observer():
    with pytest.raises(ParameterError, match="Ts > 0"):
        get("khalil-ex1-unknown").build({"discrete_law": "1"})
    setup, _ = get("khalil-ex1-unknown").build({"T": "1"})
    with pytest.raises(ParameterError, match="discrete-time observer"):
        type(setup.loop)(**{**{f: getattr(setup.loop, f) for f in (
            "plant", "reference", "observer", "controller", "adaptation", "feedback",
            "disturbance", "noise")}, "Ts": 1e-3, "discrete_observer": False,
            "discrete_law": True})


def test_call_held_is_checked():
    with pytest.raises(ParameterError, match="not one of the call's arguments"):
        Call(_no_command, ("t", "p"), held=("y",), at="sample")
    with pytest.raises(ParameterError, match="for sample calls"):
        Call(_no_command, ("t", "p"), held=("t",))
