"""Parameter sweeps: one run file per point of a Cartesian product (or a zip) of values.

    run_sweep("configs/hex121.toml",
              ["striker.velocity=0.1,0.5,1,5,10", "contact.friction=0.05:0.2:4"],
              output_dir="runs/speeds", workers=4)

is ``granchan sweep``. Each ``--vary`` axis is ``section.key=v1,v2,...``
(TOML values, as ``--set`` takes them; a list value such as ``[1, 4]``
stays whole) or ``section.key=lo:hi:n`` (n values from lo to hi, numpy
linspace, rounded to the digits of lo and hi and three significant digits
of the step; whole numbers when lo, hi and every value are whole). The points
are the Cartesian product of the axes, the first axis varying slowest, or,
with ``zip_=True``, the axes paired element by element (equal lengths).
``overrides`` (``--set``) apply to every point; a key may not be both set
and varied.

Outputs, in ``output_dir`` (default ``runs/<config name>-sweep``):

- one run file per point, ``<name>_<point:04d>_<key=value>...h5`` (the
  point number and its values, so names are deterministic and unique),
  written atomically by :func:`granchan.io.runfile.write_run`;
- ``index.csv``: one row per point: its number, values, status, run file,
  message, and its summary: peak force at the first and last sensor [N],
  the energy ledger's terms at the last sample as shares of E0, the closure
  error and the step count.

Statuses: ``complete`` (simulated now), ``resumed`` (its run file was
already there, complete, with the same resolved config: not simulated
again), ``unstable`` (simulated; the run stopped, its file says why),
``failed`` (an invalid value, or an error in the task: the message says
which; no file), ``interrupted`` (not run: Ctrl-C).

Points go to a :mod:`granchan.batch.executor` executor: local processes
(``workers``, default all cores) or a Dask cluster (``scheduler``). Each
point is simulated from the config file's text and its overrides, exactly
as ``granchan run CONFIG --set ...`` would, so its run file holds the same
datasets bit for bit. A failed point does not stop the others. Ctrl-C
stops the workers, leaves no half-written file, writes the index of what
finished and raises :class:`SweepInterrupted`; the same command resumes.
"""

from __future__ import annotations

import csv
import functools
import io
import itertools
import math
import os
import re
from dataclasses import dataclass, field
from decimal import Decimal
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import h5py
import numpy as np

from granchan.model.config import SCHEMA, Config, load_config, parse_override
from granchan.errors import ConfigError, InputError
from granchan.batch.executor import Executor, make_executor
from granchan.kernels.dem import ENERGY_TERMS
from granchan.io.atomic import stray_temporaries, write_text

INDEX_NAME = "index.csv"
SUMMARY_COLUMNS = ("peak_force_first", "peak_force_last", "first_sensor", "last_sensor") \
    + tuple(f"share_{term}" for term in ENERGY_TERMS) + ("closure_error", "steps")

__all__ = ["Axis", "parse_vary", "sweep_points", "PointTask", "run_point", "summarize",
           "PointResult", "SweepResult", "SweepInterrupted", "run_sweep"]


# --------------------------------------------------------------------------
# Axes and points
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    """One ``--vary``: a dotted config key and its values."""

    key: str
    values: tuple


_LINSPACE = re.compile(r"^\s*([^:\[\]]+):([^:\[\]]+):([^:\[\]]+)\s*$")


def _number(text: str, where: str) -> float | int:
    value = parse_override(f"v.v={text}")[1]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {text.strip()!r}")
    return value


def parse_vary(text: str) -> Axis:
    """``"striker.velocity=0.1,0.5"`` or ``"contact.friction=0.05:0.2:4"`` -> Axis."""
    where = f"--vary {text}"
    if "=" not in text:
        raise ConfigError(f"{where}: expected section.key=v1,v2,... or section.key=lo:hi:n")
    key, _, spec = text.partition("=")
    key = key.strip()
    section, _, name = key.partition(".")
    if section not in SCHEMA:
        raise ConfigError(f"--vary {key}: unknown section [{section}]; expected one of "
                          + ", ".join(SCHEMA))
    if name not in SCHEMA[section]:
        raise ConfigError(f"--vary {key}: unknown key {name!r} in [{section}]; expected one of "
                          + ", ".join(SCHEMA[section]))
    match = _LINSPACE.match(spec)
    if match:
        low, high = (_number(match.group(k), where) for k in (1, 2))
        count = _number(match.group(3), where)
        if not isinstance(count, int) or count < 1:
            raise ConfigError(f"{where}: lo:hi:n needs a whole number n >= 1, got {count}")
        values = _round_to_grid(np.linspace(low, high, count).tolist(), low, high)
        if isinstance(low, int) and isinstance(high, int) and \
                all(float(v).is_integer() for v in values):
            values = [int(round(v)) for v in values]
        return Axis(key, tuple(values))
    values = _split_values(spec, where)
    if not values:
        raise ConfigError(f"{where}: no values")
    return Axis(key, tuple(values))


