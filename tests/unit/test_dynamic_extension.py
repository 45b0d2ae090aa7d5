"""The dynamic extension (slide 5), the plant disturbance and multi-sine signals in the closed loop."""

import numpy as np
import pytest

from adaptctl.components import MultiSineCommand, MultiSineReference, SinusoidReference
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get


@pytest.fixture(scope="module")
def loop():
    setup, _ = get("khalil-ex2").build({"d": 0.3, "d_freq": 2.0})
    return setup.loop


def test_integrator_chain_and_plant_input(loop):
    # z_1 = u is a controller state; z_1' = v = psi^s; the plant is driven by u = z_1
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.5, 0.5, loop.nx)
    t = 0.4
    dx, sig = loop.dynamics(t, x)
    iz = loop.state_names.index("z.1")
    assert sig["u"] == x[iz]
    assert dx[iz] == sig["v"] == sig["psi_s"]
    pl = loop.plant
    expect = pl.dynamics(t, x[:3], x[iz]) + np.array([0.0, 1.0, 0.0]) * 0.3 * np.sin(2.0 * t)
    assert np.allclose(dx[:3], expect, rtol=1e-14, atol=1e-14)
    assert sig["d"] == pytest.approx(0.3 * np.sin(2.0 * t))


def test_output_feedback_controller_does_not_see_the_plant_state(loop):
    # change xi_2, xi_3 (y = xi_1 unchanged): v, theta_hat' and the observer do not move
    x = np.full(loop.nx, 0.2)
    x2 = x.copy()
    x2[1:3] += [0.7, -0.4]
    dx, sig = loop.dynamics(1.0, x)
    dx2, sig2 = loop.dynamics(1.0, x2)
    assert sig["v"] == sig2["v"]
    assert np.array_equal(dx[3:], dx2[3:])
    assert sig["e.2"] != sig2["e.2"]  # but the recorded true error does


def test_state_feedback_uses_the_lie_derivatives():
    setup, _ = get("khalil-ex2").build(feedback="state")
    loop = setup.loop
    x = np.array([0.5, 0.2, -0.1, 9.0, 9.0, 9.0, 0.3, 1.0])  # e_hat is ignored
    _, sig = loop.dynamics(0.0, x)
    y, yd = 0.5, 0.2 + 0.5**2
    ydd = 0.3 - 0.1 + 2 * 0.5 * yd
    assert [sig["Y.d0"], sig["Y.d1"], sig["Y.d2"]] == pytest.approx([y, yd, ydd])


def test_multisine_signals_and_derivatives():
    ref = MultiSineReference((0.5, 0.2), (1.0, 3.0), (0.1, 0.0), offset=0.3)
    t = 0.7
    Y = ref.evaluate(t, (), 3)
    f = lambda s: 0.3 + 0.5 * np.sin(s + 0.1) + 0.2 * np.sin(3 * s)  # noqa: E731
    h = 1e-4
    assert Y[0] == pytest.approx(f(t))
    assert Y[1] == pytest.approx((f(t + h) - f(t - h)) / (2 * h), rel=1e-7)
    assert Y[2] == pytest.approx((f(t + h) - 2 * f(t) + f(t - h)) / h**2, rel=1e-5)
    single = SinusoidReference(0.5, 1.0, 0.1).evaluate(t, (), 3)
    assert MultiSineReference((0.5,), (1.0,), (0.1,)).evaluate(t, (), 3) == pytest.approx(single)
    assert MultiSineCommand((1.0, 0.5), (1.0, 2.0))(0.3) == pytest.approx(
        np.sin(0.3) + 0.5 * np.sin(0.6))
    with pytest.raises(ParameterError):
        MultiSineReference((), ())


def test_disturbance_direction_must_match_the_plant():
    from dataclasses import replace

    from adaptctl.components import Disturbance

    setup, _ = get("khalil-ex2").build()
    with pytest.raises(ParameterError, match="disturbance direction has 2 entries"):
        replace(setup.loop, disturbance=Disturbance.sine(0.1, 1.0, (0.0, 1.0)))


def _m2_system():
    """y''' = theta y' + 2u + 3u' + u'' (n = 3, m = 2): (s + 1)(s + 2) / (s^3 - theta s)."""
    from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant

    model = SymbolicIOModel(3, 2, f0="2*u + 3*du", f={"theta": "dy"}, g0=1.0, g={"theta": 0.0})
    plant = SymbolicPlant(["x1", "x2", "x3"], {"x1": "x2", "x2": "x3", "x3": "th*x2 + u"},
                          output="2*x1 + 3*x2 + x3", params={"th": 0.5})
    return model, plant


def test_two_input_integrators():
    # m = 2: z = (u, u'), z_1' = z_2, z_2' = v; zero dynamics zeta'' + 3 zeta' + 2 zeta = -theta y'
    import sympy as sp

    from adaptctl.analysis import zero_dynamics_bound
    from adaptctl.components import (
        CertaintyEquivalenceController,
        HighGainObserver,
        ProjectionLaw,
    )
    from adaptctl.design import Box, chain_matrices, gain_for_polynomial, lyapunov_P, observer_gains
    from adaptctl.loops import KhalilLoop
    from adaptctl.sim import simulate
    from adaptctl.symbolic import check_io_form

    model, plant_sym = _m2_system()
    assert check_io_form(plant_sym, model, {"theta": "th"})["symbolic_zero"] is True
    z1, z2 = model.normal_form()["zeta"]
    y, dy, d2y = model.X
    (theta,) = model.theta
    rhs = model.normal_form()["rhs"]
    assert rhs[0] == z2
    assert sp.simplify(rhs[1] - (-2 * z1 - 3 * z2 - 2 * dy - 3 * d2y - theta * dy)) == 0
    omega = Box((-1.0,), (1.0,), ("theta",))
    K = gain_for_polynomial([3.0, 3.0, 1.0])  # (s + 1)^3
    A, b, _ = chain_matrices(3)
    P = lyapunov_P(A - np.outer(b, K), np.eye(3))
    zr = zero_dynamics_bound(model.io_model, P, 1.0, [0.5] * 3, omega, n_samples=10_000,
                             n_sim=20, t_sim=5.0)
    assert zr.contracting and len(zr.z_max) == 2
    ctrl = CertaintyEquivalenceController(model.io_model, K=tuple(K), P=P)
    for feedback in ("state", "output"):
        loop = KhalilLoop(plant_sym.plant(3, 2), SinusoidReference(0.5, 1.0),
                          HighGainObserver(tuple(observer_gains([3.0, 3.0, 1.0])), 0.002), ctrl,
                          ProjectionLaw(omega, 0.1, 5.0, (0.0,)), feedback=feedback)
        assert loop.state_names[6:8] == ("z.1", "z.2")
        x = np.arange(1.0, loop.nx + 1) / 10
        dx, sig = loop.dynamics(0.3, x)
        assert dx[6] == x[7] and dx[7] == sig["v"] and sig["u"] == x[6]
        res = simulate(loop, 30.0, dt_save=0.01, method="dopri5")
        assert res.ok
        assert np.max(np.abs(res.tracking_error[res.t > 25])) < 1e-3, feedback
