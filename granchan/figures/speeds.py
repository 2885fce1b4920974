"""Figs 8, 12, 13: the full model at striker speeds 0.1, 0.5, 1, 5 and 10 m/s.

- Fig 8: wave speed against peak force with power-law fits V = C F^n. Each
  interval between consecutive neck sensors (positions 1-10) gives one
  point: its wave speed, paired with the geometric mean of its two end
  sensors' peak forces (MODEL.md, "Fig 8": the pairing is a choice and moves
  the exponent in the second decimal place). The paper finds
  n = 0.1596, 0.1591, 0.1592, 0.1584, 0.1570.
- Fig 12: translational energy (kinetic + normal elastic) / E0;
- Fig 13: the energy taken from translation by the tangential contacts
  (rotation, tangential springs, their dampers, Coulomb sliding) / E0, with
  the rotational kinetic energy 1/2 I w^2 alone dashed; E0 is the striker's
  initial kinetic energy.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

from granchan.analysis import energy_series, power_law_fit, wave_table
from granchan.figures import _style as style
from granchan.figures._cases import SENSOR_POSITIONS
from granchan.figures._measured import peak_stats, speed_stats
from granchan.figures.result import FigureResult
from granchan.io.measured import Measured


def fig8_points(run):
    """(interval_force (K-1,) [N], speed (K-1,) [m/s]) of sensor positions 1..K, K <= 10."""
    table = wave_table(run)
    count = min(SENSOR_POSITIONS, len(table.peak_force))
    return table.interval_force[:count - 1], table.speed[:count - 1]


@style.styled
def fig8(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Wave speed vs peak force for the five striker speeds, with power-law fits.

    runs: {"0.1 m/s": run, ...}. measured: optional 1-2-1 data with peak
    times (the paper's stars, at 0.55 m/s): each interval's mean speed
    against the geometric mean of its end sensors' mean peak forces.

    data: {label: {force (K-1,) [N], speed (K-1,) [m/s], exponent,
    exponent_stderr, coefficient}}; notes: one line per fit.
    """
    fig = style.new_figure(2.8)
    ax = fig.add_subplot()
    data, notes = {}, []
    for n, ((label, run), color) in enumerate(zip(runs.items(),
                                                   style.speed_colors(len(runs)))):
        force, speed = fig8_points(run)
        fit = power_law_fit(force, speed)
        data[label] = dict(force=force, speed=speed, exponent=fit.exponent,
                           exponent_stderr=fit.exponent_stderr, coefficient=fit.coefficient)
        usable = np.isfinite(force) & np.isfinite(speed)
        line = np.geomspace(np.min(force[usable]), np.max(force[usable]), 50)
        marker = style.SPEED_MARKERS[n % len(style.SPEED_MARKERS)]
        ax.plot(force, speed, marker, color=color, markersize=3.0, markerfacecolor="none",
                markeredgewidth=0.7)
        # the legend shows each speed's marker on its fit line
        ax.plot(line, fit(line), "-", color=color, linewidth=0.9, marker=marker, markevery=[],
                markerfacecolor="none", label=f"{label}: $n$ = {fit.exponent:.4f}")
        notes.append(f"{label}: V = {fit.coefficient:.4g} F^{fit.exponent:.4f} "
                     f"(± {fit.exponent_stderr:.4f}, {fit.n_points} intervals)")
    if measured is not None:
        first = next(iter(runs.values()))
        table = wave_table(first)
        peaks = peak_stats(measured, SENSOR_POSITIONS)
        speeds = speed_stats(measured, table.position, SENSOR_POSITIONS)
        mean_peak = dict(zip(peaks.position.astype(int), peaks.mean))
        pairs = [(np.sqrt(mean_peak[int(m - 0.5)] * mean_peak[int(m + 0.5)]), v)
                 for m, v in zip(speeds.position, speeds.mean)
                 if int(m - 0.5) in mean_peak and int(m + 0.5) in mean_peak]
        if pairs:
            force, speed = np.array(pairs).T
            ax.plot(force, speed, **{**style.MEASURED_STYLE, "label": measured.label})
            data["measured"] = dict(force=force, speed=speed)
    ax.set_xscale("log")
    ax.set_yscale("log")
    # Plain numbers on the speed axis: its range spans less than a decade.
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("Peak force [N]")
    ax.set_ylabel("Wave speed [m/s]")
    ax.legend(title="Striker speed", title_fontsize=6.5, loc="upper left")
    return FigureResult("fig8", fig, data, notes)


