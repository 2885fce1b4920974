"""Run many independent tasks: in this process, on local processes, or on a Dask cluster.

Sweeps, fits and figures all need the same thing: call one function on many
picklable inputs and collect the results as they come. One interface,

    with make_executor(workers=4) as executor:          # or scheduler="tcp://host:8786"
        for outcome in executor.map(function, items):
            outcome.index, outcome.value, outcome.error

with three back-ends:

- :class:`SerialExecutor` (``workers=1``): in this process, in order;
- :class:`ProcessExecutor` (``workers=N``): N local worker processes
  (``spawn``: forking a process that runs Numba or Dask threads can deadlock);
- :class:`DaskExecutor` (``scheduler=ADDRESS``): an existing
  ``dask.distributed`` cluster, through ``dask.distributed.Client``. Its
  workers need granchan installed and the task's files on a shared disk.

``function`` must be importable by name (a module-level function) and its
inputs and results picklable. A task that raises an ``Exception`` fails
alone: its :class:`TaskOutcome` carries the error's one-line message (and, for a
:class:`~granchan.errors.GranchanError`, its exit code) and the other tasks
go on. Worker processes live for the whole map, so each loads the Numba
kernels once (from the on-disk cache, ``cache=True``) and reuses the loaded
dispatchers for every later task: nothing is compiled per task.
``warm_up`` names a function each local worker calls once at start, e.g. to
load the kernels a sweep will use before its first task.

Ctrl-C (KeyboardInterrupt in the caller) stops cleanly: pending tasks are
cancelled; local workers get SIGTERM, which each turns into SystemExit so
that a task being written unwinds (``runfile.write_run`` deletes its
temporary file); a worker still busy after ``grace`` seconds (inside a
compiled kernel, where signals wait) is killed. Tasks already running on a
Dask cluster finish there (Dask cannot interrupt them); their results are
dropped.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from granchan.errors import ConfigError, GranchanError

__all__ = ["TaskOutcome", "Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor",
           "make_executor", "default_workers"]


@dataclass(frozen=True)
class TaskOutcome:
    """What one task gave: its value, or the one-line error it raised.

    index: the task's position in the items given to :meth:`Executor.map`;
    exit_code: the error's GranchanError.exit_code (2 for bad input, 3 for an
    unstable run), 1 for any other exception, 0 on success.
    """

    index: int
    value: Any = None
    error: str | None = None
    exit_code: int = 0

    @property
    def ok(self) -> bool:
        return self.error is None


def call_task(function: Callable, index: int, item) -> TaskOutcome:
    """Run function(item); an Exception (not BaseException) becomes the outcome's error."""
    try:
        return TaskOutcome(index, function(item))
    except GranchanError as exc:
        return TaskOutcome(index, error=str(exc), exit_code=exc.exit_code)
    except Exception as exc:  # a bug in a task: keep its type, fail this task alone
        return TaskOutcome(index, error=f"{type(exc).__name__}: {exc}", exit_code=1)


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class Executor:
    """Runs tasks; subclasses say where. Use as a context manager."""

    def map(self, function: Callable, items: Iterable) -> Iterator[TaskOutcome]:
        """Outcomes of function(item) for every item, as they complete (any order)."""
        raise NotImplementedError

    def close(self) -> None:
        """Release workers and connections."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SerialExecutor(Executor):
    """Every task in this process, in order."""

    def __init__(self, warm_up: Callable[[], None] | None = None):
        self.warm_up = warm_up

    def map(self, function, items):
        if self.warm_up is not None:
            self.warm_up()
        for index, item in enumerate(items):
            yield call_task(function, index, item)


def _worker_start(warm_up):
    """Initializer of a local worker process: signals, then the caller's warm-up."""
    # Ctrl-C reaches the whole process group: the parent handles it and
    # stops the workers with SIGTERM, which unwinds as SystemExit.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_term)
    if warm_up is not None:
        warm_up()


def _exit_on_term(signum, frame):
    raise SystemExit(128 + signum)


class ProcessExecutor(Executor):
    """``workers`` local processes (spawned), each running tasks one at a time.

    warm_up: a module-level function each worker runs once at start;
    grace: seconds a worker may take to stop after Ctrl-C before it is killed.
    """

    def __init__(self, workers: int | None = None, warm_up: Callable[[], None] | None = None,
                 grace: float = 10.0):
        workers = default_workers() if workers is None else workers
        if workers < 1:
            raise ConfigError(f"--workers: expected a whole number >= 1, got {workers}")
        self.workers = workers
        self.warm_up = warm_up
        self.grace = grace
        self._pool: ProcessPoolExecutor | None = None

    def map(self, function, items):
        items = list(items)
        if not items:
            return
        self._pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(items)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_start, initargs=(self.warm_up,))
        pending = {self._pool.submit(call_task, function, index, item): index
                   for index, item in enumerate(items)}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    index = pending.pop(future)
                    error = future.exception()
                    if error is None:
                        yield future.result()
                    else:  # the worker died (killed, out of memory, crashed)
                        yield TaskOutcome(index, error=f"worker process failed: {error}",
                                      exit_code=1)
        except BaseException:
            self._stop()
            raise
        finally:
            self.close()

    def _stop(self) -> None:
        """Cancel what has not started; SIGTERM, then kill, the workers."""
        pool = self._pool
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(self.grace)
            if process.is_alive():
                process.kill()
                process.join()
        self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Tasks on a ``dask.distributed`` cluster.

    scheduler: the scheduler's address (``tcp://host:8786``), or a
    ``dask.distributed.Client`` to use (not closed here); timeout: seconds to
    wait for the scheduler.
    """

    def __init__(self, scheduler, timeout: float = 30.0):
        try:
            from dask.distributed import Client
        except ImportError:
            raise ConfigError("--scheduler: dask.distributed is not installed; install "
                              "granchan with its dask extra: pip install 'granchan[dask]'") \
                from None
        if isinstance(scheduler, Client):
            self.client, self._own = scheduler, False
        else:
            try:
                self.client = Client(scheduler, timeout=f"{timeout}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f"--scheduler {scheduler}: cannot connect to a Dask "
                                  f"scheduler: {exc}") from None
            self._own = True

    def map(self, function, items):
        from dask.distributed import as_completed

        items = list(items)
        if not items:
            return
        futures = self.client.map(call_task, [function] * len(items), range(len(items)),
                                  items, pure=False)
        try:
            for future in as_completed(futures):
                if future.status == "error":
                    index = futures.index(future)
                    yield TaskOutcome(index, error=f"dask task failed: {future.exception()}",
                                  exit_code=1)
                else:
                    yield future.result()
        except BaseException:
            self.client.cancel(futures)
            raise

    def close(self) -> None:
        if self._own and self.client is not None:
            self.client.close()
        self.client = None


def make_executor(workers: int | None = None, scheduler=None,
                  warm_up: Callable[[], None] | None = None) -> Executor:
    """The executor for ``--workers`` / ``--scheduler``: Dask if a scheduler is given,
    else local processes (``workers``, default all cores), or this process for 1."""
    if scheduler is not None:
        if workers is not None:
            raise ConfigError("--workers: not used with --scheduler (the cluster has its "
                              "own workers)")
        return DaskExecutor(scheduler)
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ConfigError(f"--workers: expected a whole number >= 1, got {workers}")
    if workers == 1:
        return SerialExecutor(warm_up)
    return ProcessExecutor(workers, warm_up)
