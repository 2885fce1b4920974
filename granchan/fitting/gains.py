"""Sensor calibration in the error model: per-sensor gains and an overall gain.

A sensor's N/V factor is known only to its calibration's accuracy, and that
error is the same in every trial, so the trial scatter cannot reveal it.
With ``gain_error`` e > 0 (``granchan fit --gain-error``) each sensor k gets
a gain g_k, a nuisance parameter with the Gaussian prior g_k ~ N(1, e^2):
the model of sensor k is g_k m_k and the residuals gain one prior term per
sensor,

    chi2 = sum_k [ sum_i ((g_k m_ki - d_ki) / sigma_ki)^2 + ((g_k - 1) / e)^2 ].

With ``free_gain`` (``--free-gain``) one overall gain G multiplies every
model value, with no prior (the absolute calibration is unknown: only the
attenuation from sensor to sensor informs the fit); it costs one degree of
freedom. For given constants the gains enter linearly, so they are solved
in closed form at every evaluation (variable projection: with
a_k = sum m^2 / sigma^2 and b_k = sum m d / sigma^2,
g_k = (G b_k + 1 / e^2) / (G^2 a_k + 1 / e^2), G = sum b_k / sum a_k without
sensor gains; with both, chi2 is minimised over G by a bounded scalar search
with g_k(G) in closed form). The Jacobian of these
profiled residuals with respect to the constants gives the constants'
covariance with the gains marginalised (the Schur complement), so the
reported standard errors include what the calibration allows. For the peak
target this is the same as adding (e m_k)^2 to each sensor's variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from granchan.errors import ConfigError

MAX_GAIN_ERROR = 0.5


@dataclass(frozen=True)
class Calibration:
    """How uncertain the sensors' gains are (module docstring)."""

    gain_error: float = 0.0  # relative standard deviation of each sensor's gain; 0: exact
    free_gain: bool = False  # one unknown overall gain

    def __post_init__(self):
        if not 0 <= self.gain_error <= MAX_GAIN_ERROR:
            raise ConfigError(f"--gain-error: expected a relative calibration uncertainty from "
                              f"0 to {MAX_GAIN_ERROR:g}, got {self.gain_error:g}")

    @property
    def exact(self) -> bool:
        return self.gain_error == 0 and not self.free_gain

    @property
    def fitted_gains(self) -> int:
        """Parameters the data must pay for: the overall gain (the per-sensor gains are
        paid for by their priors)."""
        return int(self.free_gain)

    def gains(self, parts) -> tuple[float, np.ndarray]:
        """(G, g (K,)) minimising chi2 for the given per-sensor (model, data, sigma)."""
        a = np.array([float(np.sum((m / s) ** 2)) for m, _, s in parts])
        b = np.array([float(np.sum(m * d / s**2)) for m, d, s in parts])
        c = np.array([float(np.sum((d / s) ** 2)) for _, d, s in parts])
        free = float(np.sum(b) / np.sum(a)) if self.free_gain and np.sum(a) > 0 else 1.0
        if self.gain_error == 0:
            return free, np.ones(len(parts))
        prior = 1.0 / self.gain_error**2

        def sensor_gains(overall):
            return (overall * b + prior) / (overall**2 * a + prior)

        def chi2(overall):
            g = sensor_gains(overall)
            return float(np.sum(overall**2 * g**2 * a - 2 * overall * g * b + c
                                + prior * (g - 1) ** 2))

        overall = 1.0
        if self.free_gain:  # one dimension left: a bounded scalar search
            found = minimize_scalar(chi2, bounds=(0.5 * free, 2.0 * free), method="bounded",
                                    options={"xatol": 1e-12 * abs(free)})
            overall = float(found.x)
        return overall, sensor_gains(overall)

    def residuals(self, parts) -> np.ndarray:
        """The weighted residuals with the best gains, then one prior term per sensor."""
        if self.exact:
            return np.concatenate([(m - d) / s for m, d, s in parts])
        overall, sensor = self.gains(parts)
        fit = [(overall * g * m - d) / s for (m, d, s), g in zip(parts, sensor)]
        if self.gain_error > 0:
            fit.append((sensor - 1.0) / self.gain_error)
        return np.concatenate(fit)

    def clusters(self, labels: np.ndarray | None, sensors: np.ndarray) -> np.ndarray | None:
        """Cluster labels of :meth:`residuals`: each prior term joins its sensor's cluster."""
        if labels is None or self.gain_error == 0:
            return labels
        return np.concatenate([labels, sensors])
