"""python-control interop (adaptctl.interop.control) against adaptctl's own engine and scipy.

One compiled Example-1 loop (c known, Khalil Lecture 4, slides 31-32) is shared by the
tests; the linear components are checked in small loops of their own.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

control = pytest.importorskip("control")
from scipy import signal  # noqa: E402

from adaptctl import scenarios  # noqa: E402
from adaptctl.components import ExternalInput, SineCommand  # noqa: E402
from adaptctl.errors import ParameterError  # noqa: E402
from adaptctl.interop import control as ic  # noqa: E402
from adaptctl.sim import ClosedLoop, simulate  # noqa: E402

T = np.linspace(0.0, 5.0, 501)
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


@pytest.fixture(scope="module")
def setup():
    s, _ = scenarios.get("khalil-ex1-known-c").build({})
    return s


@pytest.fixture(scope="module")
def reference_run(setup):
    res = simulate(setup.loop, t_eval=T, **TIGHT)
    assert res.ok
    return res


def test_closed_loop_export_matches_simulate(setup, reference_run):
    loop = setup.loop
    sysio = ic.to_iosys(loop)
    assert sysio.state_labels == list(loop.state_names)
    assert sysio.output_labels == ["y", "u", "yr"] and sysio.ninputs == 0
    res = control.input_output_response(sysio, T, 0, loop.initial_state(),
                                        solve_ivp_kwargs=TIGHT)
    for k, lab in enumerate(sysio.output_labels):
        np.testing.assert_allclose(res.outputs[k], reference_run.signal(lab), atol=1e-7)
    states = np.array([reference_run.signal(n) for n in loop.state_names])
    np.testing.assert_allclose(res.states, states, atol=1e-7)
    # python-control's params= are adaptctl names: a slower observer changes e_hat
    slow = control.input_output_response(sysio, T[:51], 0, loop.initial_state(),
                                         params={"observer.eps": 0.1},
                                         solve_ivp_kwargs=TIGHT)
    ref = simulate(loop, t_eval=T[:51], params=loop.params(**{"observer.eps": 0.1}), **TIGHT)
    np.testing.assert_allclose(slow.outputs[1], ref.signal("u"), atol=1e-7)
    assert np.abs(slow.outputs[1] - res.outputs[1][:51]).max() > 1e-3


def test_controller_alone_with_python_control_plant(setup, reference_run):
    loop = setup.loop
    ctrl = ic.controller_iosys(loop)
    assert ctrl.input_labels == ["y"] and ctrl.output_labels == ["u"]
    states = ic.controller_loop(loop).state_names
    assert "plant.y" not in states and states == tuple(n for n in loop.state_names
                                                       if not n.startswith("plant."))
    a, c = 1.0, 2.0  # the scenario's true plant, G(s) = c / (s (s + a)) (slide 26)
    plant = control.ss(control.tf([c], [1.0, a, 0.0]), inputs="u", outputs="y", name="G")
    cl = control.interconnect([plant, ctrl], inputs=[], outputs=["y", "u"])
    x0 = np.concatenate([np.zeros(plant.nstates), ic.controller_loop(loop).initial_state()])
    res = control.input_output_response(cl, T, 0, x0, solve_ivp_kwargs=TIGHT)
    np.testing.assert_allclose(res.outputs[0], reference_run.signal("y"), atol=1e-7)
    np.testing.assert_allclose(res.outputs[1], reference_run.signal("u"), atol=1e-7)


def test_linearize_matches_finite_difference_of_dynamics(setup):
    loop = setup.loop
    sysio = ic.to_iosys(loop)
    x = loop.initial_state() + np.array([0.3, -0.2, 0.1, 0.2, 0.25, -0.1, 0.5])
    t = 0.7
    lin = control.linearize(sysio, x, [], t=t)
    J = np.empty((loop.nx, loop.nx))
    for j in range(loop.nx):
        h = 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        J[:, j] = (loop.dynamics(t, xp)[0] - loop.dynamics(t, xm)[0]) / (2 * h)
    np.testing.assert_allclose(lin.A, J, rtol=1e-5, atol=1e-5 * np.abs(J).max())
    # and the output map: y = plant.y, u read from the compiled signals
    assert lin.C[0, loop.state_index("plant.y")] == pytest.approx(1.0)


def _lsim(tf_num, tf_den, w, t):
    # lsim holds the input first-order between samples (error ~ dt^2 |r''| / 8): sample
    # the sinusoid 20 times finer than the save grid, keep the save points
    fine = np.linspace(t[0], t[-1], 20 * (t.size - 1) + 1)
    return signal.lsim((tf_num, tf_den), np.sin(w * fine), fine)[1][::20]


@pytest.fixture(scope="module")
def linear_run():
    """One small loop: a tf plant driven by a unit step, and a tf reference model with a zero."""
    t = np.linspace(0.0, 8.0, 401)
    G = control.tf([2.0, 1.0], [1.0, 3.0, 2.5, 1.0])  # relative degree 2, one zero
    Gm = control.tf([1.0, 2.0], [1.0, 3.0, 3.0, 1.0])  # relative degree 2
    plant = ic.plant_from_tf(G)
    ref = ic.reference_from_tf(Gm, SineCommand(1.0, 1.5))
    loop = ClosedLoop((plant, ExternalInput(("u",), (1.0,)), ref), context={"n": 2})
    res = simulate(loop, t_eval=t, **TIGHT)
    assert res.ok
    return G, Gm, plant, ref, t, res, loop


def test_all_pole_tf_reference_is_the_lectures_model(setup):
    # G_m = omega^2 / (s^2 + 2 zeta omega s + omega^2), zeta = 0.7, omega = 1 (slide 26)
    ref = ic.reference_from_tf(control.tf([1.0], [1.0, 1.4, 1.0]), SineCommand(1.0, 1.0))
    assert ref == setup.loop.reference
    scaled = ic.reference_from_tf(control.tf([6.0], [2.0, 2.8, 2.0]), SineCommand(1.0, 1.0))
    assert scaled.den == pytest.approx((1.4, 1.0)) and scaled.gain == pytest.approx(3.0)


def test_tf_reference_model_matches_lsim(linear_run):
    _, Gm, _, ref, t, res, _ = linear_run
    assert type(ref).__name__ == "StateSpaceReference" and ref.max_derivative == 2
    num, den = Gm.num[0][0], Gm.den[0][0]
    np.testing.assert_allclose(res.signal("yr.d0"), _lsim(num, den, 1.5, t), atol=1e-7)
    # y_r^(i) = L^-1[s^i G_m R]: lsim of s^i num / den (proper up to the relative degree)
    for i in (1, 2):
        snum = np.polymul(num, [1.0] + [0.0] * i)
        np.testing.assert_allclose(res.signal(f"yr.d{i}"), _lsim(snum, den, 1.5, t), atol=1e-6)
    with pytest.raises(ParameterError, match="strictly proper"):
        ic.reference_from_tf(control.tf([1.0, 0.0], [1.0, 1.0]), SineCommand())
    with pytest.raises(ParameterError, match="Hurwitz"):
        ic.reference_from_tf(control.tf([1.0, 2.0], [1.0, 0.0, -1.0]), SineCommand())


def test_tf_plant_step_response_matches_control(linear_run):
    G, _, plant, _, t, res, loop = linear_run
    assert plant.param_names[0] == "A_1_1" and len(plant.states) == 3
    np.testing.assert_allclose(res.signal("y"), control.step_response(G, t).outputs, atol=1e-7)
    # the true output derivative Y.d1 = y' is the impulse response (u a unit step)
    np.testing.assert_allclose(res.signal("Y.d1"), control.impulse_response(G, t).outputs,
                               atol=1e-7)
    # a loop parameter as a python-control input: u = input.u driven by sin(2t)
    sysio = ic.to_iosys(loop, inputs={"u": "input.u"}, outputs=("y", "Y.d0"))
    assert sysio.input_labels == ["u"] and sysio.output_labels == ["y", "Y_d0"]
    u_t = np.sin(2.0 * t)
    got = control.input_output_response(sysio, t, u_t, loop.initial_state(),
                                        solve_ivp_kwargs=TIGHT)
    want = control.forced_response(G, t, u_t)  # the same piecewise-linear input
    np.testing.assert_allclose(got.outputs[0], want.outputs, atol=1e-6)
    np.testing.assert_allclose(got.outputs[1], want.outputs, atol=1e-6)
    # with a dynamic extension (m = 1): y'' = C A^2 x + C A B u (C B = 0, relative degree 2)
    A, B, C = plant.matrices()
    x, u = np.array([1.0, 0.5, 0.2]), 0.7
    np.testing.assert_allclose(plant.output_derivatives_at(0.0, x, [u]),
                               [C @ x, C @ A @ x, C @ A @ A @ x + (C @ A @ B) * u], rtol=1e-14)


def test_missing_python_control_is_a_clear_error(setup, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # import control -> ImportError
    with pytest.raises(ParameterError, match="python-control") as err:
        ic.to_iosys(setup.loop)
    assert "pip install adaptctl[control]" in str(err.value) + str(
        getattr(err.value, "hint", ""))


def test_refusals(setup):
    with pytest.raises(ParameterError, match="closed loop"):
        ic.to_iosys(object())
    with pytest.raises(ParameterError, match="no parameter"):
        ic.to_iosys(setup.loop, inputs={"r": "reference.cmd.valu"})
    with pytest.raises(ParameterError, match="no state or signal"):
        ic.to_iosys(setup.loop, outputs=("uu",))
    with pytest.raises(ParameterError, match="not allowed"):
        ic.to_iosys(setup.loop, outputs={"yr.d1": "yr.d1"})
    with pytest.raises(ParameterError, match="TransferFunction"):
        ic.plant_from_tf([1.0, 2.0])
