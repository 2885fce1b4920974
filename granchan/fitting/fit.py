"""Fit model constants to measured sensor data, with uncertainties.

The paper fitted a_n by least squares on the 1D chain's peak-force
attenuation and a_t the same way on the 1-2-1 channel (Yang & Sutton 2015,
Sec 2). This module does that for any numeric config key, one or several at
once:

    problem = FitProblem(config, read_measured(path), target="peaks")
    result = fit(problem, [parse_parameter("contact.axial_damping=3e-3:0:0.1", config)])

Residuals: :mod:`granchan.fitting.objective` (``target="peaks"``, the paper's: trial-
mean peak force per sensor, weighted by its standard error; ``"waveform"``:
the traces around the peaks), with the sensors' calibration gains profiled
out where they are uncertain (:mod:`granchan.fitting.gains`).

Method: ``scipy.optimize.least_squares``, trust-region reflective (handles
bounds, is robust far from the optimum; the residuals are smooth in the
constants), with the forward-difference Jacobian of
:class:`granchan.fitting.problem.Residuals`, whose simulations run as
batches (:mod:`granchan.fitting.pool`).

Uncertainties: covariance C = (J^T J)^-1 chi2_red at the optimum (SVD
pseudo-inverse; J the weighted Jacobian), chi2_red = chi2 / (M - p), i.e.
the weights are trusted for their relative sizes only and their overall
scale is taken from the scatter about the fit, as ``scipy.optimize.curve_fit``
does with ``absolute_sigma=False``. For the waveform target, whose samples
are not independent, C is the cluster-robust sandwich over sensors (see
:func:`covariance`); it needs more sensors than parameters and is itself
uncertain with few sensors. Standard errors are sqrt(diag C), correlations
C_ij / (s_i s_j). With the scale estimated from M - p residuals, (value -
truth) / stderr follows roughly Student's t with M - p degrees of freedom:
with 11 sensors +-1 stderr covers ~66% of repeats, +-2 stderr ~93%
(docs/fitting.md has the measured coverage).
"""

from __future__ import annotations

import math
import time as clock
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from granchan.errors import ConfigError, InputError
from granchan.fitting.objective import Outcome
from granchan.fitting.parameters import numeric_key
from granchan.fitting.pool import SimulationPool
from granchan.fitting.problem import FitProblem, Residuals, checked
from granchan.io.atomic import write_text
from granchan.model.config import Config


@dataclass
class Profile:
    """chi-square along one key, the others held (at their best values after a fit)."""

    key: str
    values: np.ndarray       # (n,)
    chi_square: np.ndarray   # (n,)
    scale: float             # chi2_red: rows with chi2 - minimum <= scale are within ~1 sigma
    minimum: float           # the best chi2 known: the fit's, or the grid's

    @property
    def within_one_sigma(self) -> np.ndarray:
        """(n,) bool: chi2 - minimum <= chi2_red, the Delta chi2 = 1 rule with the
        same scaling as the reported standard errors."""
        return self.chi_square - self.minimum <= self.scale


@dataclass
class FitResult:
    """A least-squares fit (module docstring for the definitions). p parameters."""

    parameters: tuple
    values: np.ndarray        # (p,)
    stderr: np.ndarray        # (p,) inf where undetermined
    covariance: np.ndarray    # (p, p)
    correlation: np.ndarray   # (p, p)
    at_bound: np.ndarray      # (p,) bool
    chi_square: float
    dof: int
    n_data: int
    simulations: int
    wall_time: float          # [s]
    success: bool
    message: str
    target: object
    config: Config            # the config with the fitted values
    initial: Outcome
    fitted: Outcome
    profile: Profile | None = None
    extras: dict = field(default_factory=dict)
    gains: tuple[float, np.ndarray] | None = None  # (overall, per sensor) at the optimum

    @property
    def reduced_chi_square(self) -> float:
        return self.chi_square / self.dof if self.dof > 0 else math.nan


def covariance(jacobian: np.ndarray, residuals: np.ndarray, dof: int,
               clusters: np.ndarray | None = None) -> np.ndarray:
    """Parameter covariance (p, p) at the optimum; all inf where J is rank deficient.

    jacobian: (M, p) of the weighted residuals; residuals: (M,).
    clusters None: (J^T J)^-1 chi2 / dof (SVD pseudo-inverse, like curve_fit).
    clusters (M,) labels: for residuals correlated within a cluster (the
    samples of one sensor's trace), the cluster jackknife (CR3, MacKinnon &
    White 1985): (K - 1) / K sum_k d_k d_k^T with d_k = (B - J_k^T J_k)^-1
    s_k, B = J^T J, s_k = J_k^T r_k over the K clusters: d_k is the
    linearised change of the fit when cluster k is left out. With few
    clusters (12 sensors on the 1-2-1 channel) the plain sandwich
    B^-1 (sum_k s_k s_k^T) B^-1 K / (K - p) is too small (its measured
    1-stderr coverage of a_t was 55%); the jackknife is not.
    """
    _, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
    p = jacobian.shape[1]
    threshold = np.finfo(float).eps * max(jacobian.shape) * (singular[0] if len(singular) else 0)
    if len(singular) < p or np.sum(singular > threshold) < p or dof <= 0:
        return np.full((p, p), np.inf)
    inverse = (vt.T / singular**2) @ vt
    if clusters is None:
        return inverse * (float(residuals @ residuals) / dof)
    labels = np.unique(clusters)
    if len(labels) <= p:
        return np.full((p, p), np.inf)
    hessian = jacobian.T @ jacobian
    total = np.zeros((p, p))
    for label in labels:
        rows = clusters == label
        part = jacobian[rows]
        change = np.linalg.pinv(hessian - part.T @ part) @ (part.T @ residuals[rows])
        total += np.outer(change, change)
    return total * (len(labels) - 1) / len(labels)


