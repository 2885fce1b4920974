"""Plots of one's own runs (``granchan plot RUN.h5 [RUN2.h5 ...] -o DIR``).

Four plots, each a function of ``{label: run}`` returning a
:class:`~granchan.figures.result.FigureResult` (figure plus the arrays drawn,
SI units), so a notebook can call them as well:

- ``traces``: the sensor traces as a waterfall (as the paper's Fig 5): trace
  k drawn at height k + F/division_k. ``scale="sensor"`` (the default) gives
  each trace its own division (1, 2 or 5 times a power of ten N, written at
  the trace's right end), so a 23 N sensor far down the chain is a pulse, not
  a flat line next to a 2 kN one; ``scale="common"``: one division for all;
  several runs overlay, each with its own colour and line style, the legend
  naming the run and the overrides that tell it from the others;
- ``map``: a space-time map along the chain or channel, one row per bead
  (ordered by initial x; the striker left out; a 3D run: the beads along the
  struck line, its sensors) against time, the picture of a
  travelling solitary wave; one panel per run, on a logarithmic colour scale
  spanning ``MAP_DECADES`` decades below the largest value (less is drawn in
  the lowest colour), so the weak front far down the chain shows.
  ``quantity="force"``: the largest normal contact force on each bead [N],
  from the run's saved contact lists (``output.contacts``: elastic and
  damping force) when it has them, else the elastic Hertz force recomputed
  from the saved states (:func:`granchan.figures.animate.bead_forces`, the
  run's per-particle moduli); ``quantity="speed"``: each bead's speed |v| [m/s];
- ``peaks``: peak force at each sensor and wave speed between sensors against
  position along x; runs overlay;
- ``energy``: the energy ledger over time as fractions of E0, stacked
  (translational kinetic, rotational kinetic, normal elastic, tangential
  elastic, normal damping loss, tangential damping loss, friction loss; the
  stiffness work W_K below zero), E0 = 1 dashed; one panel per run.

Every figure's title names the runs and their overrides (the config keys
that differ from the config file each run records, ``config_source``).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from granchan.analysis import energy_series, wave_table
from granchan.errors import InputError
from granchan.figures import _style as style
from granchan.figures._titles import (config_overrides, distinct_overrides as _distinct_overrides,
                                      run_overrides, run_title, title as _title)
from granchan.figures.result import FigureResult

PLOTS = ("traces", "map", "peaks", "energy")
SCALES = ("sensor", "common")     # traces: a division per trace, or one for all
QUANTITIES = ("force", "speed")   # map: what colours a bead
MAP_DECADES = 3.0                 # the map's log colour scale: largest value / 10**3 and up
TRACE_DECADES = 3.0               # traces: no division below the largest peak / 10**3

# Stacked ledger terms (label, key), bottom to top; the paper's symbols in brackets.
LEDGER = (("translational kinetic (KE)", "translational_kinetic"),
          ("rotational kinetic (KE_rot)", "rotational_kinetic"),
          ("normal elastic (PE)", "normal_elastic"),
          ("tangential elastic (E_s)", "tangential_elastic"),
          ("normal damping loss (D_n)", "normal_damping_loss"),
          ("tangential damping loss (D_t)", "tangential_damping_loss"),
          ("friction loss (D_c)", "friction_loss"))
# stacked on top where a run has plastic work (Thornton)
PLASTIC = ("plastic loss (W_p)", "plastic_loss")
STIFFNESS_WORK = "stiffness work (-W_K)"
MM = 1e3  # m -> mm
LINESTYLES = ("-", "--", ":", "-.")


def _colors(count: int) -> list:
    return [f"C{k % 10}" for k in range(count)]


def _linestyles(count: int) -> list:
    return [LINESTYLES[k % len(LINESTYLES)] for k in range(count)]


@style.styled
def traces(runs: Mapping, scale: str = "sensor") -> FigureResult:
    """Sensor traces, trace k at height k + F/division_k (division: a round number of N).

    scale: "sensor" (each trace its own division, from its largest force over
    the runs, written at its right end, but no smaller than TRACE_DECADES decades
    below the largest peak of all, so a sensor the wave has not reached stays
    flat) or "common" (one division for all).

    data: {label: {time (Ts',) [s], force (Ts', S) [N] as drawn}}, "division" [N]
    (the common division), "scale" (S,) [N] (the division of each trace as drawn),
    "mode" (``scale``).
    """
    if scale not in SCALES:
        raise InputError(f"--scale: expected one of {', '.join(SCALES)}, got {scale!r}")
    peak = max(float(np.max(run.sensor_force, initial=0.0)) for run in runs.values())
    division = _round_up(peak)
    count = max(run.sensor_force.shape[1] for run in runs.values())
    per_sensor = np.zeros(count)
    for run in runs.values():
        force = np.asarray(run.sensor_force)
        if force.size:
            top = force.max(axis=0)
            per_sensor[:len(top)] = np.maximum(per_sensor[:len(top)], top)
    # a trace far below the largest (a sensor the wave has not reached: numerical noise
    # of 1e-9 N) is not blown up to a full row: no division below TRACE_DECADES under it
    floor = peak * 10.0 ** -TRACE_DECADES
    divisions = (np.array([_round_up(max(float(p), floor)) for p in per_sensor])
                 if scale == "sensor" else np.full(count, division))
    fig = style.new_figure(1.3 + 0.22 * count + 0.12 * len(runs), style.COLUMN_WIDTH * 1.4)
    ax = fig.add_subplot()
    data = {"division": division, "scale": divisions, "mode": scale}
    distinct = _distinct_overrides(runs)
    for (label, run), color, dash in zip(runs.items(), _colors(len(runs)),
                                         _linestyles(len(runs))):
        shown = style.plotted(len(run.sensor_time))
        time, force = run.sensor_time[shown], run.sensor_force[shown]
        data[label] = dict(time=time, force=force)
        legend = label + (f" ({', '.join(distinct[label])})" if distinct[label] else "")
        for k in range(force.shape[1]):
            ax.plot(time * style.MS, k + 1 + force[:, k] / divisions[k], color=color,
                    linestyle=dash, linewidth=0.7, label=legend if k == 0 else None)
    if scale == "sensor":
        for k, d in enumerate(divisions):
            ax.annotate(_newtons(d), (1.0, k + 1), xycoords=("axes fraction", "data"),
                        xytext=(2, 0), textcoords="offset points", va="bottom", fontsize=6)
    ax.set_yticks(range(1, count + 1))
    ax.set_ylim(0.5, count + 1.3)
    ax.set_xlim(0.0, max(float(r.sensor_time[-1]) for r in runs.values()) * style.MS)
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel("Sensor (trace k: k + F / division; divisions at right)" if scale == "sensor"
                  else f"Sensor (1 unit = {division:g} N)")
    ax.legend(loc="upper right", fontsize=6)
    _title(fig, runs, "Sensor force traces" + (", each on its own scale" if scale == "sensor"
                                                else ""))
    return FigureResult("traces", fig, data)


def _newtons(value: float) -> str:
    """A division as text: 20 N, 2 kN, 500 mN."""
    for factor, unit in ((1e3, "kN"), (1.0, "N"), (1e-3, "mN"), (1e-6, "uN")):
        if value >= factor:
            return f"{value / factor:g} {unit}"
    return f"{value:.1g} N"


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


def bead_speed_map(run) -> tuple[np.ndarray, np.ndarray, str]:
    """(time (T,) [s], speed (T, N) [m/s] |v| of each particle, what it is)."""
    if len(run.time) == 0 or np.asarray(run.velocity).ndim != 3:
        raise InputError(f"{run.path or 'run'}: no saved velocities to map "
                         "(read the run with its states)")
    return np.asarray(run.time), np.linalg.norm(run.velocity, axis=2), "bead speed |v| [m/s]"


@style.styled
def force_map(runs: Mapping, quantity: str = "force") -> FigureResult:
    """Beads (one row each, ordered by initial x) x time, coloured on a log scale by the
    largest normal contact force on each (``quantity="force"``) or by its speed ("speed").
    A 3D run's map has the beads along the struck line only (its sensors: the whole
    crystal's rows would interleave beads far from the line).

    The striker (particle 0) is left out: its row would only show the impact. The
    colour scale spans MAP_DECADES decades below the panel's largest value.

    data: {label: {time (T,) [s], force (T, N-1) [N] or speed (T, N-1) [m/s] (beads in
    drawn order), order (N-1,) particle indices bottom to top, vmin, vmax (the colour
    scale's ends), quantity (what the colour bar says)}}.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import MaxNLocator

    if quantity not in QUANTITIES:
        raise InputError(f"--quantity: expected one of {', '.join(QUANTITIES)}, "
                         f"got {quantity!r}")
    fig = style.new_figure(0.9 + 2.0 * len(runs), style.COLUMN_WIDTH * 1.4)
    axes = fig.subplots(len(runs), 1, squeeze=False)[:, 0]
    data = {}
    cmap = matplotlib_colormap("inferno")
    for ax, (label, run) in zip(axes, runs.items()):
        time, values, what = (bead_force_map(run) if quantity == "force"
                              else bead_speed_map(run))
        x0 = np.asarray(run.position)[0, :, 0]
        beads = np.arange(1, len(x0)) if len(x0) > 1 else np.arange(len(x0))
        along_line = _on_struck_line(run)
        if along_line:  # 3D: the beads along the struck line, not the whole crystal
            beads = np.asarray(run.packing.sensors, dtype=np.int64)
        order = beads[np.argsort(x0[beads], kind="stable")]
        shown = values[:, order]
        vmax = float(shown.max(initial=0.0)) or 1.0
        vmin = vmax * 10.0 ** -MAP_DECADES
        data[label] = {"time": time, quantity: shown, "order": order, "vmin": vmin,
                       "vmax": vmax, "quantity": what}
        edges = _edges(time) * style.MS
        mesh = ax.pcolormesh(edges, np.arange(len(order) + 1) + 0.5,
                             np.clip(shown, vmin, None).T, cmap=cmap,
                             norm=LogNorm(vmin=vmin, vmax=vmax), shading="flat",
                             rasterized=True)
        # "largest normal contact force\non the bead [N]", "bead speed |v|\n[m/s]"
        bar_label = (f"largest {what.replace(' [', chr(10) + 'on the bead [')}"
                     if quantity == "force" else what.replace(" [", "\n["))
        fig.colorbar(mesh, ax=ax, label=bar_label, pad=0.01)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(0.5, len(order) + 0.5)
        ax.set_ylabel("Bead on the struck line\n(1 = first by initial x)" if along_line
                      else "Bead (1 = first by initial x)")
        ax.set_title(label, loc="left")
    axes[-1].set_xlabel("Time [ms]")
    _title(fig, runs, "Space-time map: " + ("largest normal contact force on each bead"
                                             if quantity == "force" else "bead speed")
           + f" (log scale, {MAP_DECADES:g} decades)")
    return FigureResult("map", fig, data)


def _on_struck_line(run) -> bool:
    """Whether the map of ``run`` shows only the beads along the struck line: a 3D run with
    sensors (sensors.beads = "auto" picks that line: docs/geometries.md, "3D")."""
    return np.asarray(run.position).shape[-1] == 3 and len(run.packing.sensors) > 0


def matplotlib_colormap(name: str):
    """A copy of matplotlib's colormap ``name`` whose values below the scale take its lowest
    colour (the map's faint background)."""
    import matplotlib

    cmap = matplotlib.colormaps[name]
    return cmap.with_extremes(under=cmap(0.0))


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
    distinct = _distinct_overrides(runs)
    for n, ((label, run), color) in enumerate(zip(runs.items(), _colors(len(runs)))):
        table = wave_table(run)
        x = table.position[:, 0]
        x_mid = 0.5 * (x[1:] + x[:-1])
        data[label] = dict(x=x, peak_force=table.peak_force, x_mid=x_mid, speed=table.speed)
        marker = dict(color=color, marker=markers[n % len(markers)], markersize=3,
                      linewidth=0.8, linestyle=LINESTYLES[n % len(LINESTYLES)])
        resolved = np.asarray(table.resolved, dtype=bool)
        legend = label + (f" ({', '.join(distinct[label])})" if distinct[label] else "")
        top.plot(x * MM, np.where(resolved, table.peak_force, np.nan), label=legend, **marker)
        # not resolved (the wave had not passed when the run ended): hollow, unjoined
        top.plot(x[~resolved] * MM, table.peak_force[~resolved],
                 markerfacecolor="none", **{**marker, "linewidth": 0, "linestyle": "none"})
        bottom.plot(x_mid * MM, table.speed, **marker)
    top.set_ylabel("Peak force [N]")
    bottom.set_ylabel("Wave speed [m/s]")
    bottom.set_xlabel("Initial x of the sensor bead [mm]  (speeds: interval midpoints)")
    top.legend(loc="best")
    _title(fig, runs, "Peak force and wave speed along the packing")
    return FigureResult("peaks", fig, data)


@style.styled
def energy(runs: Mapping) -> FigureResult:
    """The ledger's terms stacked over time as fractions of E0, E0 = 1 dashed; the
    stiffness work W_K drawn below zero. Legend in words (LEDGER).

    data: {label: {time (Ts',) [s], <term> (Ts',) [J] for the stacked terms,
    stiffness_work (Ts',) [J], initial_energy [J]}} (drawn divided by initial_energy).
    """
    fig = style.new_figure(0.9 + 2.1 * len(runs), style.COLUMN_WIDTH * 1.6)
    axes = fig.subplots(len(runs), 1, squeeze=False)[:, 0]
    data = {}
    for ax, (label, run) in zip(axes, runs.items()):
        series = energy_series(run)
        ledger = LEDGER + ((PLASTIC,) if series["plastic_loss"].any() else ())
        colors = [f"C{k}" for k in range(len(ledger))]
        shown = style.plotted(len(series["time"]))
        time = series["time"][shown]
        terms = {key: series[key][shown] for _, key in ledger}
        e0 = float(run.initial_energy)
        data[label] = dict(time=time, **terms, stiffness_work=series["stiffness_work"][shown],
                           initial_energy=e0)
        ax.stackplot(time * style.MS, *(terms[key] / e0 for _, key in ledger),
                     labels=[name for name, _ in ledger], colors=colors, linewidth=0)
        ax.fill_between(time * style.MS, -series["stiffness_work"][shown] / e0, 0.0,
                        color="0.6", label=STIFFNESS_WORK, linewidth=0)
        ax.axhline(1.0, color="black", linestyle="--", linewidth=0.7,
                   label=f"E0 = {e0 * style.MJ:.4g} mJ (initial energy)")
        ax.set_xlim(time[0] * style.MS, time[-1] * style.MS)
        ax.set_ylabel("Energy / E0")
        ax.set_title(label, loc="left")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=6)
    axes[-1].set_xlabel("Time [ms]")
    _title(fig, runs, "Energy ledger, as fractions of the initial energy E0")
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


def plot_runs(runs: Mapping, only=PLOTS, *, scale: str = "sensor",
              quantity: str = "force") -> dict[str, FigureResult]:
    """{plot name: FigureResult} for ``{label: run}`` (runs read with their states).

    scale: the traces' ("sensor" or "common", :func:`traces`); quantity: the map's
    ("force" or "speed", :func:`force_map`).
    """
    if scale not in SCALES:
        raise InputError(f"--scale: expected one of {', '.join(SCALES)}, got {scale!r}")
    if quantity not in QUANTITIES:
        raise InputError(f"--quantity: expected one of {', '.join(QUANTITIES)}, "
                         f"got {quantity!r}")
    options = {"traces": dict(scale=scale), "map": dict(quantity=quantity)}
    return {name: DRAW[name](runs, **options.get(name, {})) for name in only}
