"""A fit problem: config + measured data + target + calibration -> residuals.

:class:`FitProblem` turns a simulation's :class:`Outcome` into the weighted
residual vector that least squares minimises and the posterior exponentiates
(targets: :mod:`granchan.fitting.objective`; sensor gains:
:mod:`granchan.fitting.gains`); :class:`Residuals` is the fun/jac pair
:func:`granchan.fitting.fit.fit` hands to ``scipy.optimize.least_squares``.
"""

from __future__ import annotations

import numpy as np

from granchan.errors import ConfigError, InputError, SimulationError
from granchan.fitting.gains import Calibration
from granchan.fitting.objective import DEFAULT_WINDOW, Outcome, PeakTarget, WaveformTarget
from granchan.fitting.parameters import current_value, numeric_key
from granchan.fitting.pool import SimulationPool
from granchan.io.measured import Measured
from granchan.model.config import Config
from granchan.model.geometry import build_packing

DIFF_STEP = 1e-3  # relative forward-difference step
TARGETS = ("peaks", "waveform")


class FitProblem:
    """A config, measured data and the objective that compares them."""

    def __init__(self, config: Config, data: Measured, target: str = "peaks", *,
                 window: float = DEFAULT_WINDOW, align: bool = False, spread: str = "pooled",
                 calibration: Calibration = Calibration(), sensors=None):
        if target not in TARGETS:
            raise ConfigError(f'--target: expected one of "peaks", "waveform", got "{target}"')
        if sensors is not None:
            data = data.select(sensors)
        self.config, self.data, self.align = config, data, align
        self.calibration = calibration
        data.check_sensors(len(build_packing(config).sensors))
        if align and not data.has_peak_times:
            raise InputError(f"{data.source}: --align first-peak needs peak times; add a "
                             "peak_time_s column")
        self.target = (PeakTarget(data, spread) if target == "peaks"
                       else WaveformTarget(data, window, align))
        self.size = self.target.size + (len(self.target.sensors)
                                        if calibration.gain_error > 0 else 0)
        self.clusters = calibration.clusters(self.target.clusters, self.target.sensors)

    def residuals(self, outcome: Outcome) -> np.ndarray:
        """The weighted residuals (M,) of one simulation, gains profiled out."""
        return self.calibration.residuals(self.target.parts(outcome))

    def dof(self, parameters: int) -> int:
        """Degrees of freedom: measured values less the fitted constants, the overall
        gain and the target's own nuisance parameters."""
        return (self.target.size - parameters - self.calibration.fitted_gains
                - self.target.nuisance)

    def config_at(self, parameters, values) -> Config:
        """The config with each parameter set to its value."""
        overrides = {p.key: (int(round(v)) if numeric_key(p.key).kind == "int" else float(v))
                     for p, v in zip(parameters, values)}
        return self.config.with_overrides(overrides) if overrides else self.config

    def check(self, outcome: Outcome, config: Config) -> None:
        """The simulated peaks (and waveform windows) lie inside the run."""
        end = outcome.time[-1]
        strongest = float(np.max(outcome.peak_force))
        for s in self.target.sensors:
            if (outcome.peak_time[s - 1] >= end
                    or not outcome.peak_force[s - 1] > 1e-9 * strongest):
                raise ConfigError(f"{config.source}: solver.duration: the simulated force at "
                                  f"sensor {s} has no peak inside the run ({end:g} s): it "
                                  "still rises at the end, or the wave has not arrived; "
                                  "expected a longer duration")
        if isinstance(self.target, WaveformTarget):
            for s, (at, _, _) in zip(self.target.sensors, self.target.measured(outcome)):
                if at[-1] > end:
                    raise ConfigError(f"{config.source}: solver.duration: sensor {s}'s "
                                      f"waveform window ends at {at[-1]:g} s, after the run "
                                      f"({end:g} s); expected a longer duration")


def checked(outcomes: list[Outcome], configs: list[Config], parameters) -> list[Outcome]:
    for outcome, config in zip(outcomes, configs):
        if outcome.status != "complete":
            where = ", ".join(f"{p.key}={current_value(config, p.key):g}" for p in parameters)
            raise SimulationError(f"simulation at {where or 'the config'} stopped: "
                                  f"{outcome.message}")
    return outcomes


class Residuals:
    """fun/jac for least_squares, caching by point.

    The Jacobian is by forward differences, step DIFF_STEP max(|x|, scale),
    computed here so that its simulations run as one batch; with two or more
    workers each new point's p perturbed runs are launched together with it
    (speculatively: a rejected step wastes them, but costs no wall time while
    workers are free).
    """

    def __init__(self, problem: FitProblem, parameters, pool: SimulationPool):
        self.problem, self.parameters, self.pool = problem, parameters, pool
        self.lower = np.array([p.lower for p in parameters])
        self.upper = np.array([p.upper for p in parameters])
        self.scale = np.array([p.scale for p in parameters])
        self.values, self.jacobians, self.outcomes = {}, {}, {}

    def _steps(self, x):
        h = DIFF_STEP * np.maximum(np.abs(x), self.scale)
        return np.where(x + h > self.upper, -h, h)

    def _run(self, points) -> list[np.ndarray]:
        configs = [self.problem.config_at(self.parameters, x) for x in points]
        outcomes = checked(self.pool.simulate_batch(configs), configs, self.parameters)
        self.outcomes[points[0].tobytes()] = outcomes[0]
        return [self.problem.residuals(o) for o in outcomes]

    def remember(self, x, outcome: Outcome) -> None:
        self.outcomes[x.tobytes()] = outcome
        self.values[x.tobytes()] = self.problem.residuals(outcome)

    def fun(self, x):
        key = x.tobytes()
        if key not in self.values:
            h = self._steps(x)
            points = [x] + ([x + h[j] * np.eye(len(x))[j] for j in range(len(x))]
                            if self.pool.workers > 1 else [])
            results = self._run(points)
            self.values[key] = results[0]
            if len(results) > 1:
                self.jacobians[key] = self._columns(results[0], results[1:], h)
        return self.values[key]

    def jac(self, x, f=None):
        key = x.tobytes()
        if key not in self.jacobians:
            f = self.fun(x) if f is None else f
            h = self._steps(x)
            results = self._run([x + h[j] * np.eye(len(x))[j] for j in range(len(x))])
            self.jacobians[key] = self._columns(f, results, h)
        return self.jacobians[key]

    @staticmethod
    def _columns(f, perturbed, h):
        return np.column_stack([(r - f) / step for r, step in zip(perturbed, h)])
