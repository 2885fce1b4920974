"""``granchan sweep CONFIG --vary key=values ...``: many runs, one run file each, an index."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich import box
from rich.markup import escape
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)
from rich.table import Table

from granchan.cli._app import app, console, fail, friendly, out
from granchan.cli.notes import closure_warning, follower_notes
from granchan.cli.progress import simulated_text
from granchan.model.config import load_config, parse_override

if TYPE_CHECKING:
    from granchan.batch.sweep import SweepResult

# (granchan.batch.sweep, with HDF5 and the executors, is imported when the command runs)


def _percent(value) -> str:
    return "" if value is None else f"{100 * value:.2f}"


def _force(value) -> str:
    return "" if value is None else f"{value:.2f}"


def summary_table(result: SweepResult) -> Table:
    """The points with their peak forces and energy shares (at the last sample)."""
    from granchan.batch.sweep import show_value

    table = Table(title=f"{len(result.points)} points in {escape(str(result.directory))}",
                  caption="peak forces at the first and last sensor [N]; energy shares of E0 "
                          "at the last sample [%]",
                  box=box.SIMPLE_HEAD, padding=(0, 1), collapse_padding=True, pad_edge=False)
    table.add_column("point", justify="right")
    for key in result.keys:
        table.add_column(escape(key.rpartition(".")[2]), justify="right")
    table.add_column("status")
    for header in ("F_first", "F_last", "KE_rot", "D_n", "D_t", "D_c"):
        table.add_column(header, justify="right")
    for point in result.points:
        s = point.summary or {}
        table.add_row(str(point.index), *(escape(show_value(point.values[k])) for k in result.keys),
                      point.status, _force(s.get("peak_force_first")),
                      _force(s.get("peak_force_last")),
                      _percent(s.get("share_rotational_kinetic")),
                      _percent(s.get("share_normal_damping_loss")),
                      _percent(s.get("share_tangential_damping_loss")),
                      _percent(s.get("share_friction_loss")))
    return table


def sweep_notes(config: Path, vary, set_) -> list[str]:
    """:func:`~granchan.cli.notes.follower_notes` of a sweep, before it runs (a malformed
    --vary or --set raises its one-line error here, as the sweep would)."""
    from granchan.batch.sweep import parse_vary

    base = load_config(config, set_)  # in the order the sweep checks them
    varied = [parse_vary(item).key for item in vary]
    fixed = [parse_override(item)[0] for item in set_]
    text = config.read_text(encoding="utf-8")
    return (follower_notes(text, base, varied, option="--vary", kept=fixed)
            + follower_notes(text, base, fixed, kept=varied))


def sweep_closure_warning(result: SweepResult) -> str | None:
    """One line for the points whose energy ledger does not close (granchan.cli.notes)."""
    errors = {p.index: (p.summary or {}).get("closure_error") for p in result.points}
    bad = sorted((e, k) for k, e in errors.items() if closure_warning(e or 0.0))
    if not bad:
        return None
    worst, point = bad[-1]
    more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
    return f"warning: point {point}{more}: " + closure_warning(worst).removeprefix("warning: ")


@app.command("sweep", short_help="Run CONFIG over a parameter grid (resumable).")
@friendly
def sweep_cli(
    config: Path = typer.Argument(..., help="TOML experiment config (the base of every point)."),
    vary: list[str] = typer.Option([], "--vary", help="A swept key: section.key=v1,v2,... or "
                                   "section.key=lo:hi:n (n values, linspace). Repeatable."),
    zip_: bool = typer.Option(False, "--zip", help="Pair the --vary lists element by element "
                              "instead of taking their Cartesian product."),
    set_: list[str] = typer.Option([], "--set", help="Override a key for every point: "
                                   "section.key=value (TOML)."),
    output: Path = typer.Option(None, "-o", "--output", help="Folder for the run files and "
                                "index.csv (default runs/<config name>-sweep)."),
    workers: int = typer.Option(None, "--workers", help="Local worker processes (default: all "
                                "cores; 1: in this process)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Address of a Dask scheduler "
                                  "(tcp://host:8786) to run the points on instead."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="No progress bar or summary."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace point files that hold "
                                   "runs of another config (default: refuse)."),
):
    """Run CONFIG at every point of a parameter grid; resumable (finished points are kept).

    Exit code: 0 if every point completed, else 2 (a point had an invalid value),
    3 (a run went unstable) or 1 (a task failed otherwise); 130 on Ctrl-C, 143 on
    SIGTERM (both keep the finished points and resume when rerun).
    """
    from granchan.batch.sweep import SweepInterrupted, run_sweep

    if not quiet:
        for line in sweep_notes(config, vary, set_):
            console.print(line, soft_wrap=True, highlight=False, markup=False)
    columns = (TextColumn("[bold]sweep[/]"), BarColumn(), MofNCompleteColumn(),
               TextColumn("points"), TextColumn("{task.fields[simulated]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True, disable=quiet) as bar:
        task = bar.add_task("points", total=None, simulated="")

        def advance(point, done, total):
            bar.update(task, completed=done, total=total)
            if point.status == "failed":
                console.print(f"[yellow]failed:[/] {escape(point.message)}", highlight=False,
                              soft_wrap=True)
            elif point.status == "unstable":
                console.print(f"[yellow]unstable:[/] point {point.index}: "
                              f"{escape(point.message)}", highlight=False, soft_wrap=True)

        def start(done, total):  # the total from the plan: no "0/?" while a batch runs
            bar.update(task, completed=done, total=total)

        def running(done, total):  # running batches (local workers too): points by steps
            bar.update(task, completed=done, total=total)

        def clock(seconds, total):  # the points' simulated time, summed over the points
            bar.update(task, simulated=simulated_text(seconds, total))

        def note(line):  # which points run one by one, and why (not silently; -q: quiet)
            if not quiet:
                console.print(escape(line), highlight=False, soft_wrap=True)

        try:
            result = run_sweep(config, vary, zip_=zip_, overrides=set_, output_dir=output,
                               workers=workers, scheduler=scheduler, progress=advance,
                               overwrite=overwrite, notify=note, on_plan=start,
                               partial=running, simulated=clock)
        except SweepInterrupted as stop:
            from granchan.io.checkpoint import BatchCheckpoints

            finished = sum(p.status != "interrupted" for p in stop.result.points)
            what, code = ("terminated (SIGTERM)", 143) if stop.terminated else ("interrupted", 130)
            held = len(BatchCheckpoints(stop.result.directory).held())
            kept = f", {held} running batch{'es' if held > 1 else ''} checkpointed" if held else ""
            fail(f"{what}: {finished} of {len(stop.result.points)} points done{kept}, index in "
                 f"{stop.result.index_path}; run the same command again to resume", code)
    if not quiet:
        out.print(summary_table(result))
        counts = {s: result.count(s) for s in ("complete", "resumed", "unstable", "failed")}
        out.print(", ".join(f"{n} {s}" for s, n in counts.items())
                  + f"; index: {result.index_path}")
        warning = sweep_closure_warning(result)
        if warning:
            console.print(warning, soft_wrap=True, highlight=False, markup=False)
    if result.exit_code:
        missing = sum(not point.ok for point in result.points)
        fail(f"{config}: {missing} of {len(result.points)} points did not complete (see "
             f"{result.index_path})", result.exit_code)
