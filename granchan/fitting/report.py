"""A fit's results as JSON-ready data, and the warnings a user must see.

:func:`fit_report` is what ``granchan fit --json`` prints; :func:`fit_warnings`
lists what makes a fitted value or its error bar suspect (each one line):
a reduced chi-square far above 1, a value on its bound, a measured file made
from another config, nearly degenerate parameters, a poorly determined or
undetermined constant, a fit that did not converge.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from granchan.fitting.fit import FitResult, Profile
from granchan.fitting.objective import PeakTarget
from granchan.fitting.problem import FitProblem
from granchan.fitting.parameters import current_value

CHI2_WARNING = 3.0        # reduced chi-square above this: the error model misses something
CORRELATION_WARNING = 0.95
POORLY_DETERMINED = 0.5   # standard error above this fraction of the value


def peak_summary(problem: FitProblem) -> PeakTarget:
    """The trial-mean peak per sensor with its sigma (whatever the fit's target)."""
    target = problem.target
    return target if isinstance(target, PeakTarget) else PeakTarget(problem.data)


def fit_report(problem: FitProblem, result: FitResult | None, prof: Profile | None,
               simulations: int, wall: float, warnings=()) -> dict:
    """The results as JSON-ready data (SI units); non-finite numbers become None."""
    target = problem.target
    peaks = peak_summary(problem)
    report = {"target": target.name, "n_data": target.size,
              "sensors": problem.data.sensors.tolist(), "simulations": simulations,
              "wall_time_s": wall, "measured_peak_mean": peaks.mean.tolist(),
              "measured_peak_sigma": peaks.sigma.tolist(),
              "gain_error": problem.calibration.gain_error,
              "free_gain": problem.calibration.free_gain}
    if result is not None:
        report.update(
            parameters=[{"key": p.key, "initial": p.initial, "lower": p.lower, "upper": p.upper,
                         "value": float(v), "stderr": float(s), "at_bound": bool(b)}
                        for p, v, s, b in zip(result.parameters, result.values, result.stderr,
                                              result.at_bound)],
            correlation=result.correlation.tolist(), covariance=result.covariance.tolist(),
            chi_square=result.chi_square, dof=result.dof,
            reduced_chi_square=result.reduced_chi_square, success=result.success,
            message=result.message,
            fitted_peak=result.fitted.peak_force[problem.data.sensors - 1].tolist(),
            initial_peak=result.initial.peak_force[problem.data.sensors - 1].tolist())
        if result.gains is not None:
            report["gains"] = {"overall": result.gains[0], "sensor": result.gains[1].tolist()}
    if prof is not None:
        report["profile"] = {"key": prof.key, "values": prof.values.tolist(),
                             "chi_square": prof.chi_square.tolist(),
                             "within_one_sigma": prof.within_one_sigma.tolist()}
    report["warnings"] = list(warnings)
    return finite(report)


def finite(value):
    """``value`` with every non-finite float (inside dicts and lists) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def fit_warnings(problem: FitProblem, result: FitResult | None) -> list[str]:
    """One line per reason to distrust the fit (module docstring)."""
    fitted = [p.key for p in result.parameters] if result is not None else []
    warnings = header_warnings(problem, fitted)
    if result is None:
        return warnings
    if result.reduced_chi_square > CHI2_WARNING:
        warnings.append(f"reduced chi-square {result.reduced_chi_square:.3g} is far above 1: the "
                        "model misses the data by more than their trial scatter allows (an "
                        "uncalibrated sensor? try --gain-error; a wrong fixed constant?)")
    for p, v, at in zip(result.parameters, result.values, result.at_bound):
        if at:
            side = p.lower if abs(v - p.lower) <= abs(v - p.upper) else p.upper
            warnings.append(f"{p.key} = {v:.6g} sits on its bound {side:g}: the best value may "
                            "lie beyond it, and its standard error means little")
    names = [p.key for p in result.parameters]
    for i, j in zip(*np.triu_indices(len(names), 1)):
        rho = result.correlation[i, j]
        if math.isfinite(rho) and abs(rho) > CORRELATION_WARNING:
            warnings.append(f"{names[i]} and {names[j]} are nearly degenerate (correlation "
                            f"{rho:+.3f}): the data constrain a combination of them; fix one")
    for p, v, s in zip(result.parameters, result.values, result.stderr):
        if math.isfinite(s) and v != 0 and s > POORLY_DETERMINED * abs(v):
            warnings.append(f"{p.key} is poorly determined by these data (standard error "
                            f"{s:.3g}, {s / abs(v):.0%} of its value)")
    if not np.all(np.isfinite(result.stderr)):
        warnings.append("the data do not determine every parameter (singular Jacobian); fix "
                        "some, or measure more sensors")
    if not result.success:
        warnings.append(f"the fit did not converge: {result.message}")
    return warnings


def header_warnings(problem: FitProblem, fitted=()) -> list[str]:
    """The measured file's ``# config:`` and ``# settings:`` lines (as ``granchan synth``
    writes them) against the fit's config; keys being fitted are not compared."""
    warnings = []
    config = problem.config
    for line in problem.data.comments:
        if line.startswith("config: "):
            named = line[len("config: "):].split(" with --set ")[0].strip()
            if Path(named).name != Path(config.source).name:
                warnings.append(f"{problem.data.source}: its header names config {named}; "
                                f"fitting with {config.source}")
        elif line.startswith("settings: "):
            differ = [item for item in line[len("settings: "):].split(", ")
                      if _differs(config, item, fitted)]
            if differ:
                warnings.append(f"{problem.data.source}: recorded with settings the fit's "
                                f"config does not have: {', '.join(differ)}")
    return warnings


def _differs(config, item: str, fitted) -> bool:
    key, _, recorded = item.partition("=")
    section, _, name = key.partition(".")
    if key in fitted or section not in config.resolved or name not in config.resolved[section]:
        return False
    value = current_value(config, key)
    if isinstance(value, bool):
        return recorded != ("true" if value else "false")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            return not math.isclose(float(recorded), float(value), rel_tol=1e-5)
        except ValueError:
            return True
    if isinstance(value, list):
        return recorded != "[" + ",".join(map(str, value)) + "]"
    return recorded != str(value)
