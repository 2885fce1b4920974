"""Figs 5-7: the 1-2-1 channel's waves under the paper's four model variants (Sec 4.2).

Sensor position k is the k-th neck bead (position 1 is the bead the striker
hits); the figures show positions 1-10.

- Fig 5: force profiles at the neck sensors, offset by sensor position;
- Fig 6: peak force against sensor position;
- Fig 7: wave speed between consecutive sensors (straight-line distance over
  the time between the two force peaks, the paper's Delta L / Delta tau),
  drawn at the interval's midpoint.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from granchan.analysis import wave_table
from granchan.figures import _style as style
from granchan.figures._cases import SENSOR_POSITIONS
from granchan.figures._measured import first_trial_traces, peak_stats, speed_stats
from granchan.figures.result import FigureResult
from granchan.io.measured import Measured


def _positions(run) -> int:
    """How many sensor positions the 1-2-1 figures show (at most 10)."""
    return min(SENSOR_POSITIONS, run.sensor_force.shape[1])


@style.styled
def fig5(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Force profiles at neck sensors 1-10, one line style per variant, offset by position.

    runs: {variant label: run} for the four variants. Each trace is drawn
    at height k + F / division, k its sensor position, so one unit on the
    vertical axis is ``division`` newtons (a round number above the largest
    peak). measured: optional 1-2-1 data, first trial, solid black.

    data: {label: {time (Ts',) [s], force (Ts', K) [N] as drawn}},
    "division" [N], "time_limit" [s] (the drawn time range).
    """
    first = next(iter(runs.values()))
    count = _positions(first)
    tables = {label: wave_table(run) for label, run in runs.items()}
    peak = max(float(np.max(t.peak_force[:count])) for t in tables.values())
    division = 50.0 * math.ceil(peak / 50.0)
    last_peak = max(float(t.peak_time[count - 1]) for t in tables.values())
    time_limit = min(float(first.sensor_time[-1]), last_peak + 2.5e-4)

    fig = style.new_figure(3.6)
    ax = fig.add_subplot()
    data = {"division": division, "time_limit": time_limit}
    for label, run in runs.items():
        keep = style.plotted(int(np.searchsorted(run.sensor_time, time_limit, "right")))
        time, force = run.sensor_time[keep], run.sensor_force[keep, :count]
        data[label] = dict(time=time, force=force)
        for k in range(count):
            ax.plot(time * style.MS, k + 1 + force[:, k] / division,
                    label=label if k == 0 else None,
                    **{"linewidth": 0.8, **style.VARIANT_STYLE[label]})
    if measured is not None:
        measured.check_sensors(first.sensor_force.shape[1])
        traces = sorted(first_trial_traces(measured, count).items())
        for n, (k, (t, f)) in enumerate(traces):
            ax.plot(t * style.MS, k + f / division, color="black", linewidth=0.7,
                    label=measured.label if n == 0 else None)
    ax.set_xlim(0.0, time_limit * style.MS)
    ax.set_ylim(0.6, count + 1.2)
    ax.set_yticks(range(1, count + 1))
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel(f"Sensor position  (1 unit = {division:g} N)")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=6)
    return FigureResult("fig5", fig, data)


@style.styled
def fig6(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Peak force at neck sensors 1-10 for the four variants.

    measured: optional 1-2-1 data: the trial mean and standard deviation of
    the peak force at each position (points with error bars).

    data: {label: {position (K,), peak_force (K,) [N], peak_time (K,) [s]}}.
    """
    fig = style.new_figure()
    ax = fig.add_subplot()
    data = {}
    for label, run in runs.items():
        count = _positions(run)
        table = wave_table(run)
        position = np.arange(1, count + 1)
        data[label] = dict(position=position, peak_force=table.peak_force[:count],
                           peak_time=table.peak_time[:count])
        ax.plot(position, table.peak_force[:count], label=label, **style.VARIANT_STYLE[label])
    if measured is not None:
        measured.check_sensors(next(iter(runs.values())).sensor_force.shape[1])
        stats = peak_stats(measured, SENSOR_POSITIONS)
        style.measured_errorbars(ax, stats, measured.label)
        data["measured"] = dict(position=stats.position, peak_force=stats.mean, std=stats.std)
    ax.set_xlabel("Sensor position")
    ax.set_ylabel("Peak force [N]")
    ax.set_xticks(range(1, SENSOR_POSITIONS + 1))
    ax.set_ylim(0.0, None)
    ax.legend()
    return FigureResult("fig6", fig, data)


@style.styled
def fig7(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Wave speed between consecutive neck sensors (1-2, ..., 9-10) for the four variants.

    measured: optional 1-2-1 data with peak times: the trial mean and
    standard deviation of each interval's speed.

    data: {label: {position (K-1,) interval midpoints k + 0.5, speed (K-1,) [m/s]}}.
    """
    fig = style.new_figure()
    ax = fig.add_subplot()
    data = {}
    for label, run in runs.items():
        count = _positions(run)
        table = wave_table(run)
        position = np.arange(1, count) + 0.5
        data[label] = dict(position=position, speed=table.speed[:count - 1])
        ax.plot(position, table.speed[:count - 1], label=label, **style.VARIANT_STYLE[label])
    if measured is not None:
        first = next(iter(runs.values()))
        stats = speed_stats(measured, wave_table(first).position, SENSOR_POSITIONS)
        style.measured_errorbars(ax, stats, measured.label)
        data["measured"] = dict(position=stats.position, speed=stats.mean, std=stats.std)
    # each speed belongs to the interval between two sensors: ticks name the pair
    ax.set_xlabel("Sensor interval (between positions k and k+1)")
    ax.set_ylabel("Wave speed [m/s]")
    ax.set_xticks(np.arange(1, SENSOR_POSITIONS) + 0.5,
                  [f"{k}-{k + 1}" for k in range(1, SENSOR_POSITIONS)])
    ax.tick_params(axis="x", labelsize=6)
    ax.set_xlim(1.0, SENSOR_POSITIONS)
    ax.legend()
    return FigureResult("fig7", fig, data)
