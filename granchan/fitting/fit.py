"""Fit model constants to measured sensor data, with uncertainties.

The paper fitted a_n by least squares on the 1D chain's peak-force
attenuation and a_t the same way on the 1-2-1 channel (Yang & Sutton 2015,
Sec 2). This module does that for any numeric config key, one or several at
once:

    problem = FitProblem(config, read_measured(path), target="peaks")
    result = fit(problem, [parse_parameter("contact.axial_damping=3e-3:0:0.1", config)])

Residuals: :mod:`granchan.fitting.objective` (``target="peaks"``, the paper's: trial-
mean peak force per sensor, weighted by its standard error; ``"waveform"``:
the traces around the peaks).

Method: ``scipy.optimize.least_squares``, trust-region reflective (handles
bounds, is robust far from the optimum; the residuals are smooth in the
constants). The Jacobian is by forward differences, step DIFF_STEP max(|x|,
scale), computed by us so that its simulations run as one parallel batch;
with two or more workers, each new point's p perturbed runs are launched
together with it (speculatively: a rejected step wastes them, but costs no
wall time while workers are free).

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
with 11 sensors +-1 stderr covers ~66% of repeats, +-2 stderr ~93%.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import re
import sys
import time as clock
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from granchan.analysis import find_peaks
from granchan.model.config import SCHEMA, Config
from granchan.errors import ConfigError, InputError, SimulationError
from granchan.model.geometry import build_packing
from granchan.io.measured import Measured
from granchan.fitting.objective import DEFAULT_WINDOW, Outcome, PeakTarget, WaveformTarget
from granchan.simulate import simulate
from granchan.io.atomic import write_text

DIFF_STEP = 1e-3  # relative forward-difference step
TARGETS = ("peaks", "waveform")


# --------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Parameter:
    """A config key to fit: starting value and bounds, in the key's SI units."""

    key: str
    initial: float
    lower: float = -math.inf
    upper: float = math.inf

    @property
    def scale(self) -> float:
        """Typical size of the value: sets the difference step and x_scale."""
        if self.initial != 0.0:
            return abs(self.initial)
        width = self.upper - self.lower
        return width if math.isfinite(width) and width > 0 else 1.0


def numeric_key(key: str, what: str = "--param"):
    """The SCHEMA entry of a numeric ``section.key``; ConfigError otherwise."""
    section, _, name = key.partition(".")
    if section not in SCHEMA or name not in SCHEMA[section]:
        known = [f"{s}.{k}" for s, keys in SCHEMA.items() for k, spec in keys.items()
                 if spec.kind == "float"]
        raise ConfigError(f"{what} {key}: unknown config key; numeric keys are "
                          + ", ".join(known))
    spec = SCHEMA[section][name]
    if spec.kind not in ("float", "int"):
        raise ConfigError(f"{what} {key}: expected a numeric key, but {key} is a {spec.kind}")
    return spec


def _current(config: Config, key: str):
    section, _, name = key.partition(".")
    return config.resolved[section][name]


