"""Plots of one's own runs (``granchan plot RUN.h5 [RUN2.h5 ...] -o DIR``).

Four plots, each a function of ``{label: run}`` returning a
:class:`~granchan.figures.result.FigureResult` (figure plus the arrays drawn,
SI units), so a notebook can call them as well:

- ``traces``: the sensor traces as a waterfall (as the paper's Fig 5): trace
  k drawn at height k + F/division; several runs overlay, one colour each;
- ``map``: a space-time map of the contact force along the chain or channel,
  beads (ordered by initial x) against time, the picture of a travelling
  solitary wave; one panel per run. From the run's saved contact lists
  (``output.contacts``: elastic and damping normal force) when it has them,
  else the elastic Hertz force recomputed from the saved states
  (:func:`granchan.figures.animate.bead_forces`, the run's per-particle moduli);
- ``peaks``: peak force at each sensor and wave speed between sensors against
  position along x; runs overlay;
- ``energy``: the energy ledger over time, stacked (KE, KE_rot, PE, E_s,
  D_n, D_t, D_c; W_K below zero), E0 dashed; one panel per run.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from granchan.analysis import energy_series, wave_table
from granchan.errors import InputError
from granchan.figures import _style as style
from granchan.figures.result import FigureResult

PLOTS = ("traces", "map", "peaks", "energy")

# Stacked ledger terms (label, key), bottom to top.
LEDGER = (("KE", "translational_kinetic"), ("KE_rot", "rotational_kinetic"),
          ("PE", "normal_elastic"), ("E_s", "tangential_elastic"),
          ("D_n", "normal_damping_loss"), ("D_t", "tangential_damping_loss"),
          ("D_c", "friction_loss"))
PLASTIC = ("W_p", "plastic_loss")  # stacked on top where a run has plastic work (Thornton)
MM = 1e3  # m -> mm


def _colors(count: int) -> list:
    return [f"C{k % 10}" for k in range(count)]


@style.styled
def traces(runs: Mapping) -> FigureResult:
    """Sensor traces, trace k at height k + F/division (division: a round number of N).

    data: {label: {time (Ts',) [s], force (Ts', S) [N] as drawn}}, "division" [N].
    """
    peak = max(float(np.max(run.sensor_force, initial=0.0)) for run in runs.values())
    division = _round_up(peak)
    count = max(run.sensor_force.shape[1] for run in runs.values())
    fig = style.new_figure(0.9 + 0.22 * count + 0.1 * len(runs), style.COLUMN_WIDTH * 1.4)
    ax = fig.add_subplot()
    data = {"division": division}
    for (label, run), color in zip(runs.items(), _colors(len(runs))):
        shown = style.plotted(len(run.sensor_time))
        time, force = run.sensor_time[shown], run.sensor_force[shown]
        data[label] = dict(time=time, force=force)
        for k in range(force.shape[1]):
            ax.plot(time * style.MS, k + 1 + force[:, k] / division, color=color,
                    linewidth=0.7, label=label if k == 0 else None)
    ax.set_yticks(range(1, count + 1))
    ax.set_ylim(0.5, count + 1.3)
    ax.set_xlim(0.0, max(float(r.sensor_time[-1]) for r in runs.values()) * style.MS)
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel(f"Sensor (1 unit = {division:g} N)")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=min(len(runs), 2))
    return FigureResult("traces", fig, data)


def _round_up(value: float) -> float:
    """1, 2 or 5 times a power of ten, >= value (the waterfall's division)."""
    if value <= 0.0:
        return 1.0
    power = 10.0 ** math.floor(math.log10(value))
    return next(m * power for m in (1, 2, 5, 10) if m * power >= value)


def bead_force_map(run) -> tuple[np.ndarray, np.ndarray, str]:
    """(time (T,) [s], force (T, N) [N] largest contact force on each bead, what it is)."""
    from granchan.figures.animate import bead_forces  # scipy's k-d tree: import when drawn

    if len(run.time) == 0 or np.asarray(run.position).ndim != 3:
        raise InputError(f"{run.path or 'run'}: no saved states to map "
                         "(read the run with its states)")
    frames = run.contacts
    if frames is None:
        return np.asarray(run.time), bead_forces(run), "elastic contact force [N]"
    n = len(run.radius)
    force = np.zeros((len(frames), n))
    for k in range(len(frames)):
        rows = frames.frame(k)
        for side in (0, 1):
            np.maximum.at(force[k], frames.pair[rows, side], frames.normal_force[rows])
    return frames.time, force, "normal contact force [N]"


@style.styled
def force_map(runs: Mapping) -> FigureResult:
    """Beads (ordered by initial x) x time, coloured by the largest contact force on each.

    data: {label: {time (T,) [s], force (T, N) [N] (beads in drawn order),
    order (N,) particle indices bottom to top}}.
    """
    fig = style.new_figure(0.6 + 2.0 * len(runs), style.COLUMN_WIDTH * 1.4)
    axes = fig.subplots(len(runs), 1, squeeze=False)[:, 0]
    data = {}
    for ax, (label, run) in zip(axes, runs.items()):
        time, force, what = bead_force_map(run)
        x0 = np.asarray(run.position)[0, :, 0]
        order = np.argsort(x0, kind="stable")
        data[label] = dict(time=time, force=force[:, order], order=order)
        edges = _edges(time) * style.MS
        mesh = ax.pcolormesh(edges, np.arange(len(order) + 1) - 0.5, force[:, order].T,
                             cmap="inferno", shading="flat", rasterized=True)
        fig.colorbar(mesh, ax=ax, label=what, pad=0.01)
        ax.set_ylabel("bead (by initial x)")
        ax.set_title(label, loc="left")
    axes[-1].set_xlabel("Time [ms]")
    return FigureResult("map", fig, data)


def _edges(time: np.ndarray) -> np.ndarray:
    """Cell edges around the frame times (each frame a cell centred on its time)."""
    if len(time) == 1:
        return np.array([time[0] - 0.5, time[0] + 0.5]) * (time[0] or 1.0)
    middle = 0.5 * (time[1:] + time[:-1])
    return np.concatenate([[2 * time[0] - middle[0]], middle, [2 * time[-1] - middle[-1]]])


@style.styled
def peaks(runs: Mapping) -> FigureResult:
    """Peak force at each sensor (top) and wave speed between sensors (bottom) vs x.

    Peaks the run did not resolve (the wave had not passed, or the force
    still rose, when the run ended) are drawn hollow and not joined.

    data: {label: {x (S,) [m] sensor positions, peak_force (S,) [N],
    x_mid (S-1,) [m] interval midpoints, speed (S-1,) [m/s] (NaN: not resolved)}}.
    """
    fig = style.new_figure(3.8, style.COLUMN_WIDTH * 1.2)
    top, bottom = fig.subplots(2, 1, sharex=True)
    data = {}
    markers = "osD^v<>p*h"
    for n, ((label, run), color) in enumerate(zip(runs.items(), _colors(len(runs)))):
        table = wave_table(run)
        x = table.position[:, 0]
        x_mid = 0.5 * (x[1:] + x[:-1])
        data[label] = dict(x=x, peak_force=table.peak_force, x_mid=x_mid, speed=table.speed)
        marker = dict(color=color, marker=markers[n % len(markers)], markersize=3,
                      linewidth=0.8)
        resolved = np.asarray(table.resolved, dtype=bool)
        top.plot(x * MM, np.where(resolved, table.peak_force, np.nan), label=label, **marker)
        # not resolved (the wave had not passed when the run ended): hollow, unjoined
        top.plot(x[~resolved] * MM, table.peak_force[~resolved], linestyle="none",
                 markerfacecolor="none", **{**marker, "linewidth": 0})
        bottom.plot(x_mid * MM, table.speed, **marker)
    top.set_ylabel("Peak force [N]")
    bottom.set_ylabel("Wave speed [m/s]")
    bottom.set_xlabel("Initial x of the sensor bead [mm]  (speeds: interval midpoints)")
    top.legend(loc="best")
    return FigureResult("peaks", fig, data)


@style.styled
def energy(runs: Mapping) -> FigureResult:
    """The ledger's terms stacked over time [mJ], E0 dashed; W_K drawn below zero.

    data: {label: {time (Ts',) [s], <term> (Ts',) [J] for the stacked terms,
    stiffness_work (Ts',) [J], initial_energy [J]}}.
    """
    fig = style.new_figure(0.6 + 2.1 * len(runs), style.COLUMN_WIDTH * 1.4)
    axes = fig.subplots(len(runs), 1, squeeze=False)[:, 0]
    data = {}
    for ax, (label, run) in zip(axes, runs.items()):
        series = energy_series(run)
        ledger = LEDGER + ((PLASTIC,) if series["plastic_loss"].any() else ())
        colors = [f"C{k}" for k in range(len(ledger))]
        shown = style.plotted(len(series["time"]))
        time = series["time"][shown]
        terms = {key: series[key][shown] for _, key in ledger}
        data[label] = dict(time=time, **terms, stiffness_work=series["stiffness_work"][shown],
                           initial_energy=float(run.initial_energy))
        ax.stackplot(time * style.MS, *(terms[key] * style.MJ for _, key in ledger),
                     labels=[name for name, _ in ledger], colors=colors, linewidth=0)
        ax.fill_between(time * style.MS, -series["stiffness_work"][shown] * style.MJ, 0.0,
                        color="0.6", label="-W_K", linewidth=0)
        ax.axhline(run.initial_energy * style.MJ, color="black", linestyle="--",
                   linewidth=0.7, label="E0")
        ax.set_xlim(time[0] * style.MS, time[-1] * style.MS)
        ax.set_ylabel("Energy [mJ]")
        ax.set_title(label, loc="left")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=6)
    axes[-1].set_xlabel("Time [ms]")
    return FigureResult("energy", fig, data)


DRAW = {"traces": traces, "map": force_map, "peaks": peaks, "energy": energy}


def parse_only(text: str | None) -> list[str]:
    """``--only traces,map`` -> ["traces", "map"]; None -> all. InputError for a typo."""
    if not text:
        return list(PLOTS)
    names = [name.strip() for name in text.split(",") if name.strip()]
    for name in names:
        if name not in PLOTS:
            raise InputError(f"--only: expected names from {', '.join(PLOTS)}, got {name!r}")
    return [name for name in PLOTS if name in names]


def run_labels(paths) -> list[str]:
    """Labels for runs: file stems where they tell the runs apart, else the paths."""
    from pathlib import Path

    stems = [Path(p).stem for p in paths]
    return stems if len(set(stems)) == len(stems) else [str(p) for p in paths]


def plot_runs(runs: Mapping, only=PLOTS) -> dict[str, FigureResult]:
    """{plot name: FigureResult} for ``{label: run}`` (runs read with their states)."""
    return {name: DRAW[name](runs) for name in only}
