"""Sweep points that share a packing topology, run as one :func:`granchan.simulate_many` batch.

The ensemble kernel advances a batch of runs together and costs less per run
than the single-run kernel once a batch is about 8 runs wide
(docs/kernels.md, ``make bench-ensemble``). :func:`group_tasks` puts the
sweep's points into batches by :func:`granchan.ensemble.group_key` (a point
that cannot share a kernel, or a topology with fewer than :data:`MIN_WIDTH`
points, stays a task of its own); :func:`run_group` simulates one batch and
writes each point's run file, which is bit for bit the file
:func:`granchan.batch.sweep.run_point` writes (``simulate_many`` gives
``simulate``'s results). :func:`grouped_outcomes` hands the batches to an
executor and yields one outcome per point, as ``executor.map(run_point, ...)``
would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

from granchan.batch.executor import Executor, TaskOutcome, call_task, task_progress
from granchan.errors import Interrupted

MIN_WIDTH = 8  # narrower batches cost more per run than single runs
MAX_WIDTH = 64  # wider ones gain no more and hold more output in memory


NARROW = (f"fewer than {MIN_WIDTH} points share their packing and solver settings "
          f"(a batch is at least {MIN_WIDTH} wide)")


def group_tasks(tasks: Sequence, workers: int = 1) -> list[tuple]:
    """The tasks (sweep.PointTask) in batches, in point order within each; a batch is
    split into up to ``workers`` parts while each stays MIN_WIDTH wide."""
    return group_tasks_noted(tasks, workers)[0]


def group_tasks_noted(tasks: Sequence, workers: int = 1,
                      built: dict | None = None) -> tuple[list[tuple], str | None]:
    """:func:`group_tasks` and the one line saying which points run one by one and why
    (None when every point is in a batch): "4 of 16 points run one by one: ...".
    built: as :func:`plan_noted`'s, by task position."""
    from granchan.ensemble import one_by_one_note

    batches, reasons = plan_noted([task.config() for task in tasks], workers, built)
    return [tuple(tasks[k] for k in batch) for batch in batches], one_by_one_note(reasons)


def plan(configs: Sequence, workers: int = 1) -> list[list[int]]:
    """Indexes of ``configs`` in batches, each run as one task, ordered by first index.

    Configs that share a topology (:func:`granchan.ensemble.group_key`) and
    number at least MIN_WIDTH form batches of at most MAX_WIDTH, split into up
    to ``workers`` parts while each stays MIN_WIDTH wide; every other config
    is a batch of its own (the single-run kernel).
    """
    return plan_noted(configs, workers)[0]