def _normalised_figure(name: str, runs: Mapping, series_names: Mapping[str, str], ylabel: str,
                       styles: Mapping[str, dict]):
    """One curve per run and series, each normalised by the run's E0."""
    fig = style.new_figure()
    ax = fig.add_subplot()
    data = {}
    for (label, run), color in zip(runs.items(), style.speed_colors(len(runs))):
        series = energy_series(run)
        shown = style.plotted(len(series["time"]))
        e0 = float(run.initial_energy)
        data[label] = dict(time=series["time"][shown], initial_energy=e0)
        for key, combine in series_names.items():
            value = sum(sign * series[term] for term, sign in _terms(combine))
            data[label][key] = value[shown] / e0
            ax.plot(data[label]["time"] * style.MS, data[label][key], color=color,
                    label=label if key == next(iter(series_names)) else None, **styles[key])
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel(ylabel)
    ax.set_xlim(0.0, max(d["time"][-1] for d in data.values()) * style.MS)
    ax.set_ylim(0.0, None)
    return fig, ax, data


def _terms(expression: str):
    """"a + b - c" -> [("a", 1), ("b", 1), ("c", -1)]."""
    terms, sign = [], 1.0
    for token in expression.split():
        if token in "+-":
            sign = 1.0 if token == "+" else -1.0
        else:
            terms.append((token, sign))
    return terms


@style.styled
def fig12(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Translational energy (KE + PE, Eqs 19-20) / E0 for the five striker speeds.

    data: {label: {time (Ts',) [s], translational (Ts',) fraction of E0,
    initial_energy [J]}} as drawn.
    """
    fig, ax, data = _normalised_figure("fig12", runs, {"translational": "translational"},
                                       "Translational energy / $E_0$", {"translational": {}})
    ax.legend(title="Striker speed", title_fontsize=6.5)
    return FigureResult("fig12", fig, data)


# What left translation through the tangential contacts: rotation, the
# tangential springs, their dampers and Coulomb sliding (W_K: the springs'
# stiffness-change work, MODEL.md). The paper calls this gap "rotational
# energy" in Fig 11; 1/2 I w^2 alone is drawn dashed beside it.
ROTATIONAL_CHANNEL = ("rotational_kinetic + tangential_elastic + tangential_damping_loss "
                      "+ friction_loss - stiffness_work")


@style.styled
def fig13(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Energy that went into rotational dynamics / E0 for the five striker speeds.

    Solid: everything the tangential (rotational) contact forces took from
    translation, KE_rot + E_s + D_t + D_c - W_K, the reading of the paper's
    Sec 4.3; dashed: the rotational kinetic energy 1/2 I w^2 alone.

    data: {label: {time (Ts',) [s], rotational (Ts',) and rotational_kinetic
    (Ts',) fractions of E0, initial_energy [J]}} as drawn.
    """
    fig, ax, data = _normalised_figure(
        "fig13", runs, {"rotational": ROTATIONAL_CHANNEL, "rotational_kinetic":
                        "rotational_kinetic"},
        "Rotational energy / $E_0$", {"rotational": {}, "rotational_kinetic":
                                       dict(linestyle="--", linewidth=0.7)})
    # two keys, each under its own title: colour = striker speed, line style = what is drawn
    speeds = ax.legend(title="Striker speed", title_fontsize=6.5, loc="lower right",
                       bbox_to_anchor=(1.0, 0.08))
    ax.add_artist(speeds)
    key = [Line2D([], [], color="0.2", label=r"$KE_{rot}+E_s+D_t+D_c-W_K$"),
           Line2D([], [], color="0.2", linestyle="--", linewidth=0.7,
                  label=r"$\frac{1}{2}I\omega^2$ alone")]
    ax.legend(handles=key, title="Energy", title_fontsize=6.5, loc="lower center",
              bbox_to_anchor=(0.42, 0.08))
    return FigureResult("fig13", fig, data)
