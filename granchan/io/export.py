"""Run file -> the formats DEM tools read: XDMF (ParaView), LAMMPS dump (OVITO), CSV, VTK.

- ``xdmf``: ``RUN.xdmf`` beside ``RUN.h5``, a light XML description of the
  datasets already in the run file (nothing is copied): a temporal collection
  of one Polyvertex grid per saved state, each point a particle, with
  2D positions (GeometryType "XY", z = 0) and the point attributes radius,
  mass, material (index into the /particles material_names attribute),
  velocity_x, velocity_y, omega (the spin about z) and angle. ParaView opens
  it with File > Open (either XDMF reader); a velocity vector is
  ``velocity_x*iHat + velocity_y*jHat`` in a Calculator, and "Point Gaussian"
  with "Scale by array" = radius draws the beads to size. :func:`write_xdmf`
  is what ``write_run`` calls after each run.
- ``lammps-dump``: one text file of frames in LAMMPS's dump format, columns
  ``id type x y z vx vy vz radius omegaz mass`` (type = material index + 1),
  which OVITO reads with radius, angular velocity and mass mapped.
- ``csv``: one row per particle and saved state: ``time, particle, material,
  x, y, vx, vy, angle, omega, radius, mass`` (SI units).
- ``vtk``: binary XML PolyData files, one per saved state,
  ``STEM_00000.vtp`` ..., the walls in ``STEM_walls.vtp``, and ``STEM.pvd``,
  a ParaView collection that gives each frame its time (:mod:`granchan.io.vtk`).

Force networks: a run made with ``output.contacts = true`` (/contacts,
:mod:`granchan.io.contacts`) adds its contacts to the ``vtk`` frames as line
cells between the two beads' centres (force chains), with the cell data
normal_force, tangential_force [N] and overlap [m] (0 on the particles'
vertex cells; ``contact`` is 1 on a line, 0 on a vertex), and the
``lammps-dump`` export writes ``STEM.contacts.dump`` beside the dump: the
same frames in LAMMPS's ``dump local`` layout, ``ITEM: ENTRIES index id1 id2
fn ft overlap`` (ids as in the atom dump), which OVITO loads as bonds.

3D runs (positions (T, N, 3)): xdmf with GeometryType "XYZ", vector velocity
and omega, the orientation quaternion as orientation_w .. orientation_z and
the walls as quads (:mod:`granchan.io.xdmf`); ``lammps-dump`` columns ``id
type x y z vx vy vz radius omegax omegay omegaz mass quatw quati quatj
quatk`` (OVITO's Orientation); ``csv`` :data:`CSV3_COLUMNS`; ``vtk`` 3D
points, omega (3) and orientation (4) arrays, walls as quads
(:mod:`granchan.io.vtk`). :func:`export_trajectory` writes a Run in memory.

Units are SI throughout: m, m/s, rad, rad/s, kg; time in s (LAMMPS TIMESTEP is
the RK4 step number).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from granchan.errors import ConfigError
from granchan.io import EXPORT_FORMATS
from granchan.io.atomic import atomic_path
from granchan.io.runfile import Run, read_run
from granchan.io.xdmf import write_xdmf

FORMATS = EXPORT_FORMATS


def export_run(run_path: str | Path, fmt: str, output: str | Path | None = None,
               every: int = 1) -> list[Path]:
    """Write the run file's trajectory in ``fmt`` (one of FORMATS); returns the files written.

    output: the file (xdmf, lammps-dump, csv) or folder (vtk) to write; by
    default beside the run file (RUN.xdmf, RUN.dump, RUN.csv, RUN-vtk/).
    every: keep every ``every``-th saved state (not for xdmf).
    """
    if fmt not in FORMATS:
        options = ", ".join(f'"{f}"' for f in FORMATS)
        raise ConfigError(f"--format: expected one of {options}, got \"{fmt}\"")
    if every < 1:
        raise ConfigError(f"--every: expected a whole number >= 1, got {every}")
    run_path = Path(run_path)
    if fmt == "xdmf":
        return [write_xdmf(run_path, output)]
    run = read_run(run_path)
    if fmt == "vtk":
        output = Path(output) if output is not None else run_path.with_name(
            f"{run_path.stem}-vtk")
    else:
        suffix = {"lammps-dump": ".dump", "csv": ".csv"}[fmt]
        output = Path(output) if output is not None else run_path.with_suffix(suffix)
    return export_trajectory(run, fmt, output, every, stem=run_path.stem)


def export_trajectory(run: Run, fmt: str, output: str | Path, every: int = 1,
                      stem: str | None = None) -> list[Path]:
    """Write a run (in memory or read) as ``fmt`` ("lammps-dump", "csv" or "vtk") at
    ``output`` (the file, or the folder for vtk, whose files are named ``stem``, by
    default the folder's name); returns the files written. 2D and 3D runs alike."""
    if fmt not in FORMATS or fmt == "xdmf":
        options = ", ".join(f'"{f}"' for f in FORMATS if f != "xdmf")
        raise ConfigError(f"format: expected one of {options}, got \"{fmt}\" (xdmf describes "
                          "a run file: export_run)")
    frames = range(0, len(run.time), every)
    names, index = _materials(run)
    contacts = run.contacts
    if fmt == "vtk":
        from granchan.io.vtk import write_vtk_series

        folder = Path(output)
        return write_vtk_series(folder, stem or folder.name, run, frames, index, contacts)
    path = Path(output)
    writer = _write_lammps if fmt == "lammps-dump" else _write_csv
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as out:
        writer(out, run, frames, index, names)
    if fmt == "lammps-dump" and contacts is not None:
        local = path.with_name(f"{path.stem}.contacts.dump")
        with atomic_path(local) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as out:
            _write_lammps_local(out, run, frames, contacts)
        return [path, local]
    return [path]


def _materials(run: Run) -> tuple[tuple, np.ndarray]:
    """(material names, (N,) index) of the run's particles; all "default" for older files."""
    packing = run.packing
    if packing.material_index is not None:
        return tuple(packing.material_names), np.asarray(packing.material_index)
    return ("default",), np.zeros(packing.size, np.int64)


# --------------------------------------------------------------------------
# Text formats
# --------------------------------------------------------------------------
def _box_bounds(out, pos, reach) -> None:
    """The dump's BOX BOUNDS: the particles' extent plus ``reach``; z = +-reach in 2D."""
    low, high = pos.min(axis=0) - reach, pos.max(axis=0) + reach
    out.write("ITEM: BOX BOUNDS ff ff ff\n")
    out.write(f"{low[0]:.17g} {high[0]:.17g}\n{low[1]:.17g} {high[1]:.17g}\n")
    if len(low) == 3:
        out.write(f"{low[2]:.17g} {high[2]:.17g}\n")
    else:
        out.write(f"{-reach:.17g} {reach:.17g}\n")


def _write_lammps(out, run, frames, index, names) -> None:
    if run.position.shape[-1] == 3:
        return _write_lammps3(out, run, frames, index)
    dt = float(run.attrs.get("dt", 0.0)) or 1.0
    n = len(run.radius)
    reach = float(run.radius.max())
    ids = np.arange(1, n + 1)
    for t in frames:
        pos, vel = run.position[t], run.velocity[t]
        low, high = pos.min(axis=0) - reach, pos.max(axis=0) + reach
        out.write(f"ITEM: TIMESTEP\n{int(round(run.time[t] / dt))}\n")
        out.write(f"ITEM: NUMBER OF ATOMS\n{n}\n")
        out.write("ITEM: BOX BOUNDS ff ff ff\n")
        out.write(f"{low[0]:.17g} {high[0]:.17g}\n{low[1]:.17g} {high[1]:.17g}\n")
        out.write(f"{-reach:.17g} {reach:.17g}\n")
        out.write("ITEM: ATOMS id type x y z vx vy vz radius omegaz mass\n")
        table = np.column_stack([ids, index + 1, pos[:, 0], pos[:, 1], np.zeros(n), vel[:, 0],
                                 vel[:, 1], np.zeros(n), run.radius, run.omega[t], run.mass])
        np.savetxt(out, table, fmt=["%d", "%d"] + ["%.17g"] * 9)


def _write_lammps3(out, run, frames, index) -> None:
    """A 3D run's frames: 3-vector spin and, when the run has it, the orientation
    quaternion (quatw quati quatj quatk, OVITO's Orientation)."""
    dt = float(run.attrs.get("dt", 0.0)) or 1.0
    n = len(run.radius)
    reach = float(run.radius.max())
    ids = np.arange(1, n + 1)
    orientation = run.orientation if run.orientation is not None and len(run.orientation) \
        else None
    columns = "id type x y z vx vy vz radius omegax omegay omegaz mass"
    if orientation is not None:
        columns += " quatw quati quatj quatk"
    for t in frames:
        pos = run.position[t]
        out.write(f"ITEM: TIMESTEP\n{int(round(run.time[t] / dt))}\n")
        out.write(f"ITEM: NUMBER OF ATOMS\n{n}\n")
        _box_bounds(out, pos, reach)
        out.write(f"ITEM: ATOMS {columns}\n")
        parts = [ids, index + 1, pos, run.velocity[t], run.radius, run.omega[t], run.mass]
        if orientation is not None:
            parts.append(orientation[t])
        table = np.column_stack(parts)
        np.savetxt(out, table, fmt=["%d", "%d"] + ["%.17g"] * (table.shape[1] - 2))


def _write_lammps_local(out, run, frames, contacts) -> None:
    """The contact lists of ``frames`` in LAMMPS's ``dump local`` layout."""
    dt = float(run.attrs.get("dt", 0.0)) or 1.0
    reach = float(run.radius.max())
    for t in frames:
        rows = contacts.frame(t)
        count = rows.stop - rows.start
        out.write(f"ITEM: TIMESTEP\n{int(round(run.time[t] / dt))}\n")
        out.write(f"ITEM: NUMBER OF ENTRIES\n{count}\n")
        _box_bounds(out, run.position[t], reach)
        out.write("ITEM: ENTRIES index id1 id2 fn ft overlap\n")
        pair = contacts.pair[rows]
        table = np.column_stack([np.arange(1, count + 1), pair[:, 0] + 1, pair[:, 1] + 1,
                                 contacts.normal_force[rows], contacts.tangential_force[rows],
                                 contacts.overlap[rows]])
        np.savetxt(out, table, fmt=["%d", "%d", "%d"] + ["%.17g"] * 3)


def _write_csv(out, run, frames, index, names) -> None:
    if run.position.shape[-1] == 3:
        return _write_csv3(out, run, frames, index, names)
    out.write("time,particle,material,x,y,vx,vy,angle,omega,radius,mass\n")
    n = len(run.radius)
    material = np.array(names, dtype=object)[index]
    for t in frames:
        pos, vel = run.position[t], run.velocity[t]
        for p in range(n):
            out.write(f"{run.time[t]:.17g},{p},{material[p]},{pos[p, 0]:.17g},{pos[p, 1]:.17g},"
                      f"{vel[p, 0]:.17g},{vel[p, 1]:.17g},{run.angle[t, p]:.17g},"
                      f"{run.omega[t, p]:.17g},{run.radius[p]:.17g},{run.mass[p]:.17g}\n")


CSV3_COLUMNS = ("time", "particle", "material", "x", "y", "z", "vx", "vy", "vz", "angle",
                "omega_x", "omega_y", "omega_z", "orientation_w", "orientation_x",
                "orientation_y", "orientation_z", "radius", "mass")


def _write_csv3(out, run, frames, index, names) -> None:
    """A 3D run's rows: 3-vectors and the orientation quaternion (NaN when not saved)."""
    out.write(",".join(CSV3_COLUMNS) + "\n")
    n = len(run.radius)
    material = np.array(names, dtype=object)[index]
    orientation = run.orientation if run.orientation is not None and len(run.orientation) \
        else np.full((len(run.time), n, 4), np.nan)
    angle = run.angle if len(run.angle) else np.full((len(run.time), n), np.nan)
    for t in frames:
        table = np.column_stack([run.position[t], run.velocity[t], angle[t], run.omega[t],
                                 orientation[t], run.radius, run.mass])
        for p in range(n):
            values = ",".join(f"{v:.17g}" for v in table[p])
            out.write(f"{run.time[t]:.17g},{p},{material[p]},{values}\n")
