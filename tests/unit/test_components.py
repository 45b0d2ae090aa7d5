"""Components against hand-written formulas (slides 21, 26-29)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adaptctl.components import (
    CertaintyEquivalenceController,
    HighGainObserver,
    LinearReferenceModel,
    SineCommand,
    SinusoidReference,
)
from adaptctl.errors import ParameterError
from adaptctl.models.servo import servo_model
from adaptctl.scenarios.khalil_ex1 import design, slide29_phi, slide29_psi

D = design(0.7, 1.0, 0.5)
f = st.floats(-5, 5)


@settings(max_examples=200)
@given(e=st.tuples(f, f), yr=st.tuples(f, f, f), ah=st.floats(-2, 2), ch=st.floats(1, 3))
def test_generic_psi_phi_equal_slide29(e, yr, ah, ch):
    ctl = CertaintyEquivalenceController(servo_model(), K=tuple(D["K"]), P=D["P"])
    out = ctl.evaluate(e, yr, (ah, ch))
    psi = slide29_psi(e, yr[1], yr[2], ah, ch)
    assert out["psi"] == pytest.approx(psi, rel=1e-12, abs=1e-12)
    assert np.allclose(out["phi"], slide29_phi(e, yr[1], psi), rtol=1e-12, atol=1e-12)


def test_two_e_Pb_is_e1_plus_2e2():
    # spec Part C item 4: 2 e'Pb = 2 alpha (e1 + 2 e2 / omega) = e1 + 2 e2
    ctl = CertaintyEquivalenceController(servo_model(), K=tuple(D["K"]), P=D["P"])
    assert np.allclose(ctl.Pb2, [1.0, 2.0])


def test_saturation_clips_psi_and_phi():
    ctl = CertaintyEquivalenceController(servo_model(), K=tuple(D["K"]), P=D["P"], S=10.1,
                                         S_phi=(10.0, 32.2))
    out = ctl.evaluate((1.0, 50.0), (0, 0, 0), (0.0, 1.1))
    assert out["psi"] < -10.1 and out["psi_s"] == -10.1
    assert np.all(np.abs(out["phi_s"]) <= [10.0, 32.2])
    assert np.allclose(out["phi_s"], np.clip(out["phi"], [-10, -32.2], [10, 32.2]))


def test_observer_is_linear_chain_with_gains_over_eps():
    obs = HighGainObserver((2, 4, 3), 0.01)
    rng = np.random.default_rng(1)
    xh, e1 = rng.normal(size=3), 0.3
    H = np.array([2 / 0.01, 4 / 0.01**2, 3 / 0.01**3])
    want = np.array([xh[1], xh[2], 0.0]) + H * (e1 - xh[0])
    assert np.allclose(obs.dynamics(xh, e1), want)


def test_observer_error_poles_by_jacobian():
    """Error dynamics of the kernel on a linear chain have poles roots(alpha)/eps."""
    obs = HighGainObserver((1, 1), 0.01)
    J = np.column_stack([obs.dynamics(np.eye(2)[i], 0.0) for i in range(2)])
    assert np.allclose(np.sort_complex(np.linalg.eigvals(J)),
                       np.sort_complex(np.roots([1, 1, 1]) / 0.01))


def test_reference_model_provides_second_derivative():
    ref = LinearReferenceModel.second_order(0.7, 1.0, SineCommand())
    YR = ref.evaluate(0.5, (0.2, -0.1), 2)
    assert np.allclose(YR, [0.2, -0.1, -1.4 * -0.1 - 0.2 + np.sin(0.5)])


def test_sinusoid_reference_derivatives():
    ref = SinusoidReference(0.1, 1.0)
    YR = ref.evaluate(0.3, n=3)
    t = 0.3
    assert np.allclose(YR, 0.1 * np.array([np.sin(t), np.cos(t), -np.sin(t), -np.cos(t)]))


def test_bad_eps_is_refused():
    with pytest.raises(ParameterError, match="epsilon"):
        HighGainObserver((1, 1), 0.0)
    with pytest.raises(ParameterError, match="epsilon"):
        HighGainObserver((1, 1), -0.01)
