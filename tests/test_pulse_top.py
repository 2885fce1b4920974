"""The least-squares pulse top: exact for a parabola, unbiased under white noise
where the largest sample (and the 3-point parabola through it) is not."""

import numpy as np
import pytest

from granchan.analysis import find_peaks
from granchan.analysis.pulse_top import top_fit_peak, top_fit_peaks


def solitary_pulse(time, peak_time, width):
    """A Hertzian solitary-wave-like pulse, sech^4 in shape, peak 1 at peak_time."""
    return np.cosh((time - peak_time) / width) ** -4


def test_a_parabolic_top_is_recovered_exactly():
    time = np.arange(0, 200) * 1e-6
    trace = np.maximum(250.0 - 1e11 * (time - 101.3e-6) ** 2, 0.0)
    value, at = top_fit_peak(time, trace)
    assert value == pytest.approx(250.0, rel=1e-12) and at == pytest.approx(101.3e-6, rel=1e-9)


def test_white_noise_does_not_bias_the_peak():
    """0.5% white noise, 1 us sampling, a pulse ~50 us wide at half height (as on the
    paper's chain): over 2000 draws the mean error of the top fit stays within 0.2%
    of the peak (its own model error and the sampling error of the mean included),
    while the largest sample overshoots by ~0.4%."""
    rng = np.random.default_rng(3)
    errors, largest, three_point = [], [], []
    for _ in range(2000):
        time = (np.arange(0, 300) + rng.uniform()) * 1e-6
        trace = solitary_pulse(time, 150e-6, 40e-6) + 0.005 * rng.standard_normal(len(time))
        errors.append(top_fit_peak(time, trace)[0] - 1.0)
        largest.append(trace.max() - 1.0)
        three_point.append(float(find_peaks(time, trace)[0]) - 1.0)
    mean, sem = np.mean(errors), np.std(errors) / np.sqrt(len(errors))
    assert abs(mean) + 3 * sem < 0.002
    assert np.mean(largest) > 0.003 and np.mean(three_point) > 0.003  # the bias fixed here
    assert np.std(errors) < 0.003  # and no worse a scatter than one sample's noise


def test_coarse_samples_and_edges():
    time = np.array([0.0, 1.0, 2.0, 3.0])
    value, at = top_fit_peak(time, np.array([0.0, 2.0, 1.0, 0.0]))
    assert (value, at) == pytest.approx(tuple(float(x) for x in find_peaks(time,
                                                                          [0.0, 2.0, 1.0, 0.0])))
    assert top_fit_peak(time, np.array([3.0, 2.0, 1.0, 0.0])) == (3.0, 0.0)  # largest first
    assert top_fit_peak(time, np.array([0.0, 1.0, 2.0, 0.0]))[1] > 1.5  # coarse top: 3 points
    assert top_fit_peak([0.0, 1.0], [1.0, 2.0]) == (2.0, 1.0)
    flat = top_fit_peak(time, np.zeros(4))
    assert np.isfinite(flat[0]) and np.isfinite(flat[1])
    peaks, times = top_fit_peaks(time, np.column_stack([[0, 2, 1, 0], [0, 1, 2, 0]]))
    assert peaks.shape == times.shape == (2,) and times[0] < times[1]
