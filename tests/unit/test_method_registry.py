"""Every integration method in the registry through the same checks (cf. diffrax's solver
registry tests): its convergence order at fixed steps, the order of its dense output, the
consistency of its coefficients, and, for the adaptive ones, error proportional to the
tolerance. A method added to ``METHODS`` is tested without editing this file."""

import numpy as np
import pytest

from adaptctl.sim import ClosedLoop
from adaptctl.sim.ode import VectorField
from adaptctl.sim.simulate import run_compiled
from adaptctl.sim.tableaus import METHODS
from tests.unit.kernels_for_tests import forced_decay, oscillator, riccati_cos, stiff_tracking

ALL = sorted(METHODS)
ADAPTIVE = sorted(n for n, t in METHODS.items() if t.adaptive)

_LOOP = ClosedLoop((VectorField(riccati_cos, (0.5,)),))


def _exact(t):
    return 1.0 / (2.0 - np.sin(t))


def _run(method, t_eval, *, h=1e-2, fixed=False, rtol=1e-6, atol=1e-9, loop=_LOOP, p=None,
         max_step=None):
    mod = loop.compile()
    return run_compiled(mod, loop.initial_state(), loop.param_vector() if p is None else p,
                        t_eval=t_eval, loop=loop, method=method, h=h, fixed=fixed, rtol=rtol,
                        atol=atol, bounds=np.inf, max_step=max_step)


def _slope(hs, errs):
    return np.polyfit(np.log(hs), np.log(errs), 1)[0]


_OSC = ClosedLoop((VectorField(oscillator, (1.0, 0.0), (2.0,)),))
_FORCED = ClosedLoop((VectorField(forced_decay, (0.0,), (1.0,)),))
_PROBLEMS = {
    # x'' = -4 x: x = cos 2t
    "oscillator": (_OSC, lambda t: np.cos(2 * t)),
    # x' = -x + sin t (non-autonomous: Rosenbrock's df/dt term): x = (sin t - cos t + e^-t)/2
    "forced": (_FORCED, lambda t: (np.sin(t) - np.cos(t) + np.exp(-t)) / 2),
}


@pytest.mark.parametrize("problem", sorted(_PROBLEMS))
@pytest.mark.parametrize("name", ALL)
def test_fixed_step_order(name, problem):
    """Max global error over the step points ~ h^order, against the closed form."""
    tab = METHODS[name]
    loop, exact = _PROBLEMS[problem]
    T = 10.0
    hs = T / np.array([50, 100, 200])
    errs = []
    for h in hs:
        t = np.linspace(0.0, T, int(round(T / h)) + 1)  # fixed steps land on every point
        res = _run(name, t, h=h, fixed=True, loop=loop)
        errs.append(np.max(np.abs(res.states[:, 0] - exact(t))))
    slope = _slope(hs, errs)
    if problem == "oscillator":
        # linear and autonomous: a step is the method's stability function R(h lambda) (the
        # Jacobian is exact), which may match exp to one order more (rodas5p: 6); the
        # non-autonomous "forced" problem, through df/dt, shows the order itself
        assert tab.order - 0.2 < slope < tab.order + 1.2, (name, errs)
    else:
        assert abs(slope - tab.order) < 0.2, (name, errs)


#: save points inside every step: two (the interpolation weights formed per point) and five
#: (the driver forms the interpolant's coefficients once per step, POLY_FROM = 3)
FRACTIONS = {"per point": (0.37, 0.81), "per step": (0.1, 0.3, 0.5, 0.7, 0.9)}


@pytest.mark.parametrize("fractions", sorted(FRACTIONS))
@pytest.mark.parametrize("name", ADAPTIVE)
def test_dense_output_order(name, fractions):
    """Between the steps (off the step points) the error is h^min(order, dense_order + 1)."""
    tab = METHODS[name]
    T = 3.0
    hs = np.array([T / 12, T / 24, T / 48])
    errs = []
    for h in hs:
        # save at these fractions of every step: never on a step point
        tq = np.sort(np.concatenate([np.arange(0, T - 1e-9, h) + f * h
                                     for f in FRACTIONS[fractions]]))
        t_eval = np.concatenate([[0.0], tq])
        # the steps are exactly h: integrate on the step grid and interpolate from the
        # driver's dense output (adaptive, loose
        # tolerances: a step never rejected, h forced by the tolerances being huge)
        res = _run(name, t_eval, h=h, rtol=1e3, atol=1e3, max_step=h)
        assert res.stats["rejected_steps"] == 0
        errs.append(np.max(np.abs(res.states[1:, 0] - _exact(res.t[1:]))))
    expect = min(tab.order, tab.dense_order + 1)
    assert _slope(hs, errs) > expect - 0.35, (name, errs)