def _round_to_grid(values: list, low, high) -> list:
    """lo:hi:n values rounded to the digits the grid has: those of lo and hi, and three
    significant digits of the step (0.5:2:8 -> 0.5, 0.714, 0.929, ...), so that the values
    simulated and the names of their run files agree and read cleanly."""
    if len(values) < 2 or low == high:
        return values
    step = abs(high - low) / (len(values) - 1)
    given = max(-Decimal(repr(float(v))).normalize().as_tuple().exponent for v in (low, high))
    decimals = max(given, 2 - math.floor(math.log10(step)))
    return [round(v, decimals) for v in values]


def _split_values(spec: str, where: str) -> list:
    """Comma-separated TOML values; brackets and quotes keep their commas."""
    items, depth, quote, start = [], 0, None, 0
    for position, char in enumerate(spec):
        if quote:
            quote = None if char == quote else quote
        elif char in "\"'":
            quote = char
        elif char == "[":
            depth += 1
        elif char == "]":
            depth -= 1
        elif char == "," and depth == 0:
            items.append(spec[start:position])
            start = position + 1
    items.append(spec[start:])
    values = []
    for item in items:
        if not item.strip():
            raise ConfigError(f"{where}: an empty value between commas")
        values.append(parse_override(f"v.v={item}")[1])
    return values


def sweep_points(axes: Sequence[Axis], zip_: bool = False) -> list[dict[str, Any]]:
    """The points: dicts {key: value}, Cartesian product (first axis slowest) or zip."""
    keys = [axis.key for axis in axes]
    if len(set(keys)) != len(keys):
        repeated = sorted({k for k in keys if keys.count(k) > 1})
        raise ConfigError(f"--vary {repeated[0]}: the same key is varied twice")
    if zip_:
        lengths = {axis.key: len(axis.values) for axis in axes}
        if len(set(lengths.values())) > 1:
            shown = ", ".join(f"{k} has {n}" for k, n in lengths.items())
            raise ConfigError(f"--zip: every --vary needs the same number of values; {shown}")
        rows = zip(*(axis.values for axis in axes))
    else:
        rows = itertools.product(*(axis.values for axis in axes))
    return [dict(zip(keys, row)) for row in rows]


