"""The Seshagiri-Khalil loop with the dynamic extension, m = 1 (Khalil, *High-Gain Observers
in Nonlinear Feedback Control*, Lecture 4, slides 53-61; spec A.2 and A.13).

Physical plant (order 2, relative degree 1, zero dynamics ``eta' = -eta + y``, ISS)::

    y'   = -y + eta + a sin y + b(y) u,     b(y) = b0 + b1 cos y
    eta' = -eta + y

With one integrator ``z = u`` and ``v = u'`` the augmented system has relative degree
``n = 2``. From the first equation ``eta = y' + y - a sin y - b(y) z``, so
``eta' = -eta + y = -y' + a sin y + b(y) z`` and::

    y'' = -y' + eta' + a cos(y) y' + b'(y) y' z + b(y) v
        = F(x, z) + G(x, z) v,
    F   = (-2 + a cos y) y' + a sin y + b(y) z + b'(y) y' z,    b'(y) = -b1 sin y
    G   = b(y)

with ``x = (y, y')``: F depends on all of ``(x, z)``. The first test checks this
input-output form against the physical plant numerically. One compiled loop (state
feedback, poly approximator on X x Z, N = 20, T = 20 s) serves the closed-loop tests.
"""

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

from adaptctl.components import Plant, SinusoidReference
from adaptctl.components.normal_form_plant import NormalFormPlant
from adaptctl.components.approx_controller import ApproximationController
from adaptctl.components.monitor import ApproximationMonitor
from adaptctl.design import seshagiri_khalil_design
from adaptctl.errors import ParameterError
from adaptctl.loops.approximation import ApproximationLoop
from adaptctl.sim import simulate

TRUE = {"a": 0.5, "b0": 1.5, "b1": 0.1}
T = 20.0


@njit(cache=True)
def _rhs(t, x, u, p, dx):
    y, eta = x[0], x[1]
    dx[0] = -y + eta + p[0] * np.sin(y) + (p[1] + p[2] * np.cos(y)) * u
    dx[1] = -eta + y


@njit(cache=True)
def _out(t, x, p):
    return x[0]


@njit(cache=True)
def _derivs(t, x, z, p, out):
    y, eta = x[0], x[1]
    out[0] = y
    out[1] = -y + eta + p[0] * np.sin(y) + (p[1] + p[2] * np.cos(y)) * z[0]


@njit(cache=True)
def _F(xz, p):
    y, dy, z = xz[0], xz[1], xz[2]
    b = p[1] + p[2] * np.cos(y)
    return (-2.0 + p[0] * np.cos(y)) * dy + p[0] * np.sin(y) + b * z - p[2] * np.sin(y) * dy * z


@njit(cache=True)
def _G(xz, p):
    return p[1] + p[2] * np.cos(xz[0])


def F_np(P, a=TRUE["a"], b0=TRUE["b0"], b1=TRUE["b1"]):
    y, dy, z = P[:, 0], P[:, 1], P[:, 2]
    return ((-2 + a * np.cos(y)) * dy + a * np.sin(y) + (b0 + b1 * np.cos(y)) * z
            - b1 * np.sin(y) * dy * z)


def G_np(P):
    return TRUE["b0"] + TRUE["b1"] * np.cos(P[:, 0])


def F_prior(P):
    # a wrong model (a = 0.3, b = 1.3 constant): the centre of Theta_f
    return F_np(P, a=0.3, b0=1.3, b1=0.0)


PV = np.array(list(TRUE.values()))


def test_input_output_form_matches_the_physical_plant():
    # u(t) smooth and known: y'' from the physical plant by central differences of y'
    def u(t):
        return 0.7 * np.sin(1.3 * t) + 0.2

    def du(t):
        return 0.91 * np.cos(1.3 * t)

    def f(t, x):
        dx = np.empty(2)
        _rhs(t, x, u(t), PV, dx)
        return dx

    sol = solve_ivp(f, (0, 6), [0.4, -0.3], rtol=1e-12, atol=1e-12, dense_output=True)
    h = 1e-4
    for t in np.linspace(0.5, 5.5, 11):
        dy = [f(s, sol.sol(s))[0] for s in (t - h, t + h)]
        ydd = (dy[1] - dy[0]) / (2 * h)
        x = sol.sol(t)
        Y = np.empty(2)
        _derivs(t, x, np.array([u(t)]), PV, Y)
        xz = np.array([Y[0], Y[1], u(t)])
        assert abs(ydd - (_F(xz, PV) + _G(xz, PV) * du(t))) < 1e-6
        assert abs(_F(xz, PV) - F_np(xz[None])[0]) < 1e-13


@pytest.fixture(scope="module")
def design():
    return seshagiri_khalil_design(
        F_np, G_np, family="poly", N=20, K=[4, 4], yr_bounds=[(-0.5, 0.5), (-0.5, 0.5)],
        e0_box=[(-0.3, 0.3), (-0.8, 0.8)], g_range=(1.2, 1.8), b=0.2, F_prior=F_prior,
        z_box=[(-3.0, 3.0)], n_test=4000)


