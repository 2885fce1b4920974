"""A sweep's ``index.csv``: one row per point, with the summary of its run.

The summary (:data:`SUMMARY_COLUMNS`, :func:`summarize`): peak force at the
first and last sensor [N], the energy ledger's terms at the last sample as
shares of E0, the closure error and the step count.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from granchan.batch.grid import show_value
from granchan.io.atomic import write_text
from granchan.kernels.dem import ENERGY_TERMS

INDEX_NAME = "index.csv"
SUMMARY_COLUMNS = ("peak_force_first", "peak_force_last", "first_sensor", "last_sensor") \
    + tuple(f"share_{term}" for term in ENERGY_TERMS) + ("closure_error", "steps")


def summarize(run) -> dict:
    """Summary numbers of a :class:`~granchan.io.runfile.Run` (SUMMARY_COLUMNS)."""
    force = np.asarray(run.sensor_force)
    sensors = np.asarray(run.packing.sensors)
    summary: dict[str, Any] = {k: None for k in SUMMARY_COLUMNS}
    if force.size and len(sensors):
        summary.update(peak_force_first=float(force[:, 0].max()),
                       peak_force_last=float(force[:, -1].max()),
                       first_sensor=int(sensors[0]), last_sensor=int(sensors[-1]))
    e0 = float(run.initial_energy)
    if e0 > 0 and len(run.energy[ENERGY_TERMS[0]]):
        for term in ENERGY_TERMS:
            summary[f"share_{term}"] = float(run.energy[term][-1] / e0)
        summary["closure_error"] = run.closure_error
    summary["steps"] = int(run.steps)
    return summary


def write_index(result) -> Path:
    """Write ``index.csv`` atomically: one row per point of a
    :class:`~granchan.batch.sweep.SweepResult` (``index_path``, ``keys``, ``points``)."""
    columns = ["point", *result.keys, "status", "output", "message", *SUMMARY_COLUMNS]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for point in result.points:
        summary = point.summary or {}
        writer.writerow([point.index, *(show_value(point.values[k]) for k in result.keys),
                         point.status, point.output.name, point.message,
                         *(_csv_number(summary.get(k)) for k in SUMMARY_COLUMNS)])
    return write_text(result.index_path, buffer.getvalue())


def _csv_number(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return repr(value) if isinstance(value, float) else str(value)
