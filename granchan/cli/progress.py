"""Live progress of long commands: steps/s (or items/s) and ETA, on stderr.

Off when the user asks for quiet output or when stderr is not a terminal
(a log file gets no bar). Updated by the callers at least once a second:
the time loop calls back after each chunk (granchan.loop, about a quarter
second of wall time), batches after each point.
"""

from __future__ import annotations

from contextlib import contextmanager

from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn,
                           SpinnerColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn)
from rich.text import Text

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


class _OfTotal(ProgressColumn):
    """``N unit`` while the total is unknown, ``N/TOTAL unit  ETA h:mm:ss`` once known."""

    def __init__(self, unit: str):
        super().__init__()
        self.unit = unit
        self.remaining = TimeRemainingColumn()

    def render(self, task) -> Text:
        if task.total is None:
            return Text(f"{task.completed:.0f} {self.unit}")
        eta = self.remaining.render(task).plain
        return Text(f"{task.completed:.0f}/{task.total:.0f} {self.unit}  ETA {eta}")


@contextmanager
def count_progress(name: str, show: bool, unit: str = "simulations"):
    """Yield progress(done, total=None) for a count: a spinner, the count, the elapsed
    time and, where the caller knows the total (a posterior's walkers x steps), the total
    and an ETA; redrawn 4 times a second by rich's own thread (so it moves while a batch
    runs); None when not shown. A call with a new description (``phase=``) renames the
    bar, e.g. from the fit to its posterior."""
    if not (show and console.is_terminal):
        yield None
        return
    with Progress(SpinnerColumn(), TextColumn("[bold]{task.description}"), _OfTotal(unit),
                  TimeElapsedColumn(), console=console, transient=True,
                  refresh_per_second=4) as bar:
        task = bar.add_task(name, total=None)

        def progress(done: int, total: int | None = None, phase: str | None = None) -> None:
            if phase is not None and bar.tasks[0].description != phase:
                bar.reset(task, description=phase, total=total)
            bar.update(task, completed=done, total=total)

        yield progress


def simulated_text(seconds: float, total: float) -> str:
    """``simulated 12.5/50 ms``: a batch's (or sweep's) simulated time of its total, in
    ms below 10 s of it, else in s."""
    scale, unit = (1e3, "ms") if total < 10.0 else (1.0, "s")
    return f"simulated {seconds * scale:.3g}/{total * scale:.3g} {unit}"
