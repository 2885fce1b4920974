"""A results cache: one run file per distinct experiment, simulated on demand.

Figures and the reproduction report need many runs, most of them shared
(Figs 5-7 and 9-11 use the same four variants). A run is looked up by a key,

    key = sha256(granchan version, digest of the simulation code, Config.toml)

where ``Config.toml`` is the fully resolved config text (every default filled
in), so two configs that describe the same experiment share one run, a
changed config is re-run and an unchanged one is not. The code digest covers
the modules a run's numbers depend on (:func:`simulation_code`): editing the
solver invalidates every cached run even when the version string stays the
same, as it does in an editable install.

Files live in one folder (default ``.cache/runs``) as ``<name>-<key16>.h5``,
written atomically by :func:`granchan.io.runfile.write_run`; a file is used only
if its recorded config text and version match the config's, so a key
collision or a stale file is simulated afresh rather than trusted.

    cache = RunCache(".cache/runs")
    runs = cache.runs([config_a, config_b])   # simulates what is missing
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path
from typing import Sequence

from rich.console import Console
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)

from granchan._version import __version__
from granchan.model.config import Config, load_config
from granchan.batch.code_files import PACKAGE, simulation_code
from granchan.batch.executor import ProcessExecutor
from granchan.batch.groups import plan_noted
from granchan.errors import InputError, SimulationError
from granchan.io.runfile import Run, read_run, write_run

DEFAULT_CACHE_DIR = Path(".cache/runs")
KEY_LENGTH = 16  # hex digits of the key in a file name (64 bits)

@lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 hex of the simulation code (:func:`simulation_code`), names and contents."""
    package = PACKAGE
    digest = hashlib.sha256()
    for file in simulation_code():
        digest.update(file.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(file.read_bytes())
    return digest.hexdigest()


def run_key(config: Config) -> str:
    """The cache key of a config: sha256 hex of version, code digest and resolved TOML."""
    digest = hashlib.sha256()
    for part in (__version__, code_digest(), config.toml):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()


def _safe_name(name: str) -> str:
    kept = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
    return kept.strip(".") or "run"


def _simulate_item(items: tuple[tuple, ...]) -> list[str]:
    """Executor task: the (config text, name, path, packings) items of one batch
    (granchan.batch.groups.plan; packings: (packing, precompressed) as the plan built them,
    or None) simulated and written, together when there are several; their paths."""
    if len(items) == 1:
        return [_simulate_to(*items[0])]
    configs = [load_config(text=text, name=name) for text, name, *_ in items]
    _simulate_together(configs, [Path(item[2]) for item in items],
                       [item[3] for item in items])
    return [item[2] for item in items]


def _simulate_to(config_text: str, name: str, path: str, packings=None) -> str:
    """Worker: simulate a config given as text and write its run file; returns the path.

    Raises SimulationError (picklable: one message) for an unstable run,
    which is then not cached.
    """
    _simulate_one(load_config(text=config_text, name=name), path, packings=packings)
    return path


def _simulate_one(config: Config, path, progress=None, packings=None) -> None:
    """Simulate one config and write its run file; SimulationError if it went unstable.
    packings: (packing, precompressed) as the plan built them, or None."""
    from granchan.simulation import simulate

    result = simulate(config, packing=None if packings is None else packings[0],
                      progress=progress)
    if not result.complete:
        raise SimulationError(f"{config.name}: run stopped: {result.message}")
    write_run(path, config, result)


def _simulate_together(configs: list[Config], paths: list[Path], packings=None) -> None:
    """One :func:`granchan.simulate_many` batch (its runs are ``simulate``'s bit for bit,
    so are the files), each complete run written; raises SimulationError for an
    unstable one, after writing the batch's complete ones. packings: per config, as the
    plan built them (or None), so they are not built again; with them, a batch whose rows
    pass :data:`STREAM_ABOVE` streams them to disk as it runs."""
    from granchan.ensemble import simulate_many

    sinks = None
    built = packings is not None and all(p is not None for p in packings)
    if built and sum(_row_bytes(c, p[1]) for c, p in zip(configs, packings)) > STREAM_ABOVE:
        from granchan.io.member_file import MemberFile

        sinks = [MemberFile(path, config) for config, path in zip(configs, paths)]
    try:
        runs = simulate_many(configs, packings=packings, sinks=sinks)
        for k, (config, path, result) in enumerate(zip(configs, paths, runs)):
            if result.complete and sinks is None:
                write_run(path, config, result)
            elif result.complete:
                sinks[k].finish(result)
    finally:
        for sink in sinks or ():
            sink.discard()  # (an unstable member's rows, or all on an error)
    for config, result in zip(configs, runs):
        if not result.complete:
            raise SimulationError(f"{config.name}: run stopped: {result.message}")


# A batch whose rows would take more than this streams them to row files beside its
# entries (granchan.io.member_file, as sweeps do), and writes each entry from them,
# byte for byte the file of the rows held in memory; a smaller one holds them.
STREAM_ABOVE = 512 * 2**20


def _row_bytes(config: Config, packing) -> int:
    """The bytes of a 2D run's sample and state rows (float64) on ``packing``."""
    from granchan.kernels.dem import N_ENERGY

    solver = config.solver
    steps = int(round(solver.duration / solver.dt))
    states = steps // solver.output_every + 1
    samples = steps // solver.sensor_every + 1
    return 8 * (states * packing.size * 6 + samples * (len(packing.sensors) + N_ENERGY))


def _work(config: Config) -> float:
    """A run's cost in force evaluations, roughly (the order batches are handed out in)."""
    return config.solver.duration / config.solver.dt * (
        4.0 if config.solver.integrator == "rk4" else 1.0)


class RunCache:
    """Run files keyed by experiment; missing ones are simulated (optionally in parallel).

    directory: where run files live (created on demand).
    jobs: worker processes for simulating several missing runs at once
          (1: in this process, with a per-step progress bar).
    progress: show a rich progress bar on stderr while simulating.

    ``simulated`` and ``reused`` count what :meth:`ensure` did (for tests and
    summaries).
    """

    def __init__(self, directory: str | Path | None = None, *, jobs: int = 1,
                 progress: bool = True, console: Console | None = None):
        self.directory = Path(directory) if directory is not None else DEFAULT_CACHE_DIR
        if jobs < 1:
            raise InputError(f"--jobs: expected a whole number >= 1, got {jobs}")
        self.jobs = jobs
        self.progress = progress
        self.console = console or Console(stderr=True)
        self.simulated = 0
        self.reused = 0
        self._executor = None  # the worker processes, kept between ensure() calls

    # -- lookup -------------------------------------------------------------
    def path_for(self, config: Config) -> Path:
        """Where the run of ``config`` is (or will be) stored."""
        key = run_key(config)[:KEY_LENGTH]
        return self.directory / f"{_safe_name(config.name)}-{key}.h5"

    def lookup(self, config: Config) -> Path | None:
        """The cached run file of ``config``, or None if there is none (or it is stale)."""
        key = run_key(config)[:KEY_LENGTH]
        if not self.directory.is_dir():
            return None
        for path in sorted(self.directory.glob(f"*-{key}.h5")):
            if self._matches(path, config):
                return path
        return None

    @staticmethod
    def _matches(path: Path, config: Config) -> bool:
        try:
            run = read_run(path, states=False)
        except InputError:
            return False
        return (run.complete and run.config_text == config.toml
                and run.attrs.get("granchan_version") == __version__)

    # -- filling ------------------------------------------------------------
    def ensure(self, configs: Sequence[Config]) -> list[Path]:
        """Run files for ``configs`` (same order), simulating the missing ones.

        Configs with the same key are simulated once. Raises SimulationError
        if a run goes unstable (nothing is cached for it).
        """
        found: dict[str, Path] = {}
        missing: dict[str, Config] = {}
        for config in configs:
            key = run_key(config)
            if key in found or key in missing:
                continue
            path = self.lookup(config)
            if path is None:
                missing[key] = config
            else:
                found[key] = path
        self.reused += len(found)
        if missing:
            found.update(self._simulate(missing))
        return [found[run_key(config)] for config in configs]

    def runs(self, configs: Sequence[Config], *, states: bool = True) -> list[Run]:
        """The runs of ``configs`` read back (``states=False`` skips /state)."""
        return [read_run(path, states=states) for path in self.ensure(configs)]

    def run(self, config: Config, *, states: bool = True) -> Run:
        """The run of one config (simulated if missing)."""
        return self.runs([config], states=states)[0]

    def _simulate(self, missing: dict[str, Config]) -> dict[str, Path]:
        self.directory.mkdir(parents=True, exist_ok=True)
        targets = {key: self.path_for(config) for key, config in missing.items()}
        columns = (TextColumn("[bold]simulating[/] {task.description}"), BarColumn(),
                   MofNCompleteColumn(), TextColumn("runs"), TimeElapsedColumn(),
                   TextColumn("ETA"), TimeRemainingColumn())
        with Progress(*columns, console=self.console, transient=True,
                      disable=not self.progress) as bar:
            task = bar.add_task(f"{len(missing)} missing run(s)", total=len(missing))
            keys = list(missing)
            workers = min(self.jobs, len(missing), os.cpu_count() or 1)
            built: dict = {}  # (the plan's packings go with their runs: built once)
            planned, _ = plan_noted([missing[key] for key in keys], workers, built)
            batches = [[keys[k] for k in batch] for batch in planned]
            packings = {keys[k]: value for k, value in built.items()}
            if workers > 1:  # the longest first: no worker is left with a long one at the end
                batches.sort(key=lambda batch: -_work(missing[batch[0]]) * len(batch))
            if workers == 1:
                self._simulate_here(batches, missing, targets, bar, task, packings)
            else:
                self._simulate_pool(batches, missing, targets, workers, bar, task, packings)
        self.simulated += len(missing)
        return targets

    @staticmethod
    def _simulate_here(batches, missing, targets, bar: Progress, task, packings) -> None:
        done = 0
        for batch in batches:
            if len(batch) > 1:
                bar.update(task, description=f"{len(batch)} runs together")
                _simulate_together([missing[key] for key in batch],
                                   [targets[key] for key in batch],
                                   [packings.get(key) for key in batch])
                done += len(batch)
                bar.update(task, completed=done)
                continue
            config, path = missing[batch[0]], targets[batch[0]]
            bar.update(task, description=config.name)

            def step(steps: int, total: int) -> None:
                bar.update(task, completed=done + steps / max(total, 1))

            _simulate_one(config, path, progress=step, packings=packings.get(batch[0]))
            done += 1
            bar.update(task, completed=done)

    def _simulate_pool(self, batches, missing, targets, workers: int, bar: Progress,
                       task, packings) -> None:
        # granchan.batch.executor's local workers: spawned (forking a process that
        # has started Numba/OpenMP threads can deadlock), loading the kernels from
        # Numba's cache, and kept for the cache's next ensure() (a report asks four
        # times); on Ctrl-C none starts a run and all are gone on return; a worker
        # that dies costs only its batch (retried once).
        items = [tuple((missing[key].toml, missing[key].name, str(targets[key]),
                        packings.get(key)) for key in batch) for batch in batches]
        if self._executor is None:
            from granchan.batch.sweep import warm_up  # (the kernels loaded before any task)

            self._executor = ProcessExecutor(self.jobs, warm_up=warm_up)
        self._executor.workers = workers
        for outcome in self._executor.map(_simulate_item, items):
            if not outcome.ok:
                raise SimulationError(outcome.error)
            bar.advance(task, len(items[outcome.index]))

    def close(self) -> None:
        """End the cache's worker processes (they are kept between ensure() calls)."""
        if self._executor is not None:
            self._executor.close()
            self._executor = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
