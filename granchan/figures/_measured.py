"""Measured data (``--measured CSV``) reduced to what the paper's figures overlay.

The CSV formats and their validation are :mod:`granchan.io.measured`'s
(issue 4: ``sensor,trial,time_s,force_N`` waveforms, or
``sensor,trial,peak_force_N[,peak_time_s]`` peaks). ``sensor`` is the sensor
position number (1-based), as on the figures' axes. Here the records are
averaged over trials the way the paper's Figs 3, 6 and 7 show them: the
mean and the sample standard deviation at each sensor position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granchan.errors import InputError
from granchan.io.measured import Measured


@dataclass
class SensorStats:
    """Trial statistics per sensor position. K positions.

    position: (K,) 1-based; mean, std: (K,) in the quantity's unit; count: (K,) trials.
    """

    position: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    count: np.ndarray


def _stats(position, groups) -> SensorStats:
    mean = np.array([np.mean(g) for g in groups])
    std = np.array([np.std(g, ddof=1) if len(g) > 1 else 0.0 for g in groups])
    count = np.array([len(g) for g in groups])
    return SensorStats(np.asarray(position, dtype=float), mean, std, count)


def peak_stats(data: Measured, max_position: int | None = None) -> SensorStats:
    """Mean and spread of the measured peak force [N] at each sensor position."""
    positions = [int(p) for p in data.sensors if max_position is None or p <= max_position]
    groups = [data.peak_force[data.sensor == p] for p in positions]
    return _stats(positions, groups)


def speed_stats(data: Measured, sensor_xy: np.ndarray,
                max_position: int | None = None) -> SensorStats:
    """Mean and spread of the measured wave speed [m/s] between consecutive positions.

    sensor_xy: (S, 2) [m] the sensor beads' initial positions from the
    simulation (the distance between positions k and k+1). A trial counts
    for an interval when it has a peak time at both ends and the later
    peak is later. ``position`` is the interval's midpoint k + 0.5.
    """
    if not data.has_peak_times:
        raise InputError(f"{data.source}: wave speeds need peak times; this file has none "
                         "(add a peak_time_s column)")
    count = len(sensor_xy) if max_position is None else min(len(sensor_xy), max_position)
    data.check_sensors(len(sensor_xy))
    midpoints, groups = [], []
    for k in range(1, count):
        distance = float(np.linalg.norm(sensor_xy[k] - sensor_xy[k - 1]))
        speeds = []
        for trial in data.trials:
            here = (data.trial == trial)
            first = np.flatnonzero(here & (data.sensor == k))
            second = np.flatnonzero(here & (data.sensor == k + 1))
            if len(first) and len(second):
                delay = data.peak_time[second[0]] - data.peak_time[first[0]]
                if delay > 0.0:
                    speeds.append(distance / delay)
        if speeds:
            midpoints.append(k + 0.5)
            groups.append(np.array(speeds))
    return _stats(midpoints, groups)


def first_trial_traces(data: Measured, max_position: int | None = None
                       ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{sensor position: (time [s], force [N])} of the lowest-numbered trial."""
    if not data.traces:
        return {}
    trial = int(data.trials[0])
    traces = {}
    for k, (time, force) in enumerate(data.traces):
        position = int(data.sensor[k])
        if data.trial[k] == trial and (max_position is None or position <= max_position):
            traces[position] = (np.asarray(time), np.asarray(force))
    return traces
