"""``granchan run CONFIG``: simulate one experiment and write its run file."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from granchan.analysis import find_peaks
from granchan.cli._app import app, console, fail, friendly, out
from granchan.model.config import load_config
from granchan.io.runfile import write_run
from granchan.simulate import simulate


def run_experiment(config_path: Path, output: Path | None = None, overrides=(),
                   show_progress: bool = False):
    """Load, simulate and write; returns (config, result, path). Importable."""
    config = load_config(config_path, overrides)
    path = Path(output) if output is not None else config.output_path
    if show_progress:
        with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                      TextColumn("{task.percentage:>3.0f}%"), TimeRemainingColumn(),
                      console=console, transient=True) as bar:
            task = bar.add_task(config.name, total=1.0)
            result = simulate(config, progress=lambda s, n: bar.update(task, completed=s / n))
    else:
        result = simulate(config)
    write_run(path, config, result)
    return config, result, path


@app.command("run")
@friendly
def run_cli(
    config: Path = typer.Argument(..., help="TOML experiment config."),
    output: Path = typer.Option(None, "-o", "--output", help="Run file (default: output.path)."),
    set_: list[str] = typer.Option([], "--set", help="Override a key: section.key=value (TOML)."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="No progress bar or summary."),
    threads: int = typer.Option(None, "--threads", min=1, help="Threads of the force kernel "
                                "(solver.threads; the same numbers as 1 thread)."),
):
    """Simulate CONFIG and write an HDF5 run file."""
    if threads is not None:
        set_ = [*set_, f"solver.threads={threads}"]
    cfg, result, path = run_experiment(config, output, set_, show_progress=not quiet)
    if not result.complete:
        fail(f"{config}: run stopped: {result.message}; what was computed is in {path} "
             '(status "unstable")', 3)
    if quiet:
        return
    integrator = {"rk4": "RK4", "verlet": "velocity-Verlet"}[cfg.solver.integrator]
    table = Table(title=f"{cfg.name}: {result.steps} {integrator} steps of {result.dt:g} s")
    for header in ("sensor bead", "peak force [N]", "peak time [ms]"):
        table.add_column(escape(header), justify="right")  # "[ms]" would be read as markup
    if len(result.packing.sensors) and len(result.sensor_time):
        peak_force, peak_time = find_peaks(result.sensor_time, result.sensor_force)
        for bead, force, when in zip(result.packing.sensors, peak_force, peak_time):
            table.add_row(str(bead), f"{force:.2f}", f"{when * 1e3:.4f}")
    out.print(table)
    out.print(f"energy ledger closure error: {result.closure_error:.2e} of E0 = "
              f"{result.initial_energy:.4e} J")
    out.print(f"wrote {path}")