@pytest.mark.parametrize("name", ADAPTIVE)
def test_the_two_ways_of_evaluating_the_dense_output_agree(name):
    """A step with many save points evaluates the interpolant from coefficients formed once
    (Horner); with fewer, from weights formed per point. Same polynomial: same values to
    rounding, at the save times the two grids share."""
    T, h = 3.0, 0.25
    steps = np.arange(0, T - 1e-9, h)
    few = np.concatenate([[0.0], np.sort(np.concatenate([steps + f * h for f in (0.3, 0.7)]))])
    many = np.concatenate([[0.0], np.sort(np.concatenate(
        [steps + f * h for f in (0.1, 0.3, 0.5, 0.7, 0.9)]))])
    a = _run(name, few, h=h, rtol=1e3, atol=1e3, max_step=h)
    b = _run(name, many, h=h, rtol=1e3, atol=1e3, max_step=h)
    # the last step ends on each grid's own last save time: compare before it
    early = few < steps[-1]
    shared = np.isin(np.round(many, 12), np.round(few[early], 12)) & (many < steps[-1])
    assert shared.sum() == early.sum() > 20
    assert np.max(np.abs(b.states[shared, 0] - a.states[early, 0])) < 1e-14


@pytest.mark.parametrize("name", ADAPTIVE)
def test_dense_output_is_continuous(name):
    """At theta = 1 the interpolant is the step's new solution: sum_q P[s, q] equals the
    propagated weight of stage s."""
    tab = METHODS[name]
    assert np.allclose(tab.P.sum(axis=1), tab.b, atol=1e-12)


@pytest.mark.parametrize("name", ADAPTIVE)
def test_error_follows_the_tolerance(name):
    """Tighter tolerances give smaller errors, and the error stays within a modest multiple
    of the tolerance (scipy's test style: error normalised by the tolerance)."""
    t = np.linspace(0.0, 6.0, 61)
    errs = []
    for rtol in (1e-4, 1e-6, 1e-8):
        res = _run(name, t, h=1e-3, rtol=rtol, atol=rtol * 1e-2)
        assert res.status == "ok"
        errs.append(np.max(np.abs(res.states[:, 0] - _exact(t))))
        assert errs[-1] < 50 * rtol, (name, rtol, errs[-1])
    assert errs[0] > errs[1] > errs[2]


def test_explicit_tableaus_are_consistent():
    for tab in METHODS.values():
        if tab.family != "explicit":
            continue
        assert np.isclose(tab.b.sum(), 1.0)
        assert np.allclose(tab.A.sum(axis=1), tab.c)  # row-sum condition
        if tab.adaptive:
            assert np.isclose(tab.e.sum(), 0.0)


def test_dopri5_dense_matrix_is_scipys():
    rk = pytest.importorskip("scipy.integrate._ivp.rk")
    assert np.allclose(METHODS["dopri5"].P, rk.RK45.P, rtol=1e-14, atol=1e-15)


def test_rosenbrock_is_l_stable_on_a_stiff_problem():
    """Prothero-Robinson with lam = 1e6 and steps 1e5 times 1/lam: an explicit method
    blows up, an L-stable Rosenbrock method stays on x = cos t."""
    loop = ClosedLoop((VectorField(stiff_tracking, (1.0,), (1e6,)),))
    t = np.linspace(0.0, 5.0, 51)
    for name, tab in METHODS.items():
        if tab.family != "rosenbrock":
            continue
        res = _run(name, t, h=0.1, fixed=True, loop=loop)
        assert np.max(np.abs(res.states[:, 0] - np.cos(t))) < 1e-5
        # adaptive: a few dozen steps, accurate at the step points (the end point here)
        res = _run(name, np.array([0.0, 5.0]), h=1e-3, rtol=1e-6, atol=1e-9, loop=loop)
        assert res.status == "ok" and res.stats["steps"] < 100
        assert abs(res.states[-1, 0] - np.cos(5.0)) < 1e-6
