"""Calibration gains profiled out in closed form: the optimum of the full problem,
and for peaks the same as adding (e m)^2 to each variance."""

import numpy as np
import pytest
from scipy.optimize import minimize

from granchan.errors import ConfigError
from granchan.fitting.gains import Calibration


def parts_of(rng, sensors=6, samples=4):
    model = [rng.uniform(50, 100, samples) for _ in range(sensors)]
    data = [m * rng.uniform(0.9, 1.1) + rng.normal(0, 1, samples) for m in model]
    sigma = [np.full(samples, 1.5) for _ in range(sensors)]
    return list(zip(model, data, sigma))


@pytest.mark.parametrize("gain_error, free_gain", [(0.03, False), (0.0, True), (0.05, True)])
def test_closed_form_gains_minimise_the_full_chi_square(gain_error, free_gain):
    parts = parts_of(np.random.default_rng(1))
    calibration = Calibration(gain_error, free_gain)
    best = float(np.sum(calibration.residuals(parts) ** 2))

    def chi2(x):
        overall = x[0] if free_gain else 1.0
        gains = x[1:] if gain_error > 0 else np.ones(len(parts))
        total = sum(np.sum(((overall * g * m - d) / s) ** 2) for (m, d, s), g in zip(parts, gains))
        return total + (np.sum(((gains - 1) / gain_error) ** 2) if gain_error > 0 else 0.0)

    brute = minimize(chi2, np.ones(1 + len(parts)), method="BFGS", options={"gtol": 1e-9})
    assert best == pytest.approx(brute.fun, rel=1e-6)
    assert best <= brute.fun + 1e-9


def test_peak_gains_equal_inflated_variances():
    """One value per sensor: profiling g_k ~ N(1, e^2) out gives residuals whose squares
    sum to sum (m - d)^2 / (sigma^2 + e^2 m^2), the marginal likelihood's chi2."""
    rng = np.random.default_rng(2)
    model, data, sigma = rng.uniform(50, 100, 8), rng.uniform(50, 100, 8), rng.uniform(1, 3, 8)
    parts = [(model[k:k + 1], data[k:k + 1], sigma[k:k + 1]) for k in range(8)]
    e = 0.03
    profiled = np.sum(Calibration(e).residuals(parts) ** 2)
    assert profiled == pytest.approx(np.sum((model - data) ** 2 / (sigma**2 + (e * model) ** 2)))
    assert np.sum(Calibration().residuals(parts) ** 2) == pytest.approx(
        np.sum(((model - data) / sigma) ** 2))


def test_free_gain_sees_only_the_attenuation():
    """Data that are the model times 1.2 fit perfectly with a free overall gain."""
    rng = np.random.default_rng(3)
    parts = [(m, 1.2 * m, s) for m, _, s in parts_of(rng)]
    calibration = Calibration(free_gain=True)
    assert calibration.gains(parts)[0] == pytest.approx(1.2)
    assert np.sum(calibration.residuals(parts) ** 2) == pytest.approx(0.0, abs=1e-18)
    assert calibration.fitted_gains == 1 and Calibration(0.03).fitted_gains == 0


def test_bad_gain_error():
    for bad in (-0.1, 0.9):
        with pytest.raises(ConfigError, match="--gain-error"):
            Calibration(bad)