def plan_noted(configs: Sequence, workers: int = 1,
               built: dict | None = None) -> tuple[list[list[int]], list]:
    """:func:`plan`'s batches and, per config, why it runs one by one (None: batched):
    :func:`granchan.ensemble.alone_reason`, or :data:`NARROW`. built: a dict that gets,
    for each config whose packing the plan built, index -> (packing, precompressed
    packing), so that the batch need not build it again."""
    from granchan.ensemble import alone_reason

    reasons = [alone_reason(config) for config in configs]
    if len(configs) < MIN_WIDTH:  # no group can be wide enough: skip building packings
        return [[index] for index in range(len(configs))], [r or NARROW for r in reasons]
    from granchan.ensemble import group_key
    from granchan.model.geometry import build_packing
    from granchan.model.precompress import precompress

    keyed: dict[tuple, list[int]] = {}
    for index, config in enumerate(configs):
        key = None
        if reasons[index] is None:
            raw = build_packing(config)
            packing = precompress(raw, config)
            key = group_key(config, packing)
            if built is not None:
                built[index] = (raw, packing)
        keyed.setdefault(key if key is not None else ("alone", index), []).append(index)
    batches = []
    for members in keyed.values():
        if len(members) < MIN_WIDTH:
            batches.extend([index] for index in members)
            for index in members:
                reasons[index] = reasons[index] or NARROW
            continue
        parts = max(1, min(workers, len(members) // MIN_WIDTH),
                    math.ceil(len(members) / MAX_WIDTH))
        bounds = [round(k * len(members) / parts) for k in range(parts + 1)]
        batches.extend(members[a:b] for a, b in zip(bounds, bounds[1:]))
    return sorted(batches), reasons


@dataclass(frozen=True)
class Group:
    """A batch of a sweep's points and, where the plan built them, their packings
    ((packing, precompressed packing) per point, or None: built where the batch runs)."""

    tasks: tuple
    packings: tuple | None = None


def run_group(group: Group) -> list[TaskOutcome]:
    """Simulate a batch of points into their run files; one outcome per point (its value
    what run_point returns). A batch that fails runs point by point.

    Each point's rows go to its hidden row files as the batch runs
    (:class:`granchan.io.member_file.MemberFile`), so a batch holds one buffer of rows;
    at the end each point's run file is written from them.

    As it runs, the batch tells the executor how many of its points are done, counting
    the running ones by the share of their steps taken (``task_progress``). It keeps a
    checkpoint in the sweep's folder (:func:`batch_store`): every
    ``solver.checkpoint_every`` and on Ctrl-C or SIGTERM, which stop it at its next
    chunk boundary; the signal is then raised again, so the process stops as it
    would have (KeyboardInterrupt, Terminated, or a worker's exit). The same batch,
    run again, continues from the checkpoint with the same numbers.
    """
    import signal

    from granchan.ensemble import simulate_many
    from granchan.loop import interrupt_flag

    tasks = group.tasks
    if len(tasks) == 1:
        return [call_task(_run_alone, 0, tasks[0])]
    try:
        configs = [task.config() for task in tasks]
    except Exception:  # (an invalid point: reported alone, as sweep.run_point would)
        return [call_task(_run_alone, k, task) for k, task in enumerate(tasks)]
    from granchan.io.member_file import MemberFile

    runs, failed = None, False
    # each point's rows go to its hidden row files as the batch runs
    sinks = [MemberFile(task.output, config) for task, config in zip(tasks, configs)]
    with interrupt_flag() as interrupted:
        try:
            # (the sweep said which points run one by one, from its plan: not again here,
            # in a worker whose stderr is the sweep's)
            runs = simulate_many(configs, threads=configs[0].solver.threads, say_alone=False,
                                 stop=lambda: interrupted() != 0,
                                 store=batch_store(tasks[0].output, configs[0]),
                                 progress=lambda members, _: task_progress(members),
                                 packings=group.packings, sinks=sinks)
        except Interrupted:  # (runs stays None; the row files stay for the rerun)
            pass
        except Exception:
            failed = True
        finally:
            if runs is None:
                for sink in sinks:
                    sink.close()
    if failed:  # a batch that fails: point by point, each reported alone (signals as usual)
        for sink in sinks:
            sink.discard()
        return [call_task(_run_alone, k, task) for k, task in enumerate(tasks)]
    if runs is None:  # stopped by a signal, checkpointed: stop as the signal would have
        if interrupted():
            signal.raise_signal(interrupted())
        raise KeyboardInterrupt
    return [call_task(_finish, k, (sink, run)) for k, (sink, run) in enumerate(zip(sinks, runs))]


def batch_store(output, config):
    """The batch checkpoints of a sweep whose point file is ``output``: in its folder,
    every ``solver.checkpoint_every`` (granchan.io.checkpoint.BatchCheckpoints)."""
    from pathlib import Path

    from granchan.io.checkpoint import BatchCheckpoints, checkpoint_interval

    return BatchCheckpoints(Path(output).parent, checkpoint_interval(config))


def _run_alone(task) -> dict:
    """sweep.run_point (this module may not import sweep, which imports it)."""
    from granchan.simulation import simulate

    config = task.config()
    return _write((task, config, simulate(config)))


def _write(item) -> dict:
    """run_point's file and value for a run simulate made."""
    from granchan.batch.sweep_index import summarize
    from granchan.io.runfile import write_run

    task, config, run = item
    write_run(task.output, config, run)
    return {"status": run.status, "message": run.message, **summarize(run)}


def _finish(item) -> dict:
    """run_point's value for a batch member whose rows its row files hold: its summary
    from those rows, then its run file written from them."""
    from granchan.batch.sweep_index import summarize

    sink, run = item
    summary = summarize(sink.rows(run))
    sink.finish(run)
    return {"status": run.status, "message": run.message, **summary}


def grouped_outcomes(executor: Executor, tasks: Sequence, workers: int = 1,
                     notify: Callable[[str], None] | None = None,
                     running: Callable[[float], None] | None = None,
                     simulated: Callable[[float], None] | None = None,
                     duration: Callable[[object], float] = lambda task: 0.0) -> Iterator:
    """(task, outcome) for every task, batch by batch as the executor finishes them;
    closing the iterator closes the executor's map (stops the workers on Ctrl-C).
    notify(line) gets the one line saying which points run one by one and why, if any,
    before any runs (no silent fallback: ``granchan sweep`` prints it). running(points)
    (local executors): as batches run, the points of those not yet finished that are
    done, counted by the share of their steps taken. simulated(seconds): the time the
    tasks have simulated, finished ones (their ``duration(task)`` [s]) and running ones
    (their share of it), as batches run and finish."""
    built: dict = {}  # (the plan's packings go with their batch: built once)
    groups, note = group_tasks_noted(tasks, workers, built)
    if note is not None and notify is not None:
        notify(note)
    position = {id(task): k for k, task in enumerate(tasks)}
    items = [Group(group, tuple(built.get(position[id(t)]) for t in group)
                   if len(group) > 1 and all(position[id(t)] in built for t in group) else None)
             for group in groups]
    shares: dict[int, float] = {}
    # (a batch's members share their duration: the ensemble grouping keys on the steps)
    spans = [sum(duration(task) for task in group) / len(group) for group in groups]

    finished = 0.0  # [s] simulated by the batches done

    def clock() -> None:
        if simulated is not None:
            simulated(finished + sum(spans[k] * done for k, done in shares.items()))

    def moved(index: int, members) -> None:
        shares[index] = float(members)
        if running is not None:
            running(sum(shares.values()))
        clock()

    executor.on_progress = moved if running is not None or simulated is not None else None
    outcomes = executor.map(run_group, items)
    try:
        for outcome in outcomes:
            shares.pop(outcome.index, None)
            finished += spans[outcome.index] * len(groups[outcome.index])
            clock()
            group = groups[outcome.index]
            for k, task in enumerate(group):
                yield task, (outcome.value[k] if outcome.ok else TaskOutcome(
                    k, error=outcome.error, exit_code=outcome.exit_code))
    finally:
        executor.on_progress = None
        outcomes.close()
