"""Measurement noise: seeded, held at its rate, a pure function of (seed, sample index)."""

import numpy as np
import pytest

from adaptctl.components.noise import MeasurementNoise, noise_samples
from adaptctl.errors import ParameterError
from adaptctl.scenarios import get


def _run(over, record=("y", "y_meas")):
    sc = get("khalil-ex1-unknown")
    setup, _ = sc.build({"T": "5", "dt_save": "1e-4", **over})
    return sc.simulate(setup, record=list(record))


def test_same_seed_same_run_and_a_held_gaussian_of_the_given_std():
    a = _run({"noise_std": "0.01", "seed": "7"})
    b = _run({"noise_std": "0.01", "seed": "7"})
    c = _run({"noise_std": "0.01", "seed": "8"})
    assert np.array_equal(a.signals, b.signals)
    assert not np.array_equal(a.signals, c.signals)
    n = a.signal("y_meas") - a.signal("y")
    # held over 1 ms hold intervals: 10 save points of 0.1 ms share one value
    k = np.floor(a.t * 1000 + 1e-9).astype(int)
    for j in (0, 1, 2500, 4998):
        assert np.ptp(n[k == j]) < 1e-15
    # the sample of interval k is the generator's n_k: a pure function of (seed, k)
    first = np.array([n[k == j][0] for j in range(4999)])
    assert np.allclose(first, noise_samples(7, np.arange(4999), 0.01), atol=1e-15)
    assert abs(first.mean()) < 4 * 0.01 / np.sqrt(first.size)
    assert first.std() == pytest.approx(0.01, rel=0.05)


def test_uniform_noise_stays_in_its_bound_and_zero_noise_changes_nothing():
    u = noise_samples(3, np.arange(20000), std=0.0, bound=0.5)
    assert np.max(np.abs(u)) <= 0.5 and u.std() == pytest.approx(0.5 / np.sqrt(3), rel=0.03)
    quiet = _run({})
    assert np.array_equal(quiet.signal("y_meas"), quiet.signal("y"))


def test_noise_is_amplified_by_a_faster_observer():
    """High-gain observers trade noise for speed: with noise, a smaller eps gives a larger
    tracking error after the transient; without noise it does not."""
    sc = get("khalil-ex1-unknown")

    def rms_e(eps, std):
        setup, _ = sc.build({"T": "20", "eps": str(eps), "noise_std": str(std)})
        loop = setup.loop
        res = sc.simulate(setup, record="none", reductions=loop.summary_reductions(20.0))
        return res.reductions["rms_e"]

    # measured: 0.0031 at eps = 0.01 and 0.19 at eps = 0.002 with noise std 1e-3;
    # 0.0020 and 0.0018 without noise (the estimates are still converging at t = 20)
    assert rms_e(0.002, 1e-3) > 10 * rms_e(0.01, 1e-3)
    assert rms_e(0.002, 0.0) <= rms_e(0.01, 0.0)


@pytest.mark.parametrize("kwargs", [{"std": -1.0}, {"rate": 0.0}, {"seed": -1}, {"seed": 2.5},
                                    {"bound": float("nan")}])
def test_bad_noise_settings_are_refused(kwargs):
    with pytest.raises(ParameterError):
        MeasurementNoise(**kwargs)