def show_value(value) -> str:
    """A point value as the index and file names show it (floats to 10 digits)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def point_file_name(name: str, index: int, values: Mapping[str, Any]) -> str:
    """``<name>_<index:04d>_<key=value>_....h5``, safe characters only, at most ~160."""
    parts = [f"{key.rpartition('.')[2]}={show_value(v)}" for key, v in values.items()]
    slug = re.sub(r"[^A-Za-z0-9._=+-]", "-", "_".join(parts))[:120].strip("-_.")
    stem = re.sub(r"[^A-Za-z0-9._-]", "-", name)[:40] or "run"
    return f"{stem}_{index:04d}" + (f"_{slug}" if slug else "") + ".h5"


# --------------------------------------------------------------------------
# One point
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class PointTask:
    """Everything a worker needs to simulate a point (picklable, no open files).

    config_text: the config file's text; source, name: its path and stem
    (as ``load_config(path)`` sets them); overrides: (key, value) pairs,
    --set first, then the point's values; output: the run file's path.
    """

    index: int
    config_text: str
    source: str
    name: str
    overrides: tuple
    output: str

    def config(self, override_labels=None) -> Config:
        return load_config(self.source, dict(self.overrides), text=self.config_text,
                           name=self.name, override_labels=override_labels)


def summarize(run) -> dict:
    """Summary numbers of a RunResult or a read-back Run (SUMMARY_COLUMNS)."""
    force = np.asarray(run.sensor_force)
    sensors = np.asarray(run.packing.sensors if hasattr(run, "packing") else run.sensor_particle)
    summary: dict[str, Any] = {k: None for k in SUMMARY_COLUMNS}
    if force.size and len(sensors):
        summary.update(peak_force_first=float(force[:, 0].max()),
                       peak_force_last=float(force[:, -1].max()),
                       first_sensor=int(sensors[0]), last_sensor=int(sensors[-1]))
    e0 = float(run.initial_energy)
    if e0 > 0 and len(run.energy[ENERGY_TERMS[0]]):
        for term in ENERGY_TERMS:
            summary[f"share_{term}"] = float(run.energy[term][-1] / e0)
        total = sum(np.asarray(run.energy[t]) * (-1.0 if t == "stiffness_work" else 1.0)
                    for t in ENERGY_TERMS)
        summary["closure_error"] = float(np.max(np.abs(total - e0)) / e0)
    steps = getattr(run, "steps", None)
    summary["steps"] = int(steps if steps is not None else run.attrs.get("steps", 0))
    return summary


def run_point(task: PointTask) -> dict:
    """Simulate one point and write its run file; returns status, message and summary.

    Raises ConfigError for an invalid point (the executor reports it).
    """
    from granchan.io.runfile import write_run
    from granchan.simulate import simulate

    config = task.config()
    result = simulate(config)
    write_run(task.output, config, result)
    return {"status": result.status, "message": result.message, **summarize(result)}


def warm_up(integrator: str = "rk4", threads: int = 1) -> None:
    """Load (or compile, once, into the on-disk cache) the kernels a sweep uses.

    A 3-bead channel for two steps with the sweep's integrator and threads:
    the kernels' compiled signatures depend on array types only, so every
    later point reuses them.
    """
    from granchan.simulate import simulate

    simulate(load_config(text='[geometry]\nkind = "hex-channel"\nbeads = 3\n',
                         overrides={"solver.integrator": integrator, "solver.threads": threads,
                                    "solver.dt": 1e-7, "solver.duration": 2e-7}))


def _is_complete(path: Path, config: Config) -> bool:
    """A run file of this exact config, completely written and not unstable."""
    try:
        with h5py.File(path, "r") as f:
            status = f.attrs.get("status")
            text = f.attrs.get("config")
    except OSError:
        return False
    as_text = lambda v: v.decode() if isinstance(v, bytes) else v  # noqa: E731
    return as_text(status) == "complete" and as_text(text) == config.toml


# --------------------------------------------------------------------------
# The sweep
# --------------------------------------------------------------------------
@dataclass
class PointResult:
    """One point of a sweep: its values, where its run file is and what happened."""

    index: int
    values: dict
    output: Path
    status: str = "interrupted"
    message: str = ""
    summary: dict = field(default_factory=dict)
    exit_code: int = 0

    @property
    def ok(self) -> bool:
        return self.status in ("complete", "resumed")


@dataclass
class SweepResult:
    """All points (in point order), the folder and the index file."""

    directory: Path
    index_path: Path
    keys: list
    points: list

    def count(self, status: str) -> int:
        return sum(point.status == status for point in self.points)

    @property
    def exit_code(self) -> int:
        """0 if every point is complete or resumed, else the largest exit code (2 bad
        input, 3 unstable, 1 an error in a task)."""
        return max((p.exit_code for p in self.points if not p.ok), default=0)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; ``result`` holds what finished (the index is written)."""

    def __init__(self, result: SweepResult):
        super().__init__("sweep interrupted")
        self.result = result


def plan_sweep(config_path: str | Path, vary: Sequence[str], *, zip_: bool = False,
               overrides: Sequence[str] = (), output_dir: str | Path | None = None):
    """Points and tasks of a sweep, validated; nothing is run.

    Returns (base config, directory, keys, points: list of (PointResult, PointTask | None)):
    a point whose config is invalid is already ``failed`` and has no task.
    """
    if not vary:
        raise ConfigError("--vary: give at least one section.key=values to sweep")
    base = load_config(config_path, overrides)
    text = Path(config_path).read_text(encoding="utf-8")
    axes = [parse_vary(item) for item in vary]
    points = sweep_points(axes, zip_)
    fixed = dict(parse_override(item) for item in overrides)
    for axis in axes:
        if axis.key in fixed:
            raise ConfigError(f"--vary {axis.key}: also given with --set; vary it or set it")
    directory = Path(output_dir) if output_dir is not None else Path("runs") / f"{base.name}-sweep"
    planned = []
    for index, values in enumerate(points):
        output = directory / point_file_name(base.name, index, values)
        task = PointTask(index, text, base.source, base.name,
                         tuple({**fixed, **values}.items()), str(output))
        point = PointResult(index, dict(values), output)
        try:
            config = task.config({key: "--vary" for key in values})  # blame the option
        except ConfigError as exc:
            point.status, point.exit_code = "failed", exc.exit_code
            point.message = f"point {index} ({_describe(values)}): {exc}"
            task = None
        else:
            if _is_complete(output, config):
                point.status = "resumed"
                task = None
        planned.append((point, task))
    return base, directory, [axis.key for axis in axes], planned


