"""Choosing sensors by position: ``--sensors 1-10`` for ``granchan fit`` and ``waves``.

Sensor POSITIONS are 1-based, as in the paper and the measured-data files:
position k is the k-th entry of the config's sensor list.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from granchan.errors import ConfigError

MAX_POSITION = 100_000  # far beyond any sensor list; keeps "1-99999999999" from allocating


def parse_sensors(text: str, option: str = "--sensors") -> tuple[int, ...]:
    """``"1-10"``, ``"1,3,5"``, ``"1-4,8-10"`` -> sorted unique positions (1-based)."""
    positions: set[int] = set()
    items = [item.strip() for item in str(text).split(",")]
    if not any(items):
        raise ConfigError(f"{option}: expected sensor positions such as 1-10 or 1,3,5, "
                          f"got {text!r}")
    for item in items:
        first, dash, last = item.partition("-")
        try:
            lo = int(first)
            hi = int(last) if dash else lo
        except ValueError:
            raise ConfigError(f"{option} {text}: {item!r}: expected a position (3) or a range "
                              "(1-10) of whole numbers") from None
        if not 1 <= lo <= hi <= MAX_POSITION:
            raise ConfigError(f"{option} {text}: {item!r}: expected positions from 1 to "
                              f"{MAX_POSITION}, the first of a range not above the last")
        positions.update(range(lo, hi + 1))
    return tuple(sorted(positions))


def select_sensors(table, positions, option: str = "--sensors"):
    """The :class:`granchan.analysis.waves.WaveTable` of the given positions only.

    An interval joins two selected sensors; one between sensors that are not
    neighbours in the run (a gap in the selection) has no speed (NaN), since
    the beads between them were not measured as one interval.
    """
    chosen = np.asarray(positions, dtype=int)
    count = len(table.bead)
    if len(chosen) == 0 or chosen.max() > count:
        raise ConfigError(f"{option}: {table.source} has sensor positions 1..{count}; got "
                          + ",".join(map(str, chosen)))
    rows = chosen - 1
    neighbours = np.diff(rows) == 1
    first = rows[:-1]
    speed = np.where(neighbours, table.speed[np.minimum(first, count - 2)], np.nan)
    force = np.where(neighbours, table.interval_force[np.minimum(first, count - 2)], np.nan)
    return dataclasses.replace(table, bead=table.bead[rows], position=table.position[rows],
                               peak_force=table.peak_force[rows],
                               peak_time=table.peak_time[rows], speed=speed,
                               interval_force=force, resolved=table.resolved[rows])
