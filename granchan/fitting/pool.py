"""Where a fit runs its simulations: batches of configs -> :class:`Outcome` s.

Every simulation of a fit (the least-squares steps and their finite
differences, the profile grids, the posterior's walkers) goes through
:meth:`SimulationPool.simulate_batch`, one batch at a time; that is the one
place an ensemble kernel, running a batch of configs together, would go.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys

import numpy as np

from granchan.analysis import find_peaks
from granchan.errors import ConfigError, Interrupted, SimulationError
from granchan.fitting.objective import Outcome
from granchan.model.config import Config
from granchan.simulate import simulate


def _simulate_sensors(config: Config):
    result = simulate(config)
    return result.sensor_time, result.sensor_force, result.status, result.message


def _ignore_sigint():
    """Workers leave Ctrl-C to the fit's process, which ends them (SimulationPool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _outcome(raw) -> Outcome:
    time, force, status, message = raw
    peak_force, peak_time = find_peaks(time, force)
    return Outcome(time, force, np.atleast_1d(peak_force), np.atleast_1d(peak_time), status,
                   message)


class SimulationPool:
    """Runs batches of configs, in parallel where it helps; counts simulations.

    Locally: a ``multiprocessing`` pool with ``workers``
    processes (default ``os.cpu_count()``), started on the first batch of two
    or more and kept for the pool's life, since a fit sends many small
    batches. A batch of one, or ``workers == 1``, runs in this process.
    Workers are forked where the platform can (they inherit the loaded
    kernels: no start-up cost), but spawned when a config runs Numba threads
    (``solver.threads > 1``): a process whose thread pool is running is not
    safe to fork. With ``scheduler`` (a Dask scheduler address or Client) the
    batches go to that cluster through granchan.batch.executor's
    DaskExecutor, the executor layer sweeps use.

    Ctrl-C during a batch ends the local workers at once (no simulation goes
    on after the fit returns) and raises :class:`~granchan.errors.Interrupted`
    (exit 130 from the CLI); a fit writes its outputs only at the end, so
    nothing half-written is left. ``progress(n)`` (optional) is told the number
    of simulations started so far before each batch (the CLI's live status).
    """

    def __init__(self, workers: int | None = None, scheduler=None, progress=None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.scheduler = scheduler
        self.progress = progress  # progress(simulations started so far), before each batch
        self.simulations = 0
        self._executor = None
        self._cluster = None

    def simulate_batch(self, configs: list[Config]) -> list[Outcome]:
        """One :class:`Outcome` per config, in order (simulated together where possible)."""
        self.simulations += len(configs)
        if self.progress is not None:
            self.progress(self.simulations)
        if self.scheduler is not None:
            return self._on_cluster(configs)
        if self.workers == 1 or len(configs) == 1:
            return [_outcome(_simulate_sensors(c)) for c in configs]
        if self._executor is None:
            threaded = any(c.resolved["solver"].get("threads", 1) > 1 for c in configs)
            method = ("fork" if "fork" in multiprocessing.get_all_start_methods()
                      and not threaded and sys.platform != "darwin" else "spawn")
            self._executor = multiprocessing.get_context(method).Pool(
                self.workers, initializer=_ignore_sigint)
        try:
            return [_outcome(raw) for raw in self._executor.map(_simulate_sensors, configs,
                                                                chunksize=1)]
        except KeyboardInterrupt:
            self._stop_workers()
            raise Interrupted("fit interrupted (Ctrl-C): no result was written; run the same "
                              "command again to start it afresh") from None

    __call__ = simulate_batch

    def _on_cluster(self, configs: list[Config]) -> list[Outcome]:
        from granchan.batch.executor import DaskExecutor

        if self._cluster is None:
            self._cluster = DaskExecutor(self.scheduler)
        results = [None] * len(configs)
        for outcome in self._cluster.map(_simulate_sensors, configs):
            if not outcome.ok:
                error = SimulationError if outcome.exit_code == 3 else ConfigError
                raise error(outcome.error)
            results[outcome.index] = _outcome(outcome.value)
        return results

    def _stop_workers(self):
        """Ctrl-C: start nothing more, end the workers now, so nothing runs on after return."""
        executor, self._executor = self._executor, None
        executor.terminate()
        executor.join()

    def close(self):
        if self._executor is not None:
            self._executor.close()
            self._executor.join()
            self._executor = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
