"""Figures of a fit: measured against fitted peaks (and waveforms, the profile), and
the posterior's corner plot. matplotlib's Agg canvas, no pyplot; atomic writes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from granchan.errors import ConfigError
from granchan.fitting.fit import FitResult, Profile
from granchan.fitting.objective import DEFAULT_WINDOW, WaveformTarget
from granchan.fitting.pool import SimulationPool
from granchan.fitting.problem import FitProblem
from granchan.fitting.report import peak_summary
from granchan.io.atomic import atomic_path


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
            initial, fitted = None, pool.simulate_batch([problem.config])[0]
    data = problem.data
    panels = 1 + (data.kind == "waveform") + (prof is not None)
    figure = Figure(figsize=(6.4, 3.6 * panels), layout="constrained")
    axes = figure.subplots(panels, 1, squeeze=False)[:, 0]
    summary = peak_summary(problem)
    sensors = summary.sensors
    ax = axes[0]
    ax.plot(data.sensor, data.peak_force, ".", color="0.7", label="measured trials")
    ax.errorbar(sensors, summary.mean, yerr=summary.sigma, fmt="o", color="k",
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


def corner_path(path) -> Path:
    """Where ``--plot fit.png`` puts the posterior's corner plot: fit-corner.png."""
    path = Path(path)
    return path.with_name(f"{path.stem}-corner{path.suffix}")


def plot_corner(path, posterior, result: FitResult | None = None) -> Path:
    """The posterior's corner plot: histograms on the diagonal, pairs below it;
    the least-squares optimum and +-1 stderr marked. Written atomically."""
    from matplotlib.figure import Figure

    path = Path(path)
    samples, keys = posterior.samples, posterior.keys
    p = len(keys)
    figure = Figure(figsize=(2.8 * p + 1.0, 2.8 * p), layout="constrained")
    axes = figure.subplots(p, p, squeeze=False)
    for i in range(p):
        for j in range(p):
            ax = axes[i, j]
            if j > i:
                ax.set_visible(False)
                continue
            if i == j:
                ax.hist(samples[:, i], bins=30, color="C0", histtype="step")
                for q in np.percentile(samples[:, i], [16, 50, 84]):
                    ax.axvline(q, color="k", ls=":" if q != np.median(samples[:, i]) else "-",
                               lw=1)
                if result is not None:
                    v, s = result.values[i], result.stderr[i]
                    ax.axvspan(v - s, v + s, color="C3", alpha=0.15, label="least squares")
                ax.set_yticks([])
            else:
                ax.plot(samples[:, j], samples[:, i], ",", color="C0", alpha=0.5)
                if result is not None:
                    ax.plot(result.values[j], result.values[i], "+", color="C3", ms=10)
                ax.set_ylabel(keys[i] if j == 0 else "")
            ax.set_xlabel(keys[j] if i == p - 1 else "")
    figure.suptitle(f"posterior: {samples.shape[0]} samples, acceptance "
                    f"{posterior.acceptance:.2f}", fontsize=9)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format=figure_format(path), dpi=120)
    return path
