"""Live progress of long commands: steps/s (or items/s) and ETA, on stderr.

Off when the user asks for quiet output or when stderr is not a terminal
(a log file gets no bar). Updated by the callers at least once a second:
the time loop calls back after each chunk (granchan.loop, about a quarter
second of wall time), batches after each point.
"""

from __future__ import annotations

from contextlib import contextmanager

from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn,
                           TextColumn, TimeElapsedColumn, TimeRemainingColumn)

from granchan.cli._app import console


def _bar(unit: str) -> Progress:
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn(f"{{task.fields[rate]}} {unit}/s"), TimeElapsedColumn(),
                    TextColumn("ETA"), TimeRemainingColumn(), console=console,
                    transient=True)


@contextmanager
def step_progress(name: str, show: bool, unit: str = "steps"):
    """Yield progress(done, total) for a bar of ``name``, or None when not shown."""
    if not (show and console.is_terminal):
        yield None
        return
    with _bar(unit) as bar:
        task = bar.add_task(name, total=None, rate="-")

        def progress(done: int, total: int) -> None:
            speed = bar.tasks[0].speed
            bar.update(task, completed=done, total=total,
                       rate=f"{speed:,.0f}" if speed else "-")

        yield progress



@contextmanager
def count_progress(name: str, show: bool, unit: str = "simulations"):
    """Yield progress(done) for a count with no known total (a fit's simulations): a
    spinner, the count, its rate and the elapsed time, redrawn 4 times a second by rich's
    own thread (so it moves while a batch runs); None when not shown."""
    if not (show and console.is_terminal):
        yield None
        return
    with Progress(SpinnerColumn(), TextColumn("[bold]{task.description}"),
                  TextColumn(f"{{task.completed:.0f}} {unit}"), TimeElapsedColumn(),
                  console=console, transient=True, refresh_per_second=4) as bar:
        task = bar.add_task(name, total=None)
        yield lambda done: bar.update(task, completed=done)
