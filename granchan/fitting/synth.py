"""Synthetic measurements: a simulation written in the measured-data format.

How the fit is tested, and how a new user tries ``granchan fit`` without a
lab. One simulation of the config, then for each trial and sensor:

- a gain error: the trace is multiplied by (1 + noise z), z ~ N(0, 1), one
  draw per recorded trace (a sensor's coupling and the striker's speed
  scatter between repeats), so each peak force scatters by ``noise``
  (relative) and its trial mean is unbiased; no white noise is added per
  sample;
- a trigger jitter: each trial's time origin is off by tau ~ N(0, jitter),
  the same for all sensors of the trial (one impact): a sample written at
  time t holds the force of the simulation at t + tau (zero before the
  impact).

Waveforms are sampled every ``every`` seconds (default 1 us, a 1 MHz
recorder) from 0 to the end of the run; ``peaks=True`` writes one row per
trace, ``sensor,trial,peak_force_N,peak_time_s``. A sensor whose peak some
trial's record would miss (the wave has not arrived, or its force still
rises at the end of the run less that trial's jitter) is left out, and the
file says so. Random numbers
come from ``numpy.random.default_rng(seed)`` in a fixed order, so a seed
gives the same file.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from granchan._version import __version__
from granchan.analysis import find_peaks
from granchan.model.config import Config
from granchan.errors import ConfigError, SimulationError
from granchan.simulate import simulate

DEFAULT_JITTER = 2e-6  # [s]
DEFAULT_EVERY = 1e-6   # [s]
MAX_NOISE = 0.2        # a gain 1 + noise z <= 0 then needs |z| >= 5 (p ~ 6e-7)
KEY_SETTINGS = ("geometry.kind", "geometry.beads", "geometry.end", "striker.velocity",
                "contact.tangential", "contact.friction", "contact.axial_damping",
                "contact.rotational_damping", "solver.dt", "solver.duration")


def synthesize(config: Config, *, trials: int = 5, noise: float = 0.03,
               jitter: float = DEFAULT_JITTER, seed: int | None = None,
               every: float = DEFAULT_EVERY, peaks: bool = False,
               calibration: float | None = None, overrides=(), result=None) -> str:
    """CSV text of a synthetic measurement of ``config`` (module docstring).

    calibration: [N/V] write ``voltage_V`` (force / calibration) instead of force.
    overrides: the ``--set`` items applied to the config, recorded in the header.
    result: a Run of ``config`` to reuse instead of simulating.
    seed None draws one from the OS and records it, so the file can be remade.
    """
    if trials < 1:
        raise ConfigError(f"--trials: expected at least 1, got {trials}")
    if not 0 <= noise <= MAX_NOISE:
        raise ConfigError(f"--noise: expected a relative scatter from 0 to {MAX_NOISE:g} (the "
                          f"gain 1 + noise z must stay positive), got {noise:g}")
    if not jitter >= 0:
        raise ConfigError(f"--jitter: expected a time >= 0, got {jitter:g}")
    if seed is not None and seed < 0:
        raise ConfigError(f"--seed: expected a whole number >= 0, got {seed}")
    if not every > 0:
        raise ConfigError(f"--every: expected a positive sample interval, got {every:g}")
    if calibration is not None and not calibration > 0:
        raise ConfigError(f"--calibration: expected a positive N/V, got {calibration:g}")
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % 2**63)
    if result is None:
        result = simulate(config)
    if not result.complete:
        raise SimulationError(f"{config.source}: run stopped: {result.message}")
    time, force = result.sensor_time, result.sensor_force
    peak_force, peak_time = find_peaks(time, force)
    peak_force, peak_time = np.atleast_1d(peak_force), np.atleast_1d(peak_time)
    rng = np.random.default_rng(seed)
    shifts = rng.normal(0.0, jitter, trials) if jitter > 0 else np.zeros(trials)
    gains = 1.0 + noise * rng.standard_normal((trials, force.shape[1]))
    # Every trial's record (simulation times t + tau <= the end) must hold the peak.
    record_end = time[-1] + min(float(shifts.min()), 0.0) - 2.0 * every
    arrived = peak_force > 1e-9 * np.max(peak_force)  # else the wave never got there
    resolved = np.flatnonzero((peak_time < record_end) & arrived)
    omitted = [s + 1 for s in range(force.shape[1]) if s not in set(resolved.tolist())]
    if len(resolved) == 0:
        raise ConfigError(f"{config.source}: solver.duration: no sensor's force peaks before the "
                          "end of the run; expected a longer duration")
    unit = "V" if calibration is not None else "N"
    scale = 1.0 / calibration if calibration is not None else 1.0
    lines = _header(config, trials, noise, jitter, seed, every, peaks, overrides, omitted,
                    calibration)
    if peaks:
        lines.append(f"sensor,trial,peak_{'voltage' if unit == 'V' else 'force'}_{unit},"
                     "peak_time_s")
        for trial in range(trials):
            for s in resolved:
                lines.append(f"{s + 1},{trial + 1},{gains[trial, s] * peak_force[s] * scale:.9g},"
                             f"{peak_time[s] - shifts[trial]:.9g}")
    else:
        lines.append(f"sensor,trial,time_s,{'voltage' if unit == 'V' else 'force'}_{unit}")
        grid = np.arange(int(np.floor(time[-1] / every + 1e-9)) + 1) * every
        for trial in range(trials):
            at = grid + shifts[trial]
            keep = at <= time[-1]
            for s in resolved:
                values = gains[trial, s] * scale * np.interp(at[keep], time, force[:, s],
                                                             left=0.0)
                lines.extend(f"{s + 1},{trial + 1},{t:.9g},{v:.9g}"
                             for t, v in zip(grid[keep], values))
    return "\n".join(lines) + "\n"


def _header(config, trials, noise, jitter, seed, every, peaks, overrides, omitted,
            calibration) -> list[str]:
    settings = []
    for key in KEY_SETTINGS:
        section, _, name = key.partition(".")
        value = config.resolved[section][name]
        if value is not None:
            settings.append(f"{key}={_show(value)}")
    sensors = config.resolved["sensors"]["beads"]
    lines = [f"# SYNTHETIC data (not a measurement), written by granchan {__version__} synth",
             f"# config: {config.source}" + (f" with --set {' '.join(overrides)}"
                                             if overrides else ""),
             f"# settings: {', '.join(settings)}, sensors.beads={_show(sensors)}",
             f"# seed {seed}: {trials} trials, gain noise {noise:g} (relative, one per trace), "
             f"trigger jitter {jitter:g} s (one per trial)"
             + ("" if peaks else f", sampled every {every:g} s")]
    if calibration is not None:
        lines.append(f"# voltages: force / {calibration:g} N/V")
    if omitted:
        lines.append(f"# left out sensor(s) {', '.join(map(str, omitted))}: no peak inside "
                     "the run (the wave has not arrived, or still rises at the end of some "
                     "trial's record)")
    return lines


def _show(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ",".join(map(str, value)) + "]"
    return str(value)



