"""Parameter sweeps: one run file per point of a Cartesian product (or a zip) of values.

    run_sweep("configs/hex121.toml",
              ["striker.velocity=0.1,0.5,1,5,10", "contact.friction=0.05:0.2:4"],
              output_dir="runs/speeds", workers=4)

is ``granchan sweep``. Each ``--vary`` axis is ``section.key=v1,v2,...``
(TOML values, as ``--set`` takes them; a list value such as ``[1, 4]``
stays whole) or ``section.key=lo:hi:n`` (n values from lo to hi, numpy
linspace; whole numbers when lo, hi and every value are whole). The points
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

Rooms: :mod:`granchan.batch.grid` parses the axes and names the points and
their files, :mod:`granchan.batch.sweep_index` summarizes runs and writes
``index.csv``; this module plans the points and runs them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import h5py

from granchan.batch.executor import Executor, default_workers, make_executor
from granchan.batch.groups import grouped_outcomes
from granchan.batch.grid import (  # noqa: F401  (re-exported: the sweep's public names)
    Axis, describe_point, parse_vary, point_file_name, show_value, sweep_directory, sweep_points)
from granchan.batch.sweep_index import (  # noqa: F401  (re-exported)
    INDEX_NAME, SUMMARY_COLUMNS, summarize, write_index)
from granchan.errors import ConfigError, InputError, Terminated
from granchan.io.atomic import stray_temporaries
from granchan.io.member_file import member_partials, remove_partials
from granchan.io.compare import replacing_problem
from granchan.model.config import Config, load_config, parse_override

__all__ = ["Axis", "parse_vary", "sweep_points", "PointTask", "run_point", "summarize",
           "PointResult", "SweepResult", "SweepInterrupted", "run_sweep"]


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


def run_point(task: PointTask) -> dict:
    """Simulate one point and write its run file; returns status, message and summary.

    Raises ConfigError for an invalid point (the executor reports it).
    """
    from granchan.io.runfile import write_run
    from granchan.simulation import simulate

    config = task.config()
    result = simulate(config)
    write_run(task.output, config, result)
    return {"status": result.status, "message": result.message, **summarize(result)}


def warm_up(integrator: str = "rk4", threads: int = 1, dimension: int = 2) -> None:
    """Load (or compile, once, into the on-disk cache) the kernels a sweep uses.

    A 3-bead channel for two steps with the sweep's integrator, threads and
    dimension: the kernels' compiled signatures depend on array types only,
    so every later point reuses them.
    """
    from granchan.simulation import simulate

    overrides = {"solver.integrator": integrator, "solver.threads": threads,
                 "solver.dt": 1e-7, "solver.duration": 2e-7}
    if dimension == 3:
        overrides["geometry.dimension"] = 3
    simulate(load_config(text='[geometry]\nkind = "hex-channel"\nbeads = 3\n',
                         overrides=overrides))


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
    duration: float = 0.0  # its solver.duration [s] (0: an invalid point), for progress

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
    """Ctrl-C or SIGTERM during a sweep; ``result`` holds what finished (the index is
    written); ``terminated``: it was SIGTERM (:class:`~granchan.errors.Terminated`)."""

    def __init__(self, result: SweepResult, terminated: bool = False):
        super().__init__("sweep terminated" if terminated else "sweep interrupted")
        self.result = result
        self.terminated = terminated


def plan_sweep(config_path: str | Path, vary: Sequence[str], *, zip_: bool = False,
               overrides: Sequence[str] = (), output_dir: str | Path | None = None,
               overwrite: bool = True):
    """Points and tasks of a sweep, validated; nothing is run.

    Returns (base config, directory, keys, points: list of (PointResult, PointTask | None)):
    a point whose config is invalid is already ``failed`` and has no task.
    overwrite=False: InputError if a point's run file holds a run of another config
    (granchan.io.compare; ``granchan sweep`` without ``--overwrite``).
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
    directory = sweep_directory(base.name, output_dir)
    planned, conflicts = [], []
    for index, values in enumerate(points):
        output = directory / point_file_name(base.name, index, values)
        task = PointTask(index, text, base.source, base.name,
                         tuple({**fixed, **values}.items()), str(output))
        point = PointResult(index, dict(values), output)
        try:
            config = task.config({key: "--vary" for key in values})  # blame the option
        except ConfigError as exc:
            point.status, point.exit_code = "failed", exc.exit_code
            point.message = f"point {index} ({describe_point(values)}): {exc}"
            task = None
        else:
            point.duration = config.solver.duration
            if _is_complete(output, config):
                point.status = "resumed"
                task = None
            elif not overwrite and (problem := replacing_problem(output, config)):
                conflicts.append(f"{output}: {problem}")
        planned.append((point, task))
    if conflicts:
        more = f" (and {len(conflicts) - 1} more point files)" if len(conflicts) > 1 else ""
        raise InputError(f"{conflicts[0]}{more}; choose another folder with -o DIR, or "
                         "replace them with --overwrite")
    return base, directory, [axis.key for axis in axes], planned


