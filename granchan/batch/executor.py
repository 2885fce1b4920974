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

Ctrl-C (KeyboardInterrupt in the caller) stops cleanly: no task starts
after it; local workers get SIGTERM, which each turns into SystemExit so
that a task being written unwinds (``runfile.write_run`` deletes its
temporary file) and the worker ends (it takes no further task); the time
loop returns to Python every quarter second (granchan.loop), so this takes
well under a second, and a worker still busy after ``grace`` seconds is
killed. ``map`` returns only when every worker is gone, so nothing is
written after it. A local worker that dies (kill -9, out of memory) costs
only its own task: the task is retried once on a fresh worker and the other
workers go on. Tasks already running on a Dask cluster finish there (Dask
cannot interrupt them); their results are dropped.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import wait as connection_wait
from typing import Any, Callable, Iterable, Iterator

from granchan.batch.worker_signals import sigint_ignored_in_children, worker_start
from granchan.errors import ConfigError, GranchanError, Interrupted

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
    """Run function(item); an Exception (not BaseException) becomes the outcome's error,
    except :class:`~granchan.errors.Interrupted` (a Ctrl-C or SIGTERM), which stops the map."""
    try:
        return TaskOutcome(index, function(item))
    except Interrupted:  # Ctrl-C or SIGTERM (granchan.errors): the whole map stops
        raise
    except GranchanError as exc:
        return TaskOutcome(index, error=str(exc), exit_code=exc.exit_code)
    except Exception as exc:  # a bug in a task: keep its type, fail this task alone
        return TaskOutcome(index, error=f"{type(exc).__name__}: {exc}", exit_code=1)


PROGRESS = "progress"  # a worker's message (PROGRESS, task index, value): a task's progress
_PROGRESS: list = [None]  # inside a task: where task_progress(value) goes (set per task)


def task_progress(value) -> None:
    """From inside a task: tell the executor's ``on_progress(index, value)`` how far the
    task is (any small picklable value; a worker process sends it to the parent). Nothing
    happens where the executor has no ``on_progress`` (Dask, or none set)."""
    report = _PROGRESS[0]
    if report is not None:
        report(value)


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class Executor:
    """Runs tasks; subclasses say where. Use as a context manager."""

    # on_progress(index, value): a running task's task_progress (local executors; None: off)
    on_progress: Callable[[int, Any], None] | None = None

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
            hook = self.on_progress
            _PROGRESS[0] = None if hook is None else (lambda value, i=index: hook(i, value))
            try:
                outcome = call_task(function, index, item)
            finally:
                _PROGRESS[0] = None
            yield outcome


def _worker_main(connection, warm_up) -> None:
    """A local worker: tasks from ``connection`` one at a time until it sends None.

    SIGTERM (the parent stopping on Ctrl-C) unwinds the task as SystemExit and
    ends the process, so a stopped worker never starts another task.
    """
    worker_start(warm_up)
    while True:
        try:
            message = connection.recv()
        except EOFError:  # the parent is gone
            message = None
        if message is None:
            # exiting: a SIGTERM now (the parent's exit terminating its daemonic children)
            # must not raise inside the interpreter's own exit callbacks
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            return
        function, index, item = message
        # (task_progress from the task's own thread: granchan.ensemble reports under a lock)
        _PROGRESS[0] = lambda value, i=index: connection.send((PROGRESS, i, value))
        try:
            outcome = call_task(function, index, item)
        finally:
            _PROGRESS[0] = None
        connection.send(outcome)


class _Worker:
    """One spawned worker process, its pipe and the task it is running (or None)."""

    def __init__(self, context, warm_up):
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child, warm_up), daemon=True)
        with sigint_ignored_in_children():
            self.process.start()
        child.close()
        self.task: int | None = None


class ProcessExecutor(Executor):
    """``workers`` local processes (spawned), each running tasks one at a time.

    warm_up: a module-level function each worker runs once at start;
    grace: seconds a worker may take to stop after Ctrl-C before it is killed.
    A worker that dies (kill -9, the out-of-memory killer) costs only its own
    task, which is retried once on a fresh worker; the others carry on. The
    workers start on the first :meth:`map` and stay up, loaded, for the next
    ones until :meth:`close` (or the ``with`` block's end); Ctrl-C during a map
    (or closing its iterator early) ends them all at once.
    """

    RETRIES = 1

    def __init__(self, workers: int | None = None, warm_up: Callable[[], None] | None = None,
                 grace: float = 10.0):
        workers = default_workers() if workers is None else workers
        if workers < 1:
            raise ConfigError(f"--workers: expected a whole number >= 1, got {workers}")
        self.workers = workers
        self.warm_up = warm_up
        self.grace = grace
        self._live: list[_Worker] = []

    def map(self, function, items):
        items = list(items)
        if not items:
            return
        context = multiprocessing.get_context("spawn")
        queue = deque(range(len(items)))
        lost: dict[int, int] = {}
        try:
            # the workers stay up between calls (close() ends them): start the missing ones
            while len(self._live) < min(self.workers, len(items)):
                self._live.append(_Worker(context, self.warm_up))
            while queue or any(w.task is not None for w in self._live):
                for worker in self._live:
                    if worker.task is None and queue:
                        worker.task = queue.popleft()
                        worker.connection.send((function, worker.task, items[worker.task]))
                busy = [w for w in self._live if w.task is not None]
                ready = set(connection_wait([w.connection for w in busy]
                                            + [w.process.sentinel for w in busy]))
                for worker in busy:
                    outcome = None
                    if worker.connection in ready:
                        try:
                            outcome = worker.connection.recv()
                        except (EOFError, OSError):
                            outcome = None
                    if isinstance(outcome, tuple) and outcome[:1] == (PROGRESS,):
                        if self.on_progress is not None:  # (the task goes on)
                            self.on_progress(outcome[1], outcome[2])
                    elif outcome is not None:
                        worker.task = None
                        yield outcome
                    elif worker.process.sentinel in ready or not worker.process.is_alive():
                        yield from self._lost(worker, lost, queue, context)
        except BaseException:  # (Ctrl-C, or the caller closing the map early)
            self._stop()
            raise

    def _lost(self, worker: _Worker, lost: dict, queue: deque, context):
        """A worker died running its task: retry the task once on a fresh worker."""
        index = worker.task
        worker.process.join()
        self._live.remove(worker)
        lost[index] = lost.get(index, 0) + 1
        if lost[index] <= self.RETRIES:
            queue.appendleft(index)
        else:
            yield TaskOutcome(index, error=f"worker process died (exit code "
                              f"{worker.process.exitcode}; killed, or out of memory?), "
                              f"{lost[index]} times", exit_code=1)
        if queue and len(self._live) < self.workers:
            self._live.append(_Worker(context, self.warm_up))

    def _stop(self) -> None:
        """SIGTERM, then kill, every worker; return when all are gone."""
        for worker in self._live:
            if worker.process.is_alive():
                worker.process.terminate()
        for worker in self._live:
            worker.process.join(self.grace)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
        self._live = []

    def close(self) -> None:
        for worker in self._live:
            try:
                worker.connection.send(None)
            except (OSError, ValueError):
                pass
        for worker in self._live:
            worker.process.join(self.grace)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.connection.close()
        self._live = []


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
