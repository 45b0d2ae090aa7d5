"""The approximation-based loop's kernels against independent restatements of their equations
(Khalil, Lecture 4, slides 49 and 55-61; docs/equations.md A.13; the projection of A.5)."""

import numpy as np
import pytest

from adaptctl.components.approx_controller import (
    ApproximationController,
    _saturated_estimate,
    robust_control,
)
from adaptctl.components.approx_law import ApproximationLaw, _approx_law
from adaptctl.components.normal_form_plant import NormalFormPlant
from adaptctl.errors import ParameterError
from adaptctl.models import pendulum as pm

RNG = np.random.default_rng(7)


def _reference_control(e_s, YR, phi, th, f0, g0, K, PB, lam, k0, mu, robust):
    # u = (-K e + y_r^(n) - F_hat + v1) / G_hat, rho = 1 + |w|/k0,
    # v1 = -(lam rho / (1 - lam/k0)) sat(rho e'PB / (2 mu))   (slides 55-57, A.13)
    n = len(e_s)
    F_hat = f0 + phi @ th[:-1]
    G_hat = g0 + th[-1]
    w = -K @ e_s + YR[n] - F_hat
    s = PB @ e_s
    rho = 1 + abs(w) / k0
    v1 = -(lam * rho / (1 - lam / k0)) * np.clip(rho * s / (2 * mu), -1, 1) if robust else 0.0
    return np.array([(w + v1) / G_hat, F_hat, G_hat, s, v1, rho])


@pytest.mark.parametrize("robust", [True, False])
def test_control_kernel_equals_the_equations(robust):
    for _ in range(200):
        n, N = 2, int(RNG.integers(1, 30))
        e_s, YR = RNG.normal(size=n), RNG.normal(size=n + 1)
        phi, th = RNG.normal(size=N), RNG.normal(size=N + 1)
        th[-1] = RNG.uniform(0.5, 2.0)
        K, PB = RNG.uniform(0.5, 5, n), RNG.normal(size=n)
        lam, k0, mu = 0.1, 0.45, 10 ** RNG.uniform(-3, 0)
        f0, g0 = RNG.normal(), RNG.uniform(0, 1)
        got = robust_control(e_s, YR, phi, th, f0, g0, K, PB, lam, k0, mu, robust=robust)
        want = _reference_control(e_s, YR, phi, th, f0, g0, K, PB, lam, k0, mu, robust)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_control_limit_clips_u_only():
    args = (np.array([3.0, -2.0]), np.array([0.0, 0.0, 0.0]), np.ones(3), np.r_[np.ones(3), 0.5],
            0.0, 0.0, np.array([4.0, 4.0]), np.array([0.1, 0.2]), 0.1, 0.45, 0.01)
    free = robust_control(*args)
    lim = robust_control(*args, u_max=1.0)
    assert abs(free[0]) > 1.0 and lim[0] == np.sign(free[0]) * 1.0
    np.testing.assert_array_equal(lim[1:], free[1:])


def test_saturated_estimate_clips_componentwise_and_adds_the_reference():
    e = np.array([2.0, -5.0, 0.3])
    YR = np.array([1.0, 2.0, 3.0, 4.0])
    out = np.empty(6)
    _saturated_estimate(e, YR, np.array([1.0, 2.0, 0.0]), out)  # 0: no saturation
    np.testing.assert_array_equal(out, [1.0, -2.0, 0.3, 2.0, 0.0, 3.3])


def _reference_law(th, phi, u, s, gamma, gamma_g, df, dg, lo, hi):
    # A.5 with tau = 2 gamma s psi, psi = [phi; u]
    tau = 2 * s * np.r_[gamma * phi, gamma_g * u]
    d = np.r_[np.full(phi.size, df), dg]
    out = tau.copy()
    up = (th > hi) & (tau > 0)
    dn = (th < lo) & (tau < 0)
    out[up] *= 1 + (hi[up] - th[up]) / d[up]
    out[dn] *= 1 + (th[dn] - lo[dn]) / d[dn]
    return out


def test_law_kernel_equals_the_projection_of_A5():
    for _ in range(200):
        N = int(RNG.integers(1, 40))
        lo = RNG.uniform(-2, 0, N + 1)
        hi = lo + RNG.uniform(0.1, 3, N + 1)
        df, dg = RNG.uniform(0.05, 0.5, 2)
        th = RNG.uniform(lo - df, hi + df)
        phi, u, s = RNG.normal(size=N), RNG.normal(), RNG.normal()
        p = np.r_[3.0, 0.7, df, dg, lo, hi]
        out = np.empty(N + 1)
        _approx_law(th, phi, u, s, p, out)
        np.testing.assert_allclose(out, _reference_law(th, phi, u, s, 3.0, 0.7, df, dg, lo, hi),
                                   rtol=1e-13, atol=1e-15)


def test_projected_weights_never_leave_omega_delta():
    # explicit Euler on theta' = Proj(tau) with adversarial tau: theta stays in [lo - d, hi + d]
    N = 50
    lo, hi = -np.ones(N + 1), np.ones(N + 1)
    law = ApproximationLaw(tuple(np.zeros(N + 1)), tuple(lo), tuple(hi), gamma=5.0,
                           gamma_g=5.0, delta_f=0.1, delta_g=0.1)
    th = np.zeros(N + 1)
    for k in range(20000):
        phi = np.sign(np.sin(0.001 * k + np.arange(N))) * 3.0
        th = th + 1e-3 * law.dynamics(th, phi, 2.0, 1.0)
    assert np.all(th <= 1.1 + 1e-9) and np.all(th >= -1.1 - 1e-9)
    assert np.max(np.abs(th)) > 1.05  # the test pushed into the margin


def test_law_refuses_initial_weights_outside_theta():
    with pytest.raises(ParameterError, match="theta_hat\\(0\\) must lie in Theta"):
        ApproximationLaw((0.0, 3.0), (-1.0, 0.5), (1.0, 2.0), 1.0, 1.0, 0.1, 0.1)
    with pytest.raises(ParameterError, match="Theta is empty"):
        ApproximationLaw((0.0, 1.0), (1.0, 0.5), (1.0, 2.0), 1.0, 1.0, 0.1, 0.1)


def test_controller_refuses_lambda_not_below_k0():
    with pytest.raises(ParameterError, match="lambda < k0"):
        ApproximationController((4.0, 4.0), (0.1, 0.2), lam=0.5, k0=0.45)


def test_pendulum_plant_vector_field():
    plant = NormalFormPlant(pm.pendulum_F, pm.pendulum_G, pm.TRUE)
    x, u = np.array([0.3, -1.2]), 2.5
    F = -9.81 * np.sin(0.3) - 0.5 * (-1.2) - 1.0 * np.tanh(-1.2 / 0.5)
    np.testing.assert_allclose(plant.dynamics(x, u), [-1.2, F + 1.0 * u], rtol=1e-14)
    np.testing.assert_allclose(pm.F_numpy(x[None, :]), [F], rtol=1e-14)
