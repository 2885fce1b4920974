"""Figs 3-4: the 64-bead 1D chain (Yang & Sutton 2015, Sec 4.1).

Fig 3: the force profile at every sensor bead (beads 1, 4, 7, ..., the
paper's "every three particle spot") of the damped chain (a_n = 6.313e-3),
with an inset of the peak force against sensor position.
Fig 4: the chain's translational kinetic, potential and total energy (the
paper's Eqs 19-20), undamped (solid) and damped (dotted).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import BoundaryNorm, ListedColormap

from granchan.analysis import energy_series, wave_table
from granchan.figures import _style as style
from granchan.figures._measured import first_trial_traces, peak_stats
from granchan.figures.result import FigureResult
from granchan.io.measured import Measured


@style.styled
def fig3(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Force profiles at the 1D chain's sensors, inset: peak force vs position.

    runs: {"damped": the chain64 run}. measured: optional 1D-chain data,
    drawn as solid black curves (first trial) and inset points with error
    bars (trial mean and standard deviation), as the paper draws its experiment.

    data: time (Ts',) [s] and force (Ts', S) [N] as drawn (every k-th sample,
    :func:`~granchan.figures._style.plotted`), bead (S,), position (S,)
    sensor position numbers, peak_force (S,) [N], peak_time (S,) [s].
    """
    run = runs["damped"]
    table = wave_table(run)
    shown = style.plotted(len(run.sensor_time))
    time, force = run.sensor_time[shown], run.sensor_force[shown]
    count = force.shape[1]
    position = np.arange(1, count + 1)

    fig = style.new_figure(2.8)
    ax = fig.add_subplot()
    simulated_style = dict(linestyle=":" if measured is not None else "-", linewidth=0.8)
    for k, color in enumerate(style.position_colors(count)):
        ax.plot(time * style.MS, force[:, k], color=color, **simulated_style)
    if measured is not None:
        measured.check_sensors(count)
        for _, (t, f) in sorted(first_trial_traces(measured).items()):
            ax.plot(t * style.MS, f, color="black", linewidth=0.7)
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel("Force [N]")
    ax.set_xlim(0.0, run.sensor_time[-1] * style.MS)
    ax.set_ylim(0.0, 1.6 * float(np.max(table.peak_force)))
    note = f"dotted: simulation; solid: {measured.label.lower()}" if measured is not None else \
        f"sensor beads {table.bead[0]}, {table.bead[1]}, ..., {table.bead[-1]}"
    ax.text(0.02, 0.97, note, transform=ax.transAxes, va="top", fontsize=6.5)

    _sensor_key(fig, ax, table.bead, style.position_colors(count))

    inset = ax.inset_axes([0.52, 0.67, 0.45, 0.29])
    # the last sensor is the free-end bead: with no bead behind it, it is not a
    # point of the same curve (its force is the end's reflection), so it is not joined
    free_end = int(table.bead[-1]) == len(run.radius) - 1
    joined = count - 1 if free_end else count
    inset.plot(position[:joined], table.peak_force[:joined], "o--", color="0.3",
               markersize=2.0, linewidth=0.7)
    if free_end:
        inset.plot(position[-1], table.peak_force[-1], "o", color="0.3", markersize=2.4,
                   markerfacecolor="none", markeredgewidth=0.6)
        inset.annotate("free end", (position[-1], table.peak_force[-1]), xytext=(-3, 2),
                       textcoords="offset points", ha="right", fontsize=5)
    if measured is not None:
        stats = peak_stats(measured)
        inset.errorbar(stats.position, stats.mean, yerr=stats.std, fmt="s", color="black",
                       markersize=2.0, elinewidth=0.6, capsize=1.5)
    inset.set_xlabel("Sensor position", fontsize=6, labelpad=1)
    inset.set_ylabel("Peak force [N]", fontsize=6, labelpad=1)
    inset.tick_params(labelsize=5.5, length=2)
    data = dict(time=time, force=force, bead=table.bead, position=position,
                peak_force=table.peak_force, peak_time=table.peak_time)
    return FigureResult("fig3", fig, data)


def _sensor_key(fig, ax, beads, colors) -> None:
    """A colour bar naming the sensor bead of each trace colour."""
    count = len(beads)
    mappable = ScalarMappable(BoundaryNorm(np.arange(0.5, count + 1.5), count),
                              ListedColormap(colors))
    bar = fig.colorbar(mappable, ax=ax, pad=0.01, fraction=0.04, aspect=30)
    step = max(1, count // 5)
    ticks = [k for k in range(1, count + 1, step) if count - k >= step / 2] + [count]
    bar.set_ticks(ticks, labels=[str(int(beads[k - 1])) for k in ticks])
    bar.ax.minorticks_off()
    bar.ax.tick_params(labelsize=6, length=1.5)
    bar.set_label("Sensor bead", fontsize=7, labelpad=1)


@style.styled
def fig4(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Kinetic, potential and total (translational) energy of the 1D chain.

    runs: {"undamped": chain64-undamped, "damped": chain64}. Solid curves
    are the undamped chain, dotted the damped one, as in the paper.

    data: {"undamped" | "damped": {time (Ts',) [s], kinetic, potential,
    total (Ts',) [J]}} as drawn; total = kinetic + potential (Eqs 19 + 20).
    """
    fig = style.new_figure()
    ax = fig.add_subplot()
    data = {}
    for label, linestyle in (("undamped", "-"), ("damped", ":")):
        series = energy_series(runs[label])
        shown = style.plotted(len(series["time"]))
        curves = dict(time=series["time"][shown],
                      kinetic=series["translational_kinetic"][shown],
                      potential=series["normal_elastic"][shown],
                      total=series["translational"][shown])
        data[label] = curves
        for name in ("kinetic", "potential", "total"):
            ax.plot(curves["time"] * style.MS, curves[name] * style.MJ, linestyle=linestyle,
                    color=style.ENERGY_COLOR[name], linewidth=1.3 if linestyle == ":" else 0.9,
                    label=f"{name.capitalize()}, {label}")
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel("Energy [mJ]")
    ax.set_xlim(0.0, data["damped"]["time"][-1] * style.MS)
    ax.set_ylim(0.0, None)
    ax.legend(ncol=2, loc="lower center", bbox_to_anchor=(0.5, 0.02))
    return FigureResult("fig4", fig, data)