def run_sweep(config_path: str | Path, vary: Sequence[str], *, zip_: bool = False,
              overrides: Sequence[str] = (), output_dir: str | Path | None = None,
              workers: int | None = None, scheduler=None, executor: Executor | None = None,
              progress: Callable[[PointResult, int, int], None] | None = None,
              overwrite: bool = True,
              notify: Callable[[str], None] | None = None,
              on_plan: Callable[[int, int], None] | None = None,
              partial: Callable[[float, int], None] | None = None,
              simulated: Callable[[float, float], None] | None = None) -> SweepResult:
    """Run a sweep (module docstring); returns every point's result, in point order.

    workers / scheduler choose the executor (granchan.batch.executor.make_executor)
    unless ``executor`` is given. progress(point, done, total) is called as
    each point finishes (resumed and failed points first); on_plan(done, total), once
    the plan is made and before anything runs (a bar's total). overwrite=False refuses
    (InputError, before anything runs) to replace a point's run file that holds a run
    of another config. As batches run, partial(done, total): the points done, running
    ones by the share of their steps taken; simulated(seconds, total): the points' time
    simulated, summed over those that run or resumed. notify(line) gets the one line
    saying which points run one by one (not in an ensemble batch) and why, if any.
    Raises ConfigError (bad --vary / --set / config) before anything runs,
    and SweepInterrupted on Ctrl-C (or SIGTERM, where the caller raises Terminated for it,
    as ``granchan sweep`` does).
    """
    base, directory, keys, planned = plan_sweep(config_path, vary, zip_=zip_,
                                                overrides=overrides, output_dir=output_dir,
                                                overwrite=overwrite)
    directory.mkdir(parents=True, exist_ok=True)
    points = [point for point, _ in planned]
    tasks = [task for _, task in planned if task is not None]
    result = SweepResult(directory, directory / INDEX_NAME, keys, points)
    done = 0
    clock = _SimulatedClock(points, simulated)
    if on_plan is not None:
        on_plan(sum(p.status in ("resumed", "failed") for p in points), len(points))
    clock.running(0.0)
    for point in points:
        if point.status == "resumed":
            _read_summary(point)
            clock.resume(point)
        if point.status in ("resumed", "failed"):
            done += 1
            if progress is not None:
                progress(point, done, len(points))
    solver = base.solver
    warm = functools.partial(warm_up, solver.integrator, solver.threads,
                             base.geometry.dimension)
    own = executor is None
    if own and tasks:
        if scheduler is None:
            warm()  # compiles once into the on-disk cache, which the workers then load
        executor = make_executor(workers, scheduler, warm_up=warm)
    running = None if partial is None else (lambda extra: partial(done + extra, len(points)))
    try:
        if tasks:
            outcomes = grouped_outcomes(
                executor, tasks, workers or default_workers(), notify,
                running, None if simulated is None else clock.running,
                duration=lambda task: points[task.index].duration)
            try:
                for task, outcome in outcomes:
                    point = points[task.index]
                    _record(point, outcome)
                    done += 1
                    if progress is not None:
                        progress(point, done, len(points))
            finally:
                outcomes.close()  # on Ctrl-C: stops the workers
    except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM in granchan sweep (Terminated)
        _remove_partial(points)
        _settle_interrupted(points, tasks)
        write_index(result)
        raise SweepInterrupted(result, isinstance(stop, Terminated)) from None
    finally:
        if own and executor is not None:
            executor.close()
    write_index(result)
    if all(point.ok for point in points):
        _remove_stale(directory, points)
    return result


def _remove_stale(directory: Path, points: Sequence[PointResult]) -> None:
    """A finished sweep leaves no batch to continue: no checkpoint, nor a stale batch's
    row files."""
    from granchan.io.checkpoint import BatchCheckpoints

    for stale in BatchCheckpoints(directory).held():
        stale.unlink(missing_ok=True)
    for point in points:
        remove_partials(point.output)


def _record(point: PointResult, outcome) -> None:
    if outcome.ok:
        value = outcome.value
        point.status, point.message = value["status"], value["message"]
        point.summary = {k: value[k] for k in SUMMARY_COLUMNS}
        point.exit_code = 3 if point.status == "unstable" else 0
    else:
        point.status, point.exit_code = "failed", outcome.exit_code
        point.message = f"point {point.index} ({describe_point(point.values)}): {outcome.error}"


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


class _SimulatedClock:
    """The simulated time of a sweep's points, for run_sweep's ``simulated`` callback:
    the resumed points' durations plus what the batches have simulated (``running``)."""

    def __init__(self, points: Sequence[PointResult], report):
        self.report, self.resumed = report, 0.0
        self.total = sum(p.duration for p in points if p.status != "failed")

    def resume(self, point: PointResult) -> None:
        self.resumed += point.duration
        self.running(0.0)

    def running(self, seconds: float) -> None:
        if self.report is not None:
            self.report(min(self.resumed + seconds, self.total), self.total)


def _remove_partial(points: Sequence[PointResult]) -> None:
    """Temporary files a stopped worker may have left (granchan.io.atomic), except a
    batch's row files, which its checkpoint continues (batch.groups.run_group)."""
    for point in points:
        kept = member_partials(point.output)
        for stray in stray_temporaries(point.output):
            if stray not in kept:
                stray.unlink(missing_ok=True)
