"""What analysis reads from a :class:`~granchan.io.runfile.Run`, with one-line errors.

A run in memory (``simulate``) and a run read back (``read_run``) are the
same class, so these are plain accessors; they exist to name the run in
messages and to refuse, in one line, a run that lacks what is asked for.
"""

from __future__ import annotations

import numpy as np

from granchan.errors import InputError


def describe(run) -> str:
    """A name for messages: the run file's path, or "run" for an in-memory result."""
    return str(run.path) if run.path is not None else "run"


def sensor_data(run):
    """(time (Ts,) [s], force (Ts, S) [N], sensor particle indices (S,), positions (S, 2) [m])."""
    sensors = np.asarray(run.packing.sensors, dtype=np.int64).reshape(-1)
    time = np.asarray(run.sensor_time, dtype=float)
    force = np.asarray(run.sensor_force, dtype=float).reshape(len(time), len(sensors))
    return time, force, sensors, np.asarray(run.packing.position, dtype=float)[sensors]


def elastic_constants(run) -> tuple[np.ndarray, np.ndarray]:
    """(youngs_modulus (N,) [Pa], poisson_ratio (N,)) of every particle, as the run used them."""
    return (np.asarray(run.packing.youngs_modulus, dtype=float),
            np.asarray(run.packing.poisson_ratio, dtype=float))


def states(run) -> tuple[np.ndarray, np.ndarray]:
    """(time (T,) [s], position (T, N, 2) [m]); InputError if the states were not read."""
    position = np.asarray(run.position, dtype=float)
    if position.ndim != 3 or position.shape[0] == 0 or position.shape[1] == 0:
        raise InputError(f"{describe(run)}: no saved states (/state/position); read the run "
                         "with states=True")
    return np.asarray(run.time, dtype=float), position
