"""``granchan fit`` and ``granchan synth``: model constants from measured sensor data.

Thin commands over :mod:`granchan.fitting.fit`, :mod:`granchan.io.measured` and
:mod:`granchan.fitting.synth`; :func:`plot_fit` draws measured against fitted peaks
(and waveforms, and the profile) with matplotlib's Agg canvas, no pyplot.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from granchan.cli._app import app, console, friendly, out
from granchan.model.config import load_config, parse_time
from granchan.errors import ConfigError
from granchan.fitting.fit import (FitProblem, FitResult, Profile, SimulationPool, fit, parse_parameter,
                          parse_profile, profile_scan, write_fitted_config)
from granchan.io.measured import parse_calibration, read_measured
from granchan.fitting.objective import DEFAULT_WINDOW, PeakTarget, WaveformTarget
from granchan.fitting.synth import DEFAULT_EVERY, DEFAULT_JITTER, synthesize
from granchan.io.atomic import atomic_path, write_text

ALIGN = ("none", "first-peak")


@app.command("fit", short_help="Fit config constants to MEASURED data, with uncertainties.")
@friendly
def fit_cli(
    measured: Path = typer.Argument(..., help="Measured CSV: sensor,trial,time_s,force_N or "
                                    "sensor,trial,peak_force_N[,peak_time_s]."),
    config: Path = typer.Option(..., "-c", "--config", help="TOML config of the experiment."),
    param: list[str] = typer.Option([], "-p", "--param", help="A key to fit: "
                                    "section.key[=initial][:lo:hi]; repeatable."),
    target: str = typer.Option("peaks", "--target", help='"peaks" (trial-mean peak force per '
                               'sensor) or "waveform" (traces around the peaks).'),
    window: str = typer.Option(f"{DEFAULT_WINDOW * 1e6:g}us", "--window",
                               help="Waveform target: half-width around each peak (e.g. 100us)."),
    spread: str = typer.Option("pooled", "--spread", help='Peaks target: "pooled" (one relative '
                               'trial spread for all sensors) or "sensor" (each its own).'),
    align: str = typer.Option("none", "--align", help='"none" (time 0 = impact) or "first-peak" '
                              "(each trial's first sensor peak at the simulation's)."),
    calibration: str = typer.Option(None, "--calibration", help="N/V for voltage_V data: one "
                                    "factor, or 1=2.5,4=2.4 per sensor."),
    set_: list[str] = typer.Option([], "--set", help="Override a config key: section.key=value."),
    profile: str = typer.Option(None, "--profile", help="Chi-square scan section.key:lo:hi:n "
                                "(through the optimum when fitting)."),
    workers: int = typer.Option(None, "--workers", min=1, help="Processes for the simulations "
                                "(default: the CPU count)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run the simulations on this Dask "
                                  "scheduler (tcp://host:8786) instead of local processes."),
    max_simulations: int = typer.Option(200, "--max-simulations", min=2,
                                        help="Stop the fit after about this many simulations."),
    output: Path = typer.Option(None, "-o", "--output", help="Write the fitted config (TOML)."),
    plot: Path = typer.Option(None, "--plot", help="Write a figure (PNG, PDF, SVG)."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
):
    """Fit config constants to MEASURED sensor data; report values with uncertainties."""
    if align not in ALIGN:
        raise ConfigError(f'--align: expected one of "none", "first-peak", got "{align}"')
    cfg = load_config(config, set_)
    parameters = [parse_parameter(p, cfg) for p in param]
    scan = parse_profile(profile) if profile else None
    if not parameters and scan is None:
        raise ConfigError("fit: nothing to do; give --param KEY[=initial][:lo:hi] "
                          "and/or --profile KEY:lo:hi:n")
    if not parameters and output is not None:
        raise ConfigError("--output: nothing fitted to write; give --param")
    if plot is not None:
        figure_format(plot)  # a bad extension fails now, not after the fit
    data = read_measured(measured, parse_calibration(calibration))
    problem = FitProblem(cfg, data, target, window=parse_time(window, "--window"),
                         align=align == "first-peak", spread=spread)
    if parameters:
        result = fit(problem, parameters, workers=workers, max_simulations=max_simulations,
                     profile=scan, scheduler=scheduler)
        prof, simulations, wall = result.profile, result.simulations, result.wall_time
        if output is not None:
            write_fitted_config(output, result)
    else:
        result = None
        prof, simulations, wall = profile_scan(problem, *scan, workers=workers,
                                               scheduler=scheduler)
    if plot is not None:
        plot_fit(plot, problem, result, prof)
    if as_json:
        report = fit_report(problem, result, prof, simulations, wall)
        report.update(measured=str(measured), config=str(config),
                      output=str(output) if output else None, plot=str(plot) if plot else None)
        typer.echo(json.dumps(_finite(report), indent=2))
        return
    if result is not None:
        _print_fit(result, problem)
    if prof is not None:
        _print_profile(prof)
    out.print(f"{simulations} simulations, {wall:.2f} s wall")
    for path, what in ((output, "fitted config"), (plot, "figure")):
        if path is not None:
            out.print(f"wrote {what} {path}")


@app.command("synth", short_help="Write a synthetic measurement of CONFIG (CSV).")
@friendly
def synth_cli(
    config: Path = typer.Argument(..., help="TOML config to simulate."),
    output: Path = typer.Option(..., "-o", "--output", help="CSV file to write."),
    noise: float = typer.Option(0.03, "--noise",
                                help="Relative gain scatter per trace (0.03 = 3%; at most 0.2)."),
    trials: int = typer.Option(5, "--trials", min=1, help="Repeated impacts."),
    seed: int = typer.Option(None, "--seed", help="Random seed (default: drawn, and recorded)."),
    peaks: bool = typer.Option(False, "--peaks", help="Write peaks (sensor,trial,peak_force_N,"
                               "peak_time_s) instead of waveforms."),
    jitter: str = typer.Option(f"{DEFAULT_JITTER * 1e6:g}us", "--jitter",
                               help="Trigger jitter per trial (standard deviation)."),
    every: str = typer.Option(f"{DEFAULT_EVERY * 1e6:g}us", "--every",
                              help="Sample interval of the waveforms."),
    calibration: float = typer.Option(None, "--calibration",
                                      help="Write voltage_V = force / N_PER_V instead of force."),
    set_: list[str] = typer.Option([], "--set", help="Override a config key: section.key=value."),
):
    """Write a synthetic measurement of CONFIG in the measured-data format."""
    cfg = load_config(config, set_)
    text = synthesize(cfg, trials=trials, noise=noise, jitter=parse_time(jitter, "--jitter"),
                      seed=seed, every=parse_time(every, "--every"), peaks=peaks,
                      calibration=calibration, overrides=set_)
    write_text(output, text)
    rows = sum(1 for line in text.splitlines() if line and not line.startswith("#")) - 1
    console.print(f"wrote {output}: {rows} rows of synthetic data from {config}")


# --------------------------------------------------------------------------
# Reports
# --------------------------------------------------------------------------
def fit_report(problem: FitProblem, result: FitResult | None, prof: Profile | None,
               simulations: int, wall: float) -> dict:
    """The results as JSON-ready data (SI units); non-finite numbers become None."""
    target = problem.target
    report = {"target": target.name, "n_data": target.size,
              "sensors": problem.data.sensors.tolist(), "simulations": simulations,
              "wall_time_s": wall}
    peaks = _peak_summary(problem)
    report["measured_peak_mean"] = peaks["mean"].tolist()
    report["measured_peak_sigma"] = peaks["sigma"].tolist()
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
    if prof is not None:
        report["profile"] = {"key": prof.key, "values": prof.values.tolist(),
                             "chi_square": prof.chi_square.tolist(),
                             "within_one_sigma": prof.within_one_sigma.tolist()}
    return report


def _finite(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def _peak_summary(problem: FitProblem) -> dict:
    target = (problem.target if isinstance(problem.target, PeakTarget)
              else PeakTarget(problem.data))
    return {"sensors": target.sensors, "mean": target.mean, "sigma": target.sigma,
            "weighting": target.weighting}


def _print_fit(result: FitResult, problem: FitProblem) -> None:
    target = result.target
    what = (f"weights: {target.weighting}" if target.name == "peaks"
            else f"{target.size} samples, cluster-robust errors over sensors")
    table = Table(title=f"fit to {problem.data.source} (target {target.name}, "
                        f"{len(problem.data.sensors)} sensors; {what})")
    for column in ("parameter", "initial", "best", "std. error", "relative"):
        table.add_column(column, justify="left" if column == "parameter" else "right")
    for p, v, s, b in zip(result.parameters, result.values, result.stderr, result.at_bound):
        rel = f"{s / abs(v):.1%}" if v != 0 and math.isfinite(s) else "-"
        table.add_row(p.key + (" (at bound)" if b else ""), f"{p.initial:.6g}", f"{v:.6g}",
                      f"{s:.3g}" if math.isfinite(s) else "undetermined", rel)
    out.print(table)
    if len(result.parameters) > 1:
        corr = Table(title="correlation")
        corr.add_column("")
        for k in range(len(result.parameters)):
            corr.add_column(f"({k + 1})", justify="right")
        for k, (p, row) in enumerate(zip(result.parameters, result.correlation)):
            corr.add_row(f"({k + 1}) {p.key}",
                         *(f"{c:+.3f}" if math.isfinite(c) else "-" for c in row))
        out.print(corr)
        for i, j in zip(*np.triu_indices(len(result.parameters), 1)):
            if abs(result.correlation[i, j]) > 0.95:
                console.print(f"note: {result.parameters[i].key} and {result.parameters[j].key} "
                              f"are correlated ({result.correlation[i, j]:+.3f}): the data "
                              "constrain a combination of them better than either")
    for p, v, s in zip(result.parameters, result.values, result.stderr):
        if math.isfinite(s) and s > 0.5 * abs(v):
            console.print(f"note: {p.key} is poorly determined by these data "
                          f"(standard error {s:.3g}, {s / abs(v):.0%} of its value)"
                          if v != 0 else f"note: {p.key} is poorly determined")
    out.print(f"chi-square {result.chi_square:.4g} for {result.dof} degrees of freedom: "
              f"reduced chi-square {result.reduced_chi_square:.4g}")
    if not np.all(np.isfinite(result.stderr)):
        console.print("warning: the data do not determine every parameter (singular Jacobian); "
                      "fix some, or measure more sensors")
    if not result.success:
        console.print(f"warning: the fit did not converge: {result.message}")


def _print_profile(prof: Profile) -> None:
    table = Table(title=f"chi-square profile of {prof.key} (* within ~1 sigma: "
                        f"chi2 - min <= {prof.scale:.3g})")
    for column in (prof.key, "chi-square", "chi2 - min", ""):
        table.add_column(column, justify="right")
    low = prof.minimum
    for value, chi, inside in zip(prof.values, prof.chi_square, prof.within_one_sigma):
        table.add_row(f"{value:.6g}", f"{chi:.5g}", f"{chi - low:.4g}", "*" if inside else "")
    out.print(table)


# --------------------------------------------------------------------------
# Figure
# --------------------------------------------------------------------------
def figure_format(path) -> str:
    """The figure format a file name asks for (png without a suffix); ConfigError if unknown."""
    from matplotlib.backend_bases import FigureCanvasBase

    kind = Path(path).suffix.lstrip(".").lower() or "png"
    known = FigureCanvasBase.get_supported_filetypes()
    if kind not in known:
        raise ConfigError(f"--plot {path}: unknown figure format {kind!r}; expected one of "
                          + ", ".join(sorted(known)))
    return kind


def plot_fit(path, problem: FitProblem, result: FitResult | None = None,
             prof: Profile | None = None) -> Path:
    """Measured vs simulated peaks (and waveforms, and the profile), written atomically.

    Without a fit result the simulated curve is the config's own (one run).
    """
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state

    path = Path(path)
    if result is not None:
        initial, fitted = result.initial, result.fitted
    else:
        with SimulationPool(1) as pool:
            initial, fitted = None, pool([problem.config])[0]
    data = problem.data
    panels = 1 + (data.kind == "waveform") + (prof is not None)
    figure = Figure(figsize=(6.4, 3.6 * panels), layout="constrained")
    axes = figure.subplots(panels, 1, squeeze=False)[:, 0]
    summary = _peak_summary(problem)
    sensors = summary["sensors"]
    ax = axes[0]
    ax.plot(data.sensor, data.peak_force, ".", color="0.7", label="measured trials")
    ax.errorbar(sensors, summary["mean"], yerr=summary["sigma"], fmt="o", color="k",
                capsize=3, label="trial mean +- sigma")
    if initial is not None:
        ax.plot(sensors, initial.peak_force[sensors - 1], "--", color="C1", label="initial")
    label = "fitted" if result is not None else "config"
    ax.plot(sensors, fitted.peak_force[sensors - 1], "-", color="C0", label=label)
    if result is not None:
        ax.set_title("\n".join(f"{p.key} = {v:.4g} +- {s:.2g}" for p, v, s in
                               zip(result.parameters, result.values, result.stderr)),
                     fontsize=9)
    ax.set_xlabel("sensor position")
    ax.set_ylabel("peak force [N]")
    ax.legend(fontsize=8)
    row = 1
    if data.kind == "waveform":
        traces = (problem.target if isinstance(problem.target, WaveformTarget)
                  else WaveformTarget(data, DEFAULT_WINDOW, problem.align))
        ax = axes[row]
        for k, (s, (at, mean, _)) in enumerate(zip(traces.sensors, traces.measured(fitted))):
            ax.plot(at * 1e3, mean, color="k", lw=1, label="measured mean" if k == 0 else None)
            inside = (fitted.time >= at[0]) & (fitted.time <= at[-1])
            ax.plot(fitted.time[inside] * 1e3, fitted.force[inside, s - 1], color="C0", lw=1,
                    ls="--", label=label if k == 0 else None)
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("sensor force [N]")
        ax.legend(fontsize=8)
        row += 1
    if prof is not None:
        ax = axes[row]
        ax.plot(prof.values, prof.chi_square, "o-", color="C0")
        ax.axhline(prof.minimum + prof.scale, color="0.5", ls=":",
                   label="min + chi2_red (~1 sigma)")
        if result is not None and prof.key in [p.key for p in result.parameters]:
            k = [p.key for p in result.parameters].index(prof.key)
            ax.axvline(result.values[k], color="C3", lw=1, label="best fit")
        ax.set_xlabel(prof.key)
        ax.set_ylabel("chi-square")
        ax.legend(fontsize=8)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format=figure_format(path), dpi=120)
    return path
