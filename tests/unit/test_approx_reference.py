"""The approximation scenarios' persistently exciting reference (reference = multisine):
its derivative bounds, which the design's box X uses, and y_r'(0) as for the sine."""

import numpy as np
import pytest

from adaptctl.scenarios.approximation import (MULTISINE_RATIOS, MULTISINE_WEIGHTS, _reference,
                                              _yr0, _yr_bounds)


@pytest.mark.parametrize("A,w", [(1.0, 1.0), (0.5, 2.0)])
def test_the_multisine_bounds_hold_and_are_nearly_reached(A, w):
    v = {"amplitude": A, "frequency": w, "reference": "multisine"}
    ref = _reference(v)
    t = np.linspace(0.0, 400.0, 40001)
    Y = np.array([ref.evaluate(tk, n=2) for tk in t])  # y_r, y_r', y_r''
    bound = [sum(A * a * (w * r) ** i for a, r in zip(MULTISINE_WEIGHTS, MULTISINE_RATIOS))
             for i in range(3)]
    assert np.all(np.abs(Y) <= np.array(bound) + 1e-12)
    assert np.all(np.abs(Y).max(axis=0) >= 0.97 * np.array(bound))  # quasi-periodic: nearly
    np.testing.assert_allclose(_yr_bounds(v, 2)[:, 1], bound[:2], rtol=1e-15)
    # a_1 + a_2 r_2 = 1: y_r'(0) = A w, as for the sine, so e(0) is unchanged
    assert _yr0(v, 2) == pytest.approx([0.0, A * w], abs=1e-15)
    np.testing.assert_allclose(ref.evaluate(0.0, n=1), [0.0, A * w], atol=1e-15)