def _plant():
    return Plant(("y", "eta"), TRUE, _rhs, _out, output_derivatives=_derivs, x0=(0.1, 0.0))


def _monitor():
    return ApproximationMonitor(F=_F, G=_G, params=TRUE)


@pytest.fixture(scope="module")
def run(design):
    loop = ApproximationLoop.seshagiri_khalil(design, _plant(), SinusoidReference(0.5, 1.0),
                                              eps=0.01, feedback="state", monitor=_monitor())
    res = simulate(loop, T, dt_save=0.01, method="dopri5", rtol=1e-9, atol=1e-11,
                   record="all")
    return loop, res


def test_design_approximates_on_x_times_z(design):
    X = design.setup.X
    assert design.m == 1 and X.dim == 3 and design.setup.approximator.dim == 3
    assert (X.lo[2], X.hi[2]) == (-3.0, 3.0)
    assert np.allclose(X.hi[:2], 0.5 + design.e_sat)
    assert design.summary()["z_box"] == [[-3.0, 3.0]]
    with pytest.raises(ParameterError, match="z_box"):
        seshagiri_khalil_design(F_np, G_np, family="poly", N=20, K=[4, 4],
                                yr_bounds=[(-0.5, 0.5)] * 2, e0_box=[(-0.3, 0.3)] * 2,
                                g_range=(1.2, 1.8), b=0.2, z_box=[(1.0, 1.0)])


def test_designed_bound_is_met(run, design):
    loop, res = run
    assert res.ok, res.message
    e = np.hypot(res.signal("e.1"), res.signal("e.2"))
    last = res.t >= T - 8.0
    assert np.max(e[last]) <= design.b, np.max(e[last])
    # the integrator stayed in the Z the approximation assumed
    assert np.all(np.abs(res.state("z.1")) <= 3.0)


def test_weights_stay_in_projection_set_and_G_hat_above_k0(run):
    loop, res = run
    law = loop.engine.component("law")
    d = np.r_[np.full(law.N, law.delta_f), law.delta_g]
    W = np.column_stack([res.state(f"w.{i + 1}") for i in range(law.N)]
                        + [res.state("theta_hat.g")])
    lo, hi = np.array(law.lo), np.array(law.hi)
    # the projection is active: weights leave Theta (into the margin delta) ...
    assert np.any(W.min(0) < lo) or np.any(W.max(0) > hi)
    # ... but not Theta_delta; 1e-7: the solver's error on the boundary, where the projected
    # flow has an equilibrium (measured 2e-9 at rtol 1e-9)
    assert np.all(W >= lo - d - 1e-7) and np.all(W <= hi + d + 1e-7)
    k0 = loop.engine.component("controller").k0
    assert res.signal("G_hat").min() >= k0 - 1e-9 > 0


def test_u_is_the_integrator_and_v_its_derivative(run):
    loop, res = run
    np.testing.assert_array_equal(res.signal("u"), res.state("z.1"))
    # z_1(t) - z_1(0) = integral of v: v has bursts faster than the 0.01-s grid, so the
    # same compiled loop is rerun over the first 3 s on a 1e-4-s grid (trapezoid rule)
    fine = simulate(loop, 3.0, dt_save=1e-4, method="dopri5", rtol=1e-10, atol=1e-12,
                    record=("u", "v"))
    t, v, z = fine.t, fine.signal("v"), fine.signal("u")
    integral = np.r_[0.0, np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))]
    assert np.max(np.abs(z - z[0] - integral)) < 1e-5
    assert np.ptp(z) > 0.2                          # u moves: the check is not 0 = 0


def test_monitor_uses_the_true_input_output_form(run):
    loop, res = run
    P = np.column_stack([res.signal("Y.d0"), res.signal("Y.d1"), res.state("z.1")])
    np.testing.assert_allclose(res.signal("F_true"), F_np(P), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.signal("approx_error"), F_np(P) - res.signal("F_hat"),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.signal("g_error"), G_np(P) - res.signal("G_hat"),
                               rtol=1e-12, atol=1e-12)


def test_loop_refuses_mismatched_parts(run, design):
    loop, _ = run
    kw = {f: getattr(loop, f) for f in ("reference", "observer", "approximator", "law")}
    ctrl = loop.controller
    nf = NormalFormPlant(_F, _G, TRUE, n=2)
    with pytest.raises(ParameterError, match="NormalFormPlant"):
        ApproximationLoop(nf, controller=ctrl, feedback="state", **kw)
    with pytest.raises(ParameterError, match="monitor"):
        ApproximationLoop(_plant(), controller=ctrl, feedback="state", **kw)
    from dataclasses import replace
    with pytest.raises(ParameterError, match="n \\+ m = 2"):
        ApproximationLoop(_plant(), controller=replace(ctrl, m=0), feedback="state",
                          monitor=_monitor(), **kw)
    with pytest.raises(ParameterError, match="m"):
        ApproximationController((4.0, 4.0), (0.1, 0.1), m=-1)
