"""Past one machine: an experiment as a LAMMPS deck, run with the LAMMPS found, read back.

``export_deck(config, folder)`` writes ``in.granchan`` and ``data.granchan``
(granchan.io.lammps_deck: granchan's model as LAMMPS coefficients) and
``config.toml`` (the resolved config, so the output can be read back later);
``run_deck(folder, ranks)`` runs ``lmp`` (``mpirun -np N lmp`` for N > 1) in
the folder; ``read_lammps_output(config, folder)`` turns the dumps
(granchan.io.lammps_dumps) into a :class:`~granchan.io.runfile.Run`, written as a granchan run file
with root attribute ``engine = "lammps"`` by :func:`lammps_experiment`.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granchan.errors import GranchanError, InputError
from granchan.io import lammps_deck as deck
from granchan.io.atomic import write_text
from granchan.io.lammps_dumps import read_energy, read_sensor_forces, read_states
from granchan.io.runfile import Run, write_run
from granchan.kernels.dem import ENERGY_TERMS
from granchan.model.config import Config
from granchan.model.geometry import Packing, build_packing
from granchan.model.precompress import precompress

CONFIG_FILE = "config.toml"
LOG_FILE = "log.lammps"
RUN_FILE = "lammps.h5"


class LammpsError(GranchanError, RuntimeError):
    """LAMMPS is missing or its run failed."""

    exit_code = 3


@dataclass(frozen=True)
class Deck:
    """What export_deck wrote: the folder, its input script and the packing it describes."""

    folder: Path
    script: Path
    data: Path
    packing: Packing
    notes: tuple[str, ...]


def packing_of(config: Config) -> Packing:
    """The packing granchan would simulate (precompressed when the config says so)."""
    return precompress(build_packing(config), config)


def export_deck(config: Config, folder: str | Path, packing: Packing | None = None) -> Deck:
    """Write the LAMMPS deck of ``config`` into ``folder``; returns what was written.

    packing: the one to write (default :func:`packing_of` the config); 2D or 3D
    (geometry.dimension), as its positions' shape says.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    packing = packing if packing is not None else packing_of(config)
    types, materials = deck.material_types(packing)
    box = deck.simulation_box(packing, config)
    data = deck.write_data(folder / deck.DATA, packing, types, len(materials), box)
    script = write_text(folder / deck.DECK, deck.deck_text(config, packing, types, materials))
    write_text(folder / CONFIG_FILE, config.toml)
    return Deck(folder, script, data, packing, tuple(deck.model_differences(config, packing)))


def find_lammps() -> str:
    """Path of the LAMMPS executable: $GRANCHAN_LMP, else ``lmp`` on PATH."""
    name = os.environ.get("GRANCHAN_LMP", "lmp")
    found = shutil.which(name)
    if found is None:
        raise LammpsError(f"LAMMPS not found: no {name!r} on PATH (Debian: apt-get install "
                          "lammps; or set GRANCHAN_LMP)")
    return found


def lammps_version(executable: str | None = None) -> str:
    """The version line LAMMPS prints (e.g. '29 Sep 2021 - Update 2')."""
    text = subprocess.run([executable or find_lammps(), "-h"], capture_output=True, text=True,
                          timeout=60).stdout
    match = re.search(r"Large-scale Atomic/Molecular Massively Parallel Simulator - (.+)", text)
    return match.group(1).strip() if match else "unknown"


def mpi_command(ranks: int) -> tuple[list[str], dict]:
    """The launcher prefix and environment for ``ranks`` MPI ranks (none for 1)."""
    if ranks <= 1:
        return [], {}
    launcher = shutil.which("mpirun") or shutil.which("mpiexec")
    if launcher is None:
        raise LammpsError(f"--np {ranks}: no mpirun or mpiexec on PATH")
    # Open MPI refuses root and more ranks than cores unless told; harmless elsewhere
    env = {"OMPI_MCA_rmaps_base_oversubscribe": "1"}
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    return [launcher, "-np", str(ranks)], env


