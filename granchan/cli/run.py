"""``granchan run CONFIG``: simulate one experiment, streamed into its run file."""

from __future__ import annotations

import shlex
import time
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.markup import escape
from rich.table import Table

from granchan.cli._app import app, console, fail, friendly, out
from granchan.cli.notes import closure_warning, follower_notes
from granchan.cli.progress import step_progress
from granchan.model.config import load_config, parse_override

if TYPE_CHECKING:
    import numpy as np

# (the simulation, HDF5 and analysis modules are imported inside the functions that use
# them, so that `granchan --help` and the other commands start without them)

DIGEST_SENSORS = 20  # more sensors than this: a digest (first, every k-th, last reached)


def run_experiment(config_path: Path, output: Path | None = None, overrides=(),
                   show_progress: bool = False, resume: bool = False, overwrite: bool = True):
    """Load, simulate into the run file, return (config, run read back without states, path).

    overwrite=False: refuse, before running, to replace a file at the output path that
    holds a run of another resolved config (``granchan run`` without ``--overwrite``)."""
    from granchan.io.compare import refuse_replacing, replacing_problem
    from granchan.simulation import threads_note
    from granchan.streamed import run_to_file

    config = load_config(config_path, overrides)
    path = Path(output) if output is not None else config.output_path
    given = ([f"{k}={v}" for k, v in overrides.items()] if isinstance(overrides, dict)
             else list(overrides))
    again = shlex.join(["granchan", "run", str(config_path),
                        *(a for o in given for a in ("--set", o)), "-o", str(path), "--resume",
                        *(["--overwrite"] if overwrite and replacing_problem(path, config)
                          else [])])
    if not overwrite:
        refuse_replacing(path, config)  # (before the kernels compile)
    if show_progress:
        note = threads_note(config)
        if note:
            console.print(note, soft_wrap=True)
        for line in follower_notes(config_path.read_text(encoding="utf-8"),
                                   load_config(config_path), _given_keys(overrides)):
            console.print(line, soft_wrap=True, highlight=False, markup=False)
        compile_kernels(config.solver.integrator, config.geometry.dimension)
    with step_progress(config.name, show_progress) as progress:
        result = run_to_file(config, path, resume=resume, progress=progress, command=again,
                             overwrite=overwrite)
    return config, result, path


def _given_keys(overrides) -> list[str]:
    """The dotted keys of ``--set`` items or of an overrides mapping."""
    if isinstance(overrides, dict):
        return list(overrides)
    return [parse_override(item)[0] for item in overrides]


def compile_kernels(integrator: str, dimension: int = 2) -> None:
    """Compile the time loop of ``integrator`` now, with one line that says so, when it is not
    in Numba's cache yet (the first run after an install or a kernel change)."""
    from granchan import simulation

    if not simulation.kernels_cold(integrator, dimension):
        return
    from granchan.batch.sweep import warm_up

    console.print("compiling the simulation kernels, first run only...", end="", soft_wrap=True)
    began = time.perf_counter()
    warm_up(integrator, dimension=dimension)
    console.print(f" {time.perf_counter() - began:.0f} s")


@app.command("run")
@friendly
def run_cli(
    config: Path = typer.Argument(..., help="TOML experiment config."),
    output: Path = typer.Option(None, "-o", "--output", help="Run file (default: output.path)."),
    set_: list[str] = typer.Option([], "--set", help="Override a key: section.key=value (TOML)."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="No progress bar or summary."),
    threads: int = typer.Option(None, "--threads", min=1, help="solver.threads: batches "
                                "run at once in sweeps; a single run uses one thread."),
    resume: bool = typer.Option(False, "--resume", help="Continue from the run's last "
                                "checkpoint (Ctrl-C or solver.checkpoint_every)."),
    all_sensors: bool = typer.Option(False, "--all-sensors", help="Summarise every sensor "
                                     f"(default: a digest beyond {DIGEST_SENSORS})."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the output file even "
                                   "if it holds a run of another config (default: refuse)."),
):
    """Simulate CONFIG and write an HDF5 run file."""
    if threads is not None:
        set_ = [*set_, f"solver.threads={threads}"]
    cfg, result, path = run_experiment(config, output, set_, show_progress=not quiet,
                                       resume=resume, overwrite=overwrite)
    if not result.complete:
        fail(f"{config}: run stopped: {result.message}; what was computed is in {path} "
             '(status "unstable")', 3)
    if quiet:
        return
    integrator = {"rk4": "RK4", "verlet": "velocity-Verlet"}[cfg.solver.integrator]
    out.print(sensor_summary(result, f"{cfg.name}: {result.steps} {integrator} steps of "
                                     f"{result.dt:g} s", all_sensors))
    if set_:
        from granchan.io.compare import show_value

        out.print("overrides: " + ", ".join(f"{key} = {show_value(value)}" for key, value
                                            in (parse_override(item) for item in set_)),
                  highlight=False, markup=False)
    out.print(f"energy ledger closure error: {result.closure_error:.2e} of E0 = "
              f"{result.initial_energy:.4e} J")
    warning = closure_warning(result.closure_error, result.dt)
    if warning:
        console.print(warning, soft_wrap=True, highlight=False, markup=False)
    out.print(f"wrote {path}")


def sensor_rows(resolved: np.ndarray, everything: bool) -> np.ndarray:
    """Which sensors a summary lists: all, or the first, every k-th and the last reached."""
    import numpy as np

    count = len(resolved)
    if everything or count <= DIGEST_SENSORS:
        return np.arange(count)
    step = -(-count // (DIGEST_SENSORS - 2))
    picked = set(range(0, count, step)) | {count - 1}
    reached = np.flatnonzero(resolved)
    if len(reached):
        picked.add(int(reached[-1]))
    return np.array(sorted(picked))


def sensor_summary(result, title: str, everything: bool = False) -> Table:
    """The peak table of a run; a sensor whose peak is not resolved (its maximum at the
    end of the record, or no wave yet) is marked, as ``granchan waves`` does."""
    from granchan.analysis.waves import wave_table

    table = Table(title=title)
    for header in ("sensor bead", "peak force [N]", "peak time [ms]"):
        table.add_column(escape(header), justify="right")  # "[ms]" would be read as markup
    if not len(result.packing.sensors) or not len(result.sensor_time):
        return table
    waves = wave_table(result)
    rows = sensor_rows(waves.resolved, everything)
    for k in rows:
        edge = "" if waves.resolved[k] else " *"
        table.add_row(str(waves.bead[k]), f"{waves.peak_force[k]:.2f}{edge}",
                      f"{waves.peak_time[k] * 1e3:.4f}{edge}")
    notes = []
    if len(rows) < len(waves.bead):
        notes.append(f"{len(rows)} of {len(waves.bead)} sensors (first, every "
                     f"{rows[1] - rows[0]}th, last reached); --all-sensors lists all")
    if not waves.resolved.all():
        notes.append(f"* not resolved ({int((~waves.resolved).sum())} sensors): the wave had "
                     "not reached it, or its maximum is at the end of the record")
    table.caption = "\n".join(notes) or None
    return table
