"""VTK frames of a run: legacy ``.vtk`` files and a ParaView ``.pvd`` series of ``.vtp`` files.

Frame k of the export (saved state ``t``) is written twice, with the same
content: ``STEM_0000k.vtk`` (legacy PolyData, ASCII: ParaView, VisIt and
older tools group the numbered files as a series, without times) and
``STEM_0000k.vtp`` (XML PolyData, ASCII), which ``STEM.pvd`` lists with
each frame's time [s], so ParaView's time axis is the run's.

Points are the particles (z = 0), with point data radius, mass, omega,
angle, material and the velocity vector; each particle is a vertex cell.
With a run's contact frames (``output.contacts``), every bead-bead contact
of the frame is a line cell between the two centres, and the cell data
normal_force, tangential_force [N], overlap [m] and contact (1 on a line, 0
on a vertex) colour the force chains (granchan.io.contacts gives the signs).
"""

from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from granchan.io.atomic import write_text

CELL_FIELDS = ("normal_force", "tangential_force", "overlap")


def write_vtk_series(folder: Path, stem: str, run, frames, index, contacts=None) -> list[Path]:
    """Write every frame as .vtk and .vtp, and ``STEM.pvd``; returns the paths (.vtk first)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    legacy, xml, times = [], [], []
    for k, t in enumerate(frames):
        frame = _frame(run, t, index, contacts)
        legacy.append(write_text(folder / f"{stem}_{k:05d}.vtk", _legacy(run, t, frame)))
        xml.append(write_text(folder / f"{stem}_{k:05d}.vtp", _xml(frame)))
        times.append(float(run.time[t]))
    return legacy + xml + [_write_pvd(folder / f"{stem}.pvd", xml, times)]


def _frame(run, t: int, index, contacts) -> dict:
    """The arrays of one frame: points, point data, lines (L, 2) and cell data."""
    n = len(run.radius)
    lines = np.zeros((0, 2), np.int64)
    cell = {name: np.zeros(0) for name in CELL_FIELDS}
    if contacts is not None:
        rows = contacts.frame(t)
        lines = contacts.pair[rows]
        cell = {name: getattr(contacts, name)[rows] for name in CELL_FIELDS}
    points = np.column_stack([run.position[t], np.zeros(n)])
    velocity = np.column_stack([run.velocity[t], np.zeros(n)])
    point_data = {"radius": run.radius, "mass": run.mass, "omega": run.omega[t],
                  "angle": run.angle[t], "material": np.asarray(index, np.int64)}
    # cell order is vertices, then lines: vertex cells carry zeros
    cell_data = {name: np.concatenate([np.zeros(n), cell[name]]) for name in CELL_FIELDS}
    cell_data["contact"] = np.concatenate([np.zeros(n, np.int64),
                                           np.ones(len(lines), np.int64)])
    return dict(n=n, points=points, velocity=velocity, point_data=point_data, lines=lines,
                cell_data=cell_data)


def _number(value) -> str:
    return str(int(value)) if np.issubdtype(np.asarray(value).dtype, np.integer) else \
        f"{float(value):.17g}"


def _values(array) -> list[str]:
    return [_number(v) for v in np.asarray(array).ravel()]


def _legacy(run, t: int, frame: dict) -> str:
    n, lines = frame["n"], frame["lines"]
    out = ["# vtk DataFile Version 3.0",
           f"granchan {run.attrs.get('name', '')} t = {run.time[t]:.17g} s",
           "ASCII", "DATASET POLYDATA", f"POINTS {n} double"]
    out += [f"{x:.17g} {y:.17g} 0" for x, y, _ in frame["points"]]
    out.append(f"VERTICES {n} {2 * n}")
    out += [f"1 {p}" for p in range(n)]
    if len(lines):
        out.append(f"LINES {len(lines)} {3 * len(lines)}")
        out += [f"2 {i} {j}" for i, j in lines]
    out.append(f"POINT_DATA {n}")
    for name, values in frame["point_data"].items():
        kind = "int" if name == "material" else "double"
        out += [f"SCALARS {name} {kind} 1", "LOOKUP_TABLE default", *_values(values)]
    out.append("VECTORS velocity double")
    out += [f"{vx:.17g} {vy:.17g} 0" for vx, vy, _ in frame["velocity"]]
    if len(lines):
        out.append(f"CELL_DATA {n + len(lines)}")
        for name, values in frame["cell_data"].items():
            kind = "int" if name == "contact" else "double"
            out += [f"SCALARS {name} {kind} 1", "LOOKUP_TABLE default", *_values(values)]
    return "\n".join(out) + "\n"


def _array(parent, name, values, components=1):
    kind = "Int64" if np.issubdtype(np.asarray(values).dtype, np.integer) else "Float64"
    item = ET.SubElement(parent, "DataArray", type=kind, Name=name, format="ascii",
                         NumberOfComponents=str(components))
    item.text = " ".join(_values(values))


def _xml(frame: dict) -> str:
    n, lines = frame["n"], frame["lines"]
    root = ET.Element("VTKFile", type="PolyData", version="1.0", byte_order="LittleEndian")
    piece = ET.SubElement(ET.SubElement(root, "PolyData"), "Piece", NumberOfPoints=str(n),
                          NumberOfVerts=str(n), NumberOfLines=str(len(lines)),
                          NumberOfStrips="0", NumberOfPolys="0")
    _array(ET.SubElement(piece, "Points"), "position", frame["points"], 3)
    point_data = ET.SubElement(piece, "PointData", Scalars="radius", Vectors="velocity")
    for name, values in frame["point_data"].items():
        _array(point_data, name, values)
    _array(point_data, "velocity", frame["velocity"], 3)
    cell_data = ET.SubElement(piece, "CellData", Scalars="normal_force")
    for name, values in frame["cell_data"].items():
        _array(cell_data, name, values)
    verts = ET.SubElement(piece, "Verts")
    _array(verts, "connectivity", np.arange(n, dtype=np.int64))
    _array(verts, "offsets", np.arange(1, n + 1, dtype=np.int64))
    line_cells = ET.SubElement(piece, "Lines")
    _array(line_cells, "connectivity", np.asarray(lines, np.int64).ravel())
    _array(line_cells, "offsets", np.arange(2, 2 * len(lines) + 1, 2, dtype=np.int64))
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _write_pvd(path: Path, files: list[Path], times: list[float]) -> Path:
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ET.SubElement(root, "Collection")
    for file, time in zip(files, times):
        ET.SubElement(collection, "DataSet", timestep=repr(time), group="", part="0",
                      file=file.name)
    ET.indent(root)
    return write_text(path, '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode")
                      + "\n")