def _describe(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={show_value(v)}" for k, v in values.items())


def run_sweep(config_path: str | Path, vary: Sequence[str], *, zip_: bool = False,
              overrides: Sequence[str] = (), output_dir: str | Path | None = None,
              workers: int | None = None, scheduler=None, executor: Executor | None = None,
              progress: Callable[[PointResult, int, int], None] | None = None) -> SweepResult:
    """Run a sweep (module docstring); returns every point's result, in point order.

    workers / scheduler choose the executor (granchan.batch.executor.make_executor)
    unless ``executor`` is given. progress(point, done, total) is called as
    each point finishes (resumed and failed points first).
    Raises ConfigError (bad --vary / --set / config) before anything runs,
    and SweepInterrupted on Ctrl-C.
    """
    base, directory, keys, planned = plan_sweep(config_path, vary, zip_=zip_,
                                                overrides=overrides, output_dir=output_dir)
    directory.mkdir(parents=True, exist_ok=True)
    points = [point for point, _ in planned]
    tasks = [task for _, task in planned if task is not None]
    result = SweepResult(directory, directory / INDEX_NAME, keys, points)
    done = 0
    for point in points:
        if point.status == "resumed":
            _read_summary(point)
        if point.status in ("resumed", "failed"):
            done += 1
            if progress is not None:
                progress(point, done, len(points))
    solver = base.solver
    warm = functools.partial(warm_up, solver.integrator, solver.threads)
    own = executor is None
    if own and tasks:
        if scheduler is None:
            warm()  # compiles once into the on-disk cache, which the workers then load
        executor = make_executor(workers, scheduler, warm_up=warm)
    try:
        if tasks:
            outcomes = executor.map(run_point, tasks)
            try:
                for outcome in outcomes:
                    point = points[tasks[outcome.index].index]
                    _record(point, outcome)
                    done += 1
                    if progress is not None:
                        progress(point, done, len(points))
            finally:
                outcomes.close()  # on Ctrl-C: stops the workers
    except KeyboardInterrupt:
        _remove_partial(points)
        _settle_interrupted(points, tasks)
        write_index(result)
        raise SweepInterrupted(result) from None
    finally:
        if own and executor is not None:
            executor.close()
    write_index(result)
    return result


def _record(point: PointResult, outcome) -> None:
    if outcome.ok:
        value = outcome.value
        point.status, point.message = value["status"], value["message"]
        point.summary = {k: value[k] for k in SUMMARY_COLUMNS}
        point.exit_code = 3 if point.status == "unstable" else 0
    else:
        point.status, point.exit_code = "failed", outcome.exit_code
        point.message = f"point {point.index} ({_describe(point.values)}): {outcome.error}"


def _read_summary(point: PointResult) -> None:
    from granchan.io.runfile import read_run

    try:
        point.summary = summarize(read_run(point.output, states=False))
    except InputError as exc:  # complete attrs but unreadable data: run it again next time
        point.status, point.message, point.exit_code = "failed", str(exc), 2


def _settle_interrupted(points: Sequence[PointResult], tasks: Sequence[PointTask]) -> None:
    """A point a worker finished while the sweep was being stopped is complete, not lost."""
    for task in tasks:
        point = points[task.index]
        if point.status == "interrupted" and _is_complete(point.output, task.config()):
            point.status = "complete"
            _read_summary(point)


def _remove_partial(points: Sequence[PointResult]) -> None:
    """Temporary files a stopped worker may have left (granchan.io.atomic)."""
    for point in points:
        for stray in stray_temporaries(point.output):
            stray.unlink(missing_ok=True)


def write_index(result: SweepResult) -> Path:
    """Write ``index.csv`` atomically: one row per point (module docstring)."""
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