def run_deck(folder: str | Path, ranks: int = 1, timeout: float | None = None) -> float:
    """Run ``in.granchan`` in ``folder`` with LAMMPS on ``ranks`` MPI ranks; returns the
    loop time LAMMPS reports [s]. LammpsError (one line, the log's last error) on failure."""
    folder = Path(folder)
    prefix, env = mpi_command(ranks)
    for stale in (deck.SENSOR_DUMP, deck.SENSING_DUMP, deck.STATE_DUMP, deck.ENERGY_FILE,
                  RUN_FILE, LOG_FILE):  # never read a previous run's output as this one's
        (folder / stale).unlink(missing_ok=True)
    command = prefix + [find_lammps(), "-in", deck.DECK, "-log", LOG_FILE, "-screen", "none",
                        "-nocite"]
    try:
        done = subprocess.run(command, cwd=folder, capture_output=True, text=True,
                              env={**os.environ, **env}, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise LammpsError(f"{folder}: LAMMPS ran past {timeout:g} s") from None
    log = (folder / LOG_FILE).read_text() if (folder / LOG_FILE).exists() else ""
    if done.returncode != 0:
        errors = [line for line in (log + done.stdout + done.stderr).splitlines()
                  if "ERROR" in line]
        reason = errors[-1].strip() if errors else f"exit status {done.returncode}"
        raise LammpsError(f"{folder / deck.DECK}: LAMMPS failed: {reason} "
                          f"(see {folder / LOG_FILE})")
    match = re.search(r"Loop time of ([0-9.eE+-]+) on", log)
    return float(match.group(1)) if match else float("nan")


def read_lammps_output(config: Config, folder: str | Path,
                       packing: Packing | None = None) -> Run:
    """The Run of a finished LAMMPS run of ``config``'s deck in ``folder``."""
    folder = Path(folder)
    packing = packing if packing is not None else packing_of(config)
    solver = config.solver
    total = int(round(solver.duration / solver.dt))
    sample_steps = np.arange(0, total + 1, solver.sensor_every)
    state_steps = np.arange(0, total + 1, solver.output_every)
    if len(packing.sensors):
        sensor_force = read_sensor_forces(folder / deck.SENSOR_DUMP, packing, sample_steps,
                                          deck.dashpot_table(config, packing),
                                          folder / deck.SENSING_DUMP)
    else:
        sensor_force = np.zeros((len(sample_steps), 0))
    dimension = packing.dimension
    position, velocity, omega = read_states(folder / deck.STATE_DUMP, packing.size, state_steps,
                                            dimension)
    kinetic, rotation = read_energy(folder / deck.ENERGY_FILE, sample_steps, packing)
    energy = {term: np.full(len(sample_steps), np.nan) for term in ENERGY_TERMS}
    energy["translational_kinetic"], energy["rotational_kinetic"] = kinetic, rotation
    # E0 is all kinetic when the packing starts barely touching; LAMMPS gives no PE
    initial = kinetic[0] + rotation[0] if packing.static_load == 0.0 else float("nan")
    return Run(
        config=config, packing=packing, dt=solver.dt, duration=total * solver.dt, steps=total,
        time=state_steps * solver.dt, position=position, velocity=velocity,
        angle=np.full(position.shape[:2], np.nan), omega=omega,
        # LAMMPS's spheres carry no orientation
        orientation=np.full((*position.shape[:2], 4), np.nan) if dimension == 3 else None,
        sensor_time=sample_steps * solver.dt, sensor_force=sensor_force, energy=energy,
        initial_energy=float(initial),
        extras={"integrator": "verlet", "threads": 1})


def lammps_experiment(config: Config, folder: str | Path, *, run: bool = False,
                      ranks: int = 1, timeout: float | None = None,
                      packing: Packing | None = None):
    """Export the deck (of ``packing``, default the config's); with ``run``, run it and
    write ``folder/lammps.h5``.

    Returns (deck, run-file path or None, LAMMPS loop time [s] or None).
    """
    if ranks < 1:
        raise InputError(f"--np: expected a number of MPI ranks >= 1, got {ranks}")
    written = export_deck(config, folder, packing)
    if not run:
        return written, None, None
    executable = find_lammps()
    loop_time = run_deck(written.folder, ranks, timeout)
    result = read_lammps_output(config, written.folder, written.packing)
    attrs = {"engine": "lammps", "lammps_version": lammps_version(executable),
             "mpi_ranks": ranks, "lammps_loop_time": loop_time,
             "model_differences": "\n".join(written.notes)}
    path = write_run(written.folder / RUN_FILE, config, result, extra_attrs=attrs)
    return written, path, loop_time
