"""The smooth-control measures of adaptctl.analysis.chattering against signals whose
answer is known: a sine below and above the cut-off, a square and a triangle wave, a ramp."""

import numpy as np
import pytest

from adaptctl.analysis.chattering import (high_frequency_power_share, sign_changes_per_s,
                                          smoothness, total_variation_per_s)
from adaptctl.errors import ParameterError

T = np.arange(0.0, 20.0 + 1e-9, 1e-3)  # 1 ms grid, 20 s: whole periods of every f below


@pytest.mark.parametrize("f,share", [(1.0, 0.0), (3.0, 0.0), (12.0, 1.0), (33.0, 1.0)])
def test_a_pure_sine_is_all_below_or_all_above_the_cut_off(f, share):
    u = 2.0 + 5.0 * np.sin(2 * np.pi * f * T[:-1])  # exactly 20 f periods: no leakage
    assert high_frequency_power_share(T[:-1], u, cutoff_hz=5.0) == pytest.approx(share, abs=1e-9)


def test_a_sum_of_sines_splits_its_power_by_the_squared_amplitudes():
    t = T[:-1]
    u = 3.0 * np.sin(2 * np.pi * 1.0 * t) + 1.0 * np.sin(2 * np.pi * 30.0 * t)
    assert high_frequency_power_share(t, u, cutoff_hz=5.0) == pytest.approx(1 / 10, rel=1e-9)


def test_the_share_is_taken_on_the_save_grid_after_t0():
    t = np.arange(0.0, 20.0, 0.01)  # a 10 ms save grid
    u = np.where(t < 10.0, np.sin(2 * np.pi * 20.0 * t), np.sin(2 * np.pi * 1.0 * t))
    assert high_frequency_power_share(t, u, t0=10.0) < 1e-6
    assert high_frequency_power_share(t, u) > 0.4


def test_a_square_wave_changes_the_sign_of_du_twice_a_period():
    f = 2.0
    u = np.sign(np.sin(2 * np.pi * f * T + 0.1))  # edges off the grid points
    # du is +, 0, ..., -, 0, ...: one sign change per edge after the first
    assert sign_changes_per_s(T, u) == pytest.approx(2 * f, rel=0.03)


@pytest.mark.parametrize("f", [0.5, 4.0, 33.0])
def test_a_sine_has_two_extrema_a_period(f):
    u = np.sin(2 * np.pi * f * T + 0.3)
    assert sign_changes_per_s(T, u) == pytest.approx(2 * f, rel=0.03)


def test_a_coarser_save_grid_is_resampled_and_stated():
    t = np.arange(0.0, 20.0 + 1e-9, 0.01)
    u = np.sin(2 * np.pi * 3.0 * t)
    out = smoothness(t, u, t0=5.0)
    assert out["u_sign_changes_per_s"] == pytest.approx(6.0, rel=0.03)
    assert out["u_smoothness"]["resampled"] and out["u_smoothness"]["hf_grid_s"] == pytest.approx(0.01)
    assert out["u_smoothness"]["window_s"] == [5.0, pytest.approx(20.0)]
    assert out["u_hf_power_share"] < 1e-3  # 3 Hz is below 5 Hz


def test_total_variation_of_a_ramp_and_of_a_sine():
    assert total_variation_per_s(T, 7.0 * T - 3.0) == pytest.approx(7.0, rel=1e-9)
    assert total_variation_per_s(T, -2.0 * T) == pytest.approx(2.0, rel=1e-9)
    A, f = 1.5, 2.0  # 4 A f over whole periods
    assert total_variation_per_s(T, A * np.sin(2 * np.pi * f * T)) == pytest.approx(4 * A * f, rel=1e-4)


def test_a_constant_has_no_high_frequency_power_and_no_sign_changes():
    u = np.full_like(T, 3.0)
    assert high_frequency_power_share(T, u) == 0.0
    assert sign_changes_per_s(T, u) == 0.0 and total_variation_per_s(T, u) == 0.0


def test_bad_inputs_are_refused():
    with pytest.raises(ParameterError):
        sign_changes_per_s([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ParameterError):
        total_variation_per_s(T, T, grid=0.0)
    with pytest.raises(ParameterError):
        high_frequency_power_share(T, T, t0=T[-1])


def test_the_measures_stop_at_an_early_stops_nan_tail():
    # a run that stopped early leaves NaN after its last state: measured up to there
    from adaptctl.analysis import chattering as ch

    t = np.arange(0.0, 4.0, 1e-3)
    u = np.sin(2 * np.pi * 0.15 * t)
    cut = u.copy()
    cut[3000:] = np.nan
    full = ch.sign_changes_per_s(t[:3000], u[:3000])
    assert ch.sign_changes_per_s(t, cut) == full
    assert np.isfinite(ch.total_variation_per_s(t, cut))
