"""Figs 9-11: translational energy of the 1-2-1 channel, four model variants (Sec 4.3).

"Translational" is the paper's Eqs 19-20: kinetic energy 1/2 m |v|^2 of
every particle (striker included) and the normal elastic energy of every
contact. What the variants with rotation lose from it went into rotation,
the tangential springs and the dampers (the run's energy ledger has each).

- Fig 9: translational kinetic energy;
- Fig 10: normal elastic (potential) energy;
- Fig 11: their sum, with the gap between "Axial only" and "+ Rotational"
  shaded: the paper's rotational share (55.2% at about 1 ms).
"""

from __future__ import annotations

from typing import Mapping

from granchan.analysis import compare_energy, energy_series
from granchan.figures import _style as style
from granchan.figures.result import FigureResult
from granchan.io.measured import Measured

SHARE_TIME = 1e-3  # [s] where the paper quotes its energy shares


def _energy_figure(runs: Mapping, series_name: str, ylabel: str):
    fig = style.new_figure()
    ax = fig.add_subplot()
    data = {}
    for label, run in runs.items():
        series = energy_series(run)
        shown = style.plotted(len(series["time"]))
        data[label] = dict(time=series["time"][shown], energy=series[series_name][shown])
        ax.plot(data[label]["time"] * style.MS, data[label]["energy"] * style.MJ, label=label,
                **style.VARIANT_STYLE[label])
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel(ylabel)
    ax.set_xlim(0.0, max(d["time"][-1] for d in data.values()) * style.MS)
    ax.set_ylim(0.0, None)
    return fig, ax, data


@style.styled
def fig9(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Translational kinetic energy of the whole channel (striker included).

    data: {label: {time (Ts',) [s], energy (Ts',) [J]}} as drawn.
    """
    fig, ax, data = _energy_figure(runs, "translational_kinetic",
                                   "Kinetic energy [mJ]")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2)
    return FigureResult("fig9", fig, data)


@style.styled
def fig10(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Normal elastic (Hertz) energy of all contacts, bead-wall ones included.

    data: {label: {time (Ts',) [s], energy (Ts',) [J]}} as drawn.
    """
    fig, ax, data = _energy_figure(runs, "normal_elastic", "Potential energy [mJ]")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2)
    return FigureResult("fig10", fig, data)


@style.styled
def fig11(runs: Mapping, measured: Measured | None = None) -> FigureResult:
    """Total translational energy (kinetic + potential), the rotational share shaded.

    The shade spans "Axial only" to "+ Rotational"; the drops from one
    variant to the next at 1 ms are the paper's 55.2%, 3.34% and 22.9%
    (fractions of E0, :func:`granchan.analysis.compare_energy`).

    data: {label: {time (Ts',) [s], energy (Ts',) [J]}} as drawn and
    "drops": {variant label: drop in translational energy from the previous
    variant at 1 ms, fraction of E0} (absent if a run ends before 1 ms).
    """
    fig, ax, data = _energy_figure(runs, "translational",
                                   "Translational energy [mJ]")
    axial, rotational = data.get("Axial only"), data.get("+ Rotational")
    notes = []
    if axial is not None and rotational is not None and len(axial["time"]) == len(
            rotational["time"]):
        ax.fill_between(axial["time"] * style.MS, rotational["energy"] * style.MJ,
                        axial["energy"] * style.MJ, color="tab:red", alpha=0.12, linewidth=0,
                        label="Rotational share")
    labels = list(runs)
    if min(run.sensor_time[-1] for run in runs.values()) >= SHARE_TIME:
        comparison = compare_energy([runs[k] for k in labels], labels, at=SHARE_TIME)
        data["drops"] = {d["variant"]: d["translational"] for d in comparison.differences}
        ax.axvline(SHARE_TIME * style.MS, color="0.25", linewidth=0.6, linestyle=(0, (2, 2)))
        ax.annotate("1 ms", (SHARE_TIME * style.MS, 0.0), xycoords=("data", "axes fraction"),
                    xytext=(2, 2), textcoords="offset points", va="bottom", fontsize=6.5)
        notes = [f"{label}: translational energy {100 * drop:.1f}% of E0 below the previous "
                 f"variant at 1 ms" for label, drop in data["drops"].items()]
    # above the axes: inside, the legend would cover the shaded share
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2)
    return FigureResult("fig11", fig, data, notes)