def _float(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{where}: expected a number, got {text!r}") from None


_PARAM = re.compile(r"^(?P<key>[^=:]+)(=(?P<init>[^:]*))?(:(?P<lo>[^:]*):(?P<hi>[^:]*))?$")


def parse_parameter(text: str, config: Config) -> Parameter:
    """``"contact.rotational_damping[=initial][:lo:hi]"`` -> Parameter.

    The initial value defaults to the config's, the bounds to the key's
    valid range (an empty lo or hi keeps that side's default). Whole-number
    keys (kind "int") cannot be least-squares parameters; scan them with
    ``--profile``.
    """
    match = _PARAM.match(text.strip())
    if not match:
        raise ConfigError(f"--param {text}: expected section.key[=initial][:lo:hi]")
    key = match["key"].strip()
    spec = numeric_key(key)
    if spec.kind == "int":
        raise ConfigError(f"--param {key}: a whole-number key has no derivative for least "
                          "squares; scan it with --profile KEY:lo:hi:n")
    where = f"--param {text}"
    lower = -math.inf if spec.minimum is None else float(spec.minimum)
    upper = math.inf if spec.maximum is None else float(spec.maximum)
    if match["lo"] is not None and match["lo"].strip():
        lower = _float(match["lo"], where)
    if match["hi"] is not None and match["hi"].strip():
        upper = _float(match["hi"], where)
    if match["init"] is not None:
        initial = _float(match["init"], where)
    else:
        initial = _current(config, key)
        if initial is None:
            raise ConfigError(f"{where}: {key} is not set in the config; give a starting "
                              f"value: {key}=VALUE")
    if not lower < upper:
        raise ConfigError(f"{where}: expected lo < hi, got {lower:g} and {upper:g}")
    if not lower <= initial <= upper:
        raise ConfigError(f"{where}: starting value {initial:g} is outside [{lower:g}, {upper:g}]")
    return Parameter(key, float(initial), lower, upper)


def parse_profile(text: str) -> tuple[str, np.ndarray]:
    """``"contact.rotational_damping:lo:hi:n"`` -> (key, n values from lo to hi)."""
    parts = [p.strip() for p in text.split(":")]
    if len(parts) != 4:
        raise ConfigError(f"--profile {text}: expected section.key:lo:hi:n")
    key = parts[0]
    spec = numeric_key(key, "--profile")
    lo, hi = (_float(p, f"--profile {text}") for p in parts[1:3])
    try:
        n = int(parts[3])
    except ValueError:
        raise ConfigError(f"--profile {text}: n: expected a whole number, got {parts[3]!r}") \
            from None
    if n < 2 or not lo < hi:
        raise ConfigError(f"--profile {text}: expected lo < hi and n >= 2")
    values = np.linspace(lo, hi, n)
    if spec.kind == "int":
        values = np.unique(np.round(values))
    return key, values


# --------------------------------------------------------------------------
# Simulations, in parallel
# --------------------------------------------------------------------------
def _simulate_sensors(config: Config):
    result = simulate(config)
    return result.sensor_time, result.sensor_force, result.status, result.message


def _outcome(raw) -> Outcome:
    time, force, status, message = raw
    peak_force, peak_time = find_peaks(time, force)
    return Outcome(time, force, np.atleast_1d(peak_force), np.atleast_1d(peak_time), status,
                   message)


class SimulationPool:
    """Runs batches of configs, in parallel where it helps; counts simulations.

    Locally: a ``concurrent.futures.ProcessPoolExecutor`` with ``workers``
    processes (default ``os.cpu_count()``), started on the first batch of two
    or more and kept for the pool's life, since a fit sends many small
    batches. A batch of one, or ``workers == 1``, runs in this process.
    Workers are forked where the platform can (they inherit the loaded
    kernels: no start-up cost), but spawned when a config runs Numba threads
    (``solver.threads > 1``): a process whose thread pool is running is not
    safe to fork. With ``scheduler`` (a Dask scheduler address or Client) the
    batches go to that cluster through granchan.batch.executor's DaskExecutor, the
    executor layer sweeps use.
    """

    def __init__(self, workers: int | None = None, scheduler=None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.scheduler = scheduler
        self.simulations = 0
        self._executor = None
        self._cluster = None

    def __call__(self, configs: list[Config]) -> list[Outcome]:
        self.simulations += len(configs)
        if self.scheduler is not None:
            return self._on_cluster(configs)
        if self.workers == 1 or len(configs) == 1:
            return [_outcome(_simulate_sensors(c)) for c in configs]
        if self._executor is None:
            threaded = any(c.resolved["solver"].get("threads", 1) > 1 for c in configs)
            method = ("fork" if "fork" in multiprocessing.get_all_start_methods()
                      and not threaded and sys.platform != "darwin" else "spawn")
            self._executor = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context(method))
        return [_outcome(raw) for raw in self._executor.map(_simulate_sensors, configs)]

    def _on_cluster(self, configs: list[Config]) -> list[Outcome]:
        from granchan.batch.executor import DaskExecutor

        if self._cluster is None:
            self._cluster = DaskExecutor(self.scheduler)
        results = [None] * len(configs)
        for outcome in self._cluster.map(_simulate_sensors, configs):
            if not outcome.ok:
                error = SimulationError if outcome.exit_code == 3 else ConfigError
                raise error(outcome.error)
            results[outcome.index] = _outcome(outcome.value)
        return results

    def close(self):
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _simulate_many(configs: list[Config], workers: int | None = None,
                   scheduler=None) -> list[Outcome]:
    """Simulate ``configs`` (in parallel over ``workers`` processes, or on a Dask cluster)."""
    with SimulationPool(workers, scheduler) as pool:
        return pool(configs)


# --------------------------------------------------------------------------
# The problem: config + data + target
# --------------------------------------------------------------------------
class FitProblem:
    """A config, measured data and the objective that compares them."""

    def __init__(self, config: Config, data: Measured, target: str = "peaks", *,
                 window: float = DEFAULT_WINDOW, align: bool = False, spread: str = "pooled"):
        if target not in TARGETS:
            raise ConfigError(f'--target: expected one of "peaks", "waveform", got "{target}"')
        self.config, self.data, self.align = config, data, align
        data.check_sensors(len(build_packing(config).sensors))
        if align and not data.has_peak_times:
            raise InputError(f"{data.source}: --align first-peak needs peak times; add a "
                             "peak_time_s column")
        self.target = (PeakTarget(data, spread) if target == "peaks"
                       else WaveformTarget(data, window, align))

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


def _checked(outcomes: list[Outcome], configs: list[Config], parameters) -> list[Outcome]:
    for outcome, config in zip(outcomes, configs):
        if outcome.status != "complete":
            where = ", ".join(f"{p.key}={_current(config, p.key):g}" for p in parameters)
            raise SimulationError(f"simulation at {where or 'the config'} stopped: "
                                  f"{outcome.message}")
    return outcomes


class _Residuals:
    """fun/jac for least_squares, caching by point; see the module docstring."""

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
        outcomes = _checked(self.pool(configs), configs, self.parameters)
        self.outcomes[points[0].tobytes()] = outcomes[0]
        return [self.problem.target.residuals(o) for o in outcomes]

    def remember(self, x, outcome: Outcome) -> None:
        self.outcomes[x.tobytes()] = outcome
        self.values[x.tobytes()] = self.problem.target.residuals(outcome)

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


# --------------------------------------------------------------------------
# Fit and profile
# --------------------------------------------------------------------------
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

    @property
    def reduced_chi_square(self) -> float:
        return self.chi_square / self.dof if self.dof > 0 else math.nan


def covariance(jacobian: np.ndarray, residuals: np.ndarray, dof: int,
               clusters: np.ndarray | None = None) -> np.ndarray:
    """Parameter covariance (p, p) at the optimum; all inf where J is rank deficient.

    jacobian: (M, p) of the weighted residuals; residuals: (M,).
    clusters None: (J^T J)^-1 chi2 / dof (SVD pseudo-inverse, like curve_fit).
    clusters (M,) labels: the cluster-robust sandwich B^-1 (sum_k s_k s_k^T)
    B^-1 K / (K - p), B = J^T J, s_k = J_k^T r_k over the K clusters, for
    residuals correlated within a cluster (the samples of one sensor's trace).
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
    scores = np.array([jacobian[clusters == k].T @ residuals[clusters == k] for k in labels])
    meat = scores.T @ scores * len(labels) / (len(labels) - p)
    return inverse @ meat @ inverse


def fit(problem: FitProblem, parameters, *, workers: int | None = None,
        max_simulations: int = 200, profile: tuple[str, np.ndarray] | None = None,
        scheduler=None) -> FitResult:
    """Least-squares fit of ``parameters`` (a list of :class:`Parameter`).

    workers: processes for the simulations (default os.cpu_count());
    scheduler: a Dask scheduler address (or Client) to run them on instead.
    max_simulations: a budget; least_squares stops (success False) past it.
    profile: (key, values) -> a :class:`Profile` through the optimum.
    """
    parameters = tuple(parameters)
    if not parameters:
        raise ConfigError("fit: no --param given")
    keys = [p.key for p in parameters]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--param: a key is given twice: {', '.join(keys)}")
    dof = problem.target.size - len(parameters)
    if dof <= 0:
        raise InputError(f"{problem.data.source}: {problem.target.size} measured values for "
                         f"{len(parameters)} parameter(s); expected more values than parameters")
    start = clock.perf_counter()
    x0 = np.array([p.initial for p in parameters])
    with SimulationPool(workers, scheduler) as pool:
        first_config = problem.config_at(parameters, x0)
        initial = _checked(pool([first_config]), [first_config], parameters)[0]
        problem.check(initial, first_config)
        residuals = _Residuals(problem, parameters, pool)
        residuals.remember(x0, initial)
        per_point = 1 + len(parameters)
        result = least_squares(
            residuals.fun, x0, jac=residuals.jac, bounds=(residuals.lower, residuals.upper),
            method="trf", x_scale=residuals.scale, xtol=1e-6, ftol=1e-8, gtol=1e-8,
            max_nfev=max(2, max_simulations // per_point))
        best = result.x
        fitted_config = problem.config_at(parameters, best)
        fitted = residuals.outcomes.get(best.tobytes())
        if fitted is None:
            fitted = _checked(pool([fitted_config]), [fitted_config], parameters)[0]
        chi_square = float(2.0 * result.cost)
        cov = covariance(residuals.jac(best, result.fun), result.fun, dof,
                         problem.target.clusters)
        prof = None
        if profile is not None:
            prof = _profile(problem, pool, profile, parameters, best, chi_square / dof)
            prof.minimum = min(prof.minimum, chi_square)
        simulations = pool.simulations
    stderr = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = cov / np.outer(stderr, stderr)
    if np.all(np.isfinite(stderr)):
        np.fill_diagonal(correlation, 1.0)
    return FitResult(
        parameters=parameters, values=best, stderr=stderr, covariance=cov,
        correlation=correlation, at_bound=result.active_mask != 0, chi_square=chi_square,
        dof=dof, n_data=problem.target.size, simulations=simulations,
        wall_time=clock.perf_counter() - start, success=bool(result.status > 0),
        message=str(result.message), target=problem.target, config=fitted_config,
        initial=initial, fitted=fitted, profile=prof, extras={"evaluations": result.nfev})


def _profile(problem, pool, profile, parameters, best, scale) -> Profile:
    key, values = profile
    held = [p for p in parameters if p.key != key]
    held_values = [v for p, v in zip(parameters, best) if p.key != key]
    kind = numeric_key(key, "--profile").kind
    configs = []
    for value in values:
        base = problem.config_at(held, held_values)
        configs.append(base.with_overrides({key: int(value) if kind == "int" else float(value)}))
    outcomes = _checked(pool(configs), configs, ())
    chi = np.array([float(np.sum(problem.target.residuals(o) ** 2)) for o in outcomes])
    return Profile(key, np.asarray(values, dtype=float), chi, scale, float(np.min(chi)))


def profile_scan(problem: FitProblem, key: str, values, *, workers: int | None = None,
                 scheduler=None) -> tuple[Profile, int, float]:
    """chi-square of the config with ``key`` set to each of ``values``, alone.

    Returns (profile, simulations, wall time [s]). The 1-sigma scale is the
    grid's best chi2 / (M - 1), as if ``key`` were the one fitted parameter.
    """
    start = clock.perf_counter()
    values = np.asarray(values, dtype=float)
    with SimulationPool(workers, scheduler) as pool:
        first = problem.config
        problem.check(_checked(pool([first]), [first], ())[0], first)
        prof = _profile(problem, pool, (key, values), (), (), 1.0)
        simulations = pool.simulations
    dof = max(problem.target.size - 1, 1)
    prof.scale = float(np.min(prof.chi_square)) / dof
    return prof, simulations, clock.perf_counter() - start


def write_fitted_config(path, result: FitResult) -> None:
    """The resolved config with the fitted values, as TOML (atomic write)."""
    lines = [f"# fitted by granchan fit to {result.target.data.source} "
             f"(target {result.target.name}, chi2_red = {result.reduced_chi_square:.4g})"]
    for p, v, s in zip(result.parameters, result.values, result.stderr):
        lines.append(f"# {p.key} = {v:.6g} +- {s:.3g}")
    write_text(path, "\n".join(lines) + "\n" + result.config.toml)
