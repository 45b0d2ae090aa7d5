"""The compiled driver against ODEs with closed-form solutions."""

import numpy as np

from adaptctl.sim.ode import solve_ode
from adaptctl.sim.tableaus import DOPRI5, RK4
from tests.unit.kernels_for_tests import blow_up, forced_decay, oscillator


def _osc_error(h, method="rk4", **kw):
    t = np.linspace(0.0, 10.0, 11)
    res = solve_ode(oscillator, [1.0, 0.0], [2.0], t_eval=t, method=method, h=h, **kw)
    exact = np.column_stack([np.cos(2 * t), -2 * np.sin(2 * t)])
    return np.max(np.abs(res.states - exact))


def test_tableaus_are_consistent():
    for tab in (RK4, DOPRI5):
        assert np.isclose(tab.b.sum(), 1.0)
        assert np.allclose(tab.A.sum(axis=1), tab.c)  # row-sum condition
        assert np.allclose(np.triu(tab.A), 0.0)  # explicit
    assert np.isclose(DOPRI5.e.sum(), 0.0)


def test_rk4_is_fourth_order():
    e1, e2 = _osc_error(0.02), _osc_error(0.01)
    assert 14.0 < e1 / e2 < 18.0  # 2^4 = 16


def test_dopri5_meets_tolerance_and_converges():
    errs = [_osc_error(1e-3, "dopri5", rtol=r, atol=r * 1e-3) for r in (1e-5, 1e-7, 1e-9)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-7


def test_forced_decay_rk4_matches_closed_form():
    lam = 50.0
    t = np.linspace(0, 5, 501)
    res = solve_ode(forced_decay, [0.0], [lam], t_eval=t, h=1e-3)
    exact = (lam * np.sin(t) - np.cos(t) + np.exp(-lam * t)) / (1 + lam**2)
    assert np.max(np.abs(res.states[:, 0] - exact)) < 1e-9


def test_nonfinite_stop_keeps_partial_trajectory_and_names_state():
    t = np.linspace(0, 2, 201)
    res = solve_ode(blow_up, [1.0], t_eval=t, h=1e-3, bounds=1e6)
    assert res.status in ("bound", "nonfinite")
    assert "x0" in res.message
    assert 0.99 < res.t[-1] < 1.01
    ok = res.t < 0.95
    assert np.allclose(res.states[ok, 0], 1 / (1 - res.t[ok]), rtol=1e-6)


def test_dopri5_dense_output_between_steps():
    """Save points far denser than the steps come from the 4th-order continuous extension."""
    t = np.linspace(0.0, 10.0, 5001)
    res = solve_ode(oscillator, [1.0, 0.0], [2.0], t_eval=t, method="dopri5", rtol=1e-9,
                    atol=1e-12)
    assert res.stats["steps"] < t.size / 2  # most save points are interpolated
    exact = np.column_stack([np.cos(2 * t), -2 * np.sin(2 * t)])
    assert np.max(np.abs(res.states - exact)) < 1e-7