def fit(problem: FitProblem, parameters, *, workers: int | None = None,
        max_simulations: int = 200, profile: tuple[str, np.ndarray] | None = None,
        scheduler=None, progress=None) -> FitResult:
    """Least-squares fit of ``parameters`` (a list of :class:`Parameter`).

    workers: processes for the simulations (default os.cpu_count());
    scheduler: a Dask scheduler address (or Client) to run them on instead.
    max_simulations: a budget; least_squares stops (success False) past it.
    profile: (key, values) -> a :class:`Profile` through the optimum.
    """
    parameters = tuple(parameters)
    dof = _check_parameters(problem, parameters)
    start = clock.perf_counter()
    x0 = np.array([p.initial for p in parameters])
    with SimulationPool(workers, scheduler, progress) as pool:
        first_config = problem.config_at(parameters, x0)
        initial = checked(pool.simulate_batch([first_config]), [first_config], parameters)[0]
        problem.check(initial, first_config)
        residuals = Residuals(problem, parameters, pool)
        residuals.remember(x0, initial)
        result = least_squares(
            residuals.fun, x0, jac=residuals.jac, bounds=(residuals.lower, residuals.upper),
            method="trf", x_scale=residuals.scale, xtol=1e-6, ftol=1e-8, gtol=1e-8,
            max_nfev=max(2, max_simulations // (1 + len(parameters))))
        best = result.x
        fitted_config = problem.config_at(parameters, best)
        fitted = residuals.outcomes.get(best.tobytes())
        if fitted is None:
            fitted = checked(pool.simulate_batch([fitted_config]), [fitted_config],
                             parameters)[0]
        chi_square = float(2.0 * result.cost)
        cov = covariance(residuals.jac(best, result.fun), result.fun, dof, problem.clusters)
        prof = None
        if profile is not None:
            prof = _profile(problem, pool, profile, parameters, best, chi_square / dof)
            prof.minimum = min(prof.minimum, chi_square)
        simulations = pool.simulations
    stderr, correlation = _errors(cov)
    gains = (None if problem.calibration.exact
             else problem.calibration.gains(problem.target.parts(fitted)))
    return FitResult(
        parameters=parameters, values=best, stderr=stderr, covariance=cov,
        correlation=correlation, at_bound=result.active_mask != 0, chi_square=chi_square,
        dof=dof, n_data=problem.target.size, simulations=simulations,
        wall_time=clock.perf_counter() - start, success=bool(result.status > 0),
        message=str(result.message), target=problem.target, config=fitted_config,
        initial=initial, fitted=fitted, profile=prof, extras={"evaluations": result.nfev},
        gains=gains)


def _check_parameters(problem: FitProblem, parameters) -> int:
    """The fit's degrees of freedom; ConfigError/InputError if it cannot be done."""
    if not parameters:
        raise ConfigError("fit: no --param given")
    keys = [p.key for p in parameters]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--param: a key is given twice: {', '.join(keys)}")
    dof = problem.dof(len(parameters))
    if dof <= 0:
        gain = " and the overall gain (--free-gain)" if problem.calibration.free_gain else ""
        raise InputError(f"{problem.data.source}: {problem.target.size} measured values for "
                         f"{len(parameters)} parameter(s){gain}; expected more values than "
                         "parameters")
    return dof


def _errors(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Standard errors (p,) and correlations (p, p) of a covariance."""
    stderr = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = cov / np.outer(stderr, stderr)
    if np.all(np.isfinite(stderr)):
        np.fill_diagonal(correlation, 1.0)
    return stderr, correlation


def _profile(problem, pool, profile, parameters, best, scale) -> Profile:
    key, values = profile
    held = [p for p in parameters if p.key != key]
    held_values = [v for p, v in zip(parameters, best) if p.key != key]
    kind = numeric_key(key, "--profile").kind
    configs = []
    for value in values:
        base = problem.config_at(held, held_values)
        configs.append(base.with_overrides({key: int(value) if kind == "int" else float(value)}))
    outcomes = checked(pool.simulate_batch(configs), configs, ())
    chi = np.array([float(np.sum(problem.residuals(o) ** 2)) for o in outcomes])
    return Profile(key, np.asarray(values, dtype=float), chi, scale, float(np.min(chi)))


def profile_scan(problem: FitProblem, key: str, values, *, workers: int | None = None,
                 scheduler=None, progress=None) -> tuple[Profile, int, float]:
    """chi-square of the config with ``key`` set to each of ``values``, alone.

    Returns (profile, simulations, wall time [s]). The 1-sigma scale is the
    grid's best chi2 / (M - 1), as if ``key`` were the one fitted parameter.
    """
    start = clock.perf_counter()
    values = np.asarray(values, dtype=float)
    with SimulationPool(workers, scheduler, progress) as pool:
        first = problem.config
        problem.check(checked(pool.simulate_batch([first]), [first], ())[0], first)
        prof = _profile(problem, pool, (key, values), (), (), 1.0)
        simulations = pool.simulations
    dof = max(problem.dof(1), 1)
    prof.scale = float(np.min(prof.chi_square)) / dof
    return prof, simulations, clock.perf_counter() - start


def write_fitted_config(path, result: FitResult) -> None:
    """The resolved config with the fitted values, as TOML (atomic write)."""
    lines = [f"# fitted by granchan fit to {result.target.data.source} "
             f"(target {result.target.name}, chi2_red = {result.reduced_chi_square:.4g})"]
    for p, v, s in zip(result.parameters, result.values, result.stderr):
        lines.append(f"# {p.key} = {v:.6g} +- {s:.3g}")
    write_text(path, "\n".join(lines) + "\n" + result.config.toml)
