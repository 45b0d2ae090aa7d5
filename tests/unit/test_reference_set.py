"""The reference's closed forms against an independent integration, and the set Y_R (slide 3)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adaptctl.analysis import reference_bounds
from adaptctl.analysis.reference_set import reference_trajectory
from adaptctl.components import (
    ConstantCommand,
    LinearReferenceModel,
    MultiSineCommand,
    MultiSineReference,
    SineCommand,
    SinusoidReference,
)

LAM = 4.0
MODELS = {
    "flexjoint": (LinearReferenceModel((4 * LAM, 6 * LAM**2, 4 * LAM**3, LAM**4), LAM**4,
                                       MultiSineCommand((2.5, 1.0, 0.5), (0.7, 1.7, 3.1))), 4),
    "ex1": (LinearReferenceModel.second_order(0.7, 1.0, SineCommand(1.0, 1.0)), 2),
    "x0, phase, offset": (LinearReferenceModel((1.4, 1.0), 1.0, SineCommand(1.0, 2.0, 0.3, 0.5),
                                               (0.7, -0.2)), 2),
    "constant": (LinearReferenceModel((3.0, 2.0), 2.0, ConstantCommand(1.5), (0.1, 0.0)), 2),
    "phases": (LinearReferenceModel((2.0, 1.0), 1.0,
                                    MultiSineCommand((1.0, 0.3), (0.5, 2.0), (0.1, 1.0), 0.2)), 1),
}


def _integrated(ref, t, n):
    """Y_R by integrating the model's ODE in plain Python (independent of the closed form)."""
    a, b0 = np.asarray(ref.den), ref.gain

    def rhs(tk, x):
        return np.concatenate([x[1:], [b0 * ref.command(tk) - a @ x[::-1]]])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.asarray(ref.x0, float), t_eval=t, method="DOP853",
                    rtol=1e-12, atol=1e-13)
    X = sol.y.T
    top = np.array([b0 * ref.command(tk) for tk in t]) - X[:, ::-1] @ a
    return np.column_stack([X, top])[:, : n + 1]


@pytest.mark.parametrize("name", list(MODELS))
def test_closed_form_trajectory_equals_the_integrated_one(name):
    ref, n = MODELS[name]
    t = np.linspace(0.0, 30.0, 3001)
    got, want = reference_trajectory(ref, t, n), _integrated(ref, t, n)
    assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want))


@pytest.mark.parametrize("name", list(MODELS))
def test_bounds_hold_far_beyond_any_horizon(name):
    ref, n = MODELS[name]
    b = reference_bounds(ref, n)
    t = np.linspace(0.0, 4000.0, 800_001)
    sup = np.max(np.abs(reference_trajectory(ref, t, n)), axis=0)
    assert np.all(sup <= b)
    if name != "flexjoint":  # three incommensurate sines need far longer to line up
        # not loose either: within the 5 % sampling margin of what is reached
        assert np.all(b <= 1.06 * sup + 1e-12)


def test_horizon_does_not_change_the_bounds():
    ref, n = MODELS["flexjoint"]
    assert np.array_equal(reference_bounds(ref, n, 10.0), reference_bounds(ref, n, 1500.0))


def test_sinusoids_have_their_exact_suprema():
    assert reference_bounds(SinusoidReference(0.1, 1.0), 3) == pytest.approx([0.1] * 4)
    got = reference_bounds(MultiSineReference((0.8, -0.4), (1.0, 2.3), offset=0.5), 2)
    assert got == pytest.approx([0.5 + 0.8 + 0.4, 0.8 + 0.4 * 2.3, 0.8 + 0.4 * 2.3**2])
