"""Read what analysis needs from a run file (``Run``) or a fresh ``RunResult`` alike.

A :class:`granchan.io.runfile.Run` carries ``sensor_particle`` and
``initial_position``; a :class:`granchan.simulate.RunResult` carries its
:class:`granchan.model.geometry.Packing`. Both have ``sensor_time``,
``sensor_force``, ``energy``, ``initial_energy`` and the saved states.
"""

from __future__ import annotations

import numpy as np

from granchan.errors import InputError


def describe(run) -> str:
    """A name for messages: the run file's path, or "run" for an in-memory result."""
    path = getattr(run, "path", None)
    return str(path) if path is not None else "run"


def initial_positions(run) -> np.ndarray:
    """(N, 2) [m] every particle's position at t = 0."""
    packing = getattr(run, "packing", None)
    if packing is not None:
        return np.asarray(packing.position, dtype=float)
    return np.asarray(run.initial_position, dtype=float)


def sensor_data(run):
    """(time (Ts,) [s], force (Ts, S) [N], sensor particle indices (S,), positions (S, 2) [m])."""
    packing = getattr(run, "packing", None)
    sensors = packing.sensors if packing is not None else run.sensor_particle
    sensors = np.asarray(sensors, dtype=np.int64).reshape(-1)
    time = np.asarray(run.sensor_time, dtype=float)
    force = np.asarray(run.sensor_force, dtype=float).reshape(len(time), len(sensors))
    return time, force, sensors, initial_positions(run)[sensors]


def elastic_constants(run) -> tuple[np.ndarray, np.ndarray]:
    """(youngs_modulus (N,) [Pa], poisson_ratio (N,)) of every particle."""
    packing = getattr(run, "packing", None)
    if packing is not None:
        return (np.asarray(packing.youngs_modulus, dtype=float),
                np.asarray(packing.poisson_ratio, dtype=float))
    # A run file records the resolved config; every particle is of its material.
    from granchan.model.config import load_config
    from granchan.errors import ConfigError

    try:
        material = load_config(text=run.config_text, name=describe(run)).material
    except ConfigError as exc:
        raise InputError(f"{describe(run)}: its recorded config does not load: {exc}") from None
    n = len(run.radius)
    return np.full(n, material.youngs_modulus), np.full(n, material.poisson_ratio)


def radii(run) -> np.ndarray:
    packing = getattr(run, "packing", None)
    return np.asarray(packing.radius if packing is not None else run.radius, dtype=float)


def states(run) -> tuple[np.ndarray, np.ndarray]:
    """(time (T,) [s], position (T, N, 2) [m]); InputError if the states were not read."""
    position = np.asarray(run.position, dtype=float)
    if position.ndim != 3 or position.shape[0] == 0 or position.shape[1] == 0:
        raise InputError(f"{describe(run)}: no saved states (/state/position); read the run "
                         "with states=True")
    return np.asarray(run.time, dtype=float), position
