"""VTK frames of a run: a ParaView ``.pvd`` series of binary XML PolyData ``.vtp`` files.

One format, binary: frame k of the export (saved state ``t``) is
``STEM_0000k.vtp``, XML PolyData whose arrays are base64-encoded raw bytes
(``format="binary"``, a UInt64 byte count before each array, little-endian),
which ParaView, VisIt and the ``vtk`` Python package read. ``STEM.pvd``
lists the frames with each frame's time [s], so ParaView's time axis is the
run's, and the walls as a second part at every time.

Points are the particles (z = 0 in 2D), with point data radius, mass, omega
(the spin about z in 2D, the 3-vector in 3D), angle, material, in 3D the
orientation quaternion (4 components, w x y z), and the velocity vector;
each particle is a vertex cell.
With a run's contact frames (``output.contacts``), every bead-bead contact
of the frame is a line cell between the two centres, and the cell data
normal_force, tangential_force [N], overlap [m] and contact (1 on a line, 0
on a vertex) colour the force chains (granchan.io.contacts gives the signs).

Walls (``STEM_walls.vtp``, written once: granchan's walls do not move) are
the packing's planes, each drawn as a line segment (2D) or a quad (3D)
spanning the particles' extent along it over the whole run plus a diameter
either side, with the cell data wall (its index), normal (the unit normal
into the domain) and passes_striker (1 for a wall the striker does not
touch).
"""

from __future__ import annotations

import base64
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from granchan.io.atomic import write_text

CELL_FIELDS = ("normal_force", "tangential_force", "overlap")
HEADER = np.dtype("<u8")  # header_type="UInt64": the byte count before each binary array


def write_vtk_series(folder: Path, stem: str, run, frames, index, contacts=None) -> list[Path]:
    """Write every frame as binary .vtp, the walls as ``STEM_walls.vtp`` (when the packing
    has walls) and ``STEM.pvd``; returns the paths, frames first and the .pvd last."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files, times = [], []
    for k, t in enumerate(frames):
        frame = _frame(run, t, index, contacts)
        files.append(write_text(folder / f"{stem}_{k:05d}.vtp", _xml(frame)))
        times.append(float(run.time[t]))
    walls = wall_segments(run)
    written = list(files)
    wall_file = None
    if len(walls["points"]):
        wall_file = write_text(folder / f"{stem}_walls.vtp", _walls_xml(walls))
        written.append(wall_file)
    return written + [_write_pvd(folder / f"{stem}.pvd", files, times, wall_file)]


def _frame(run, t: int, index, contacts) -> dict:
    """The arrays of one frame: points, point data, lines (L, 2) and cell data."""
    n = len(run.radius)
    lines = np.zeros((0, 2), np.int64)
    cell = {name: np.zeros(0) for name in CELL_FIELDS}
    if contacts is not None:
        rows = contacts.frame(t)
        lines = contacts.pair[rows]
        cell = {name: getattr(contacts, name)[rows] for name in CELL_FIELDS}
    if run.position.shape[-1] == 3:
        points, velocity = run.position[t], run.velocity[t]
    else:
        points = np.column_stack([run.position[t], np.zeros(n)])
        velocity = np.column_stack([run.velocity[t], np.zeros(n)])
    point_data = {"radius": run.radius, "mass": run.mass, "omega": run.omega[t],
                  "angle": run.angle[t], "material": np.asarray(index, np.int64)}
    orientation = getattr(run, "orientation", None)
    if orientation is not None and len(orientation):
        point_data["orientation"] = orientation[t]  # (N, 4) w, x, y, z
    # cell order is vertices, then lines: vertex cells carry zeros
    cell_data = {name: np.concatenate([np.zeros(n), cell[name]]) for name in CELL_FIELDS}
    cell_data["contact"] = np.concatenate([np.zeros(n, np.int64),
                                           np.ones(len(lines), np.int64)])
    return dict(n=n, points=points, velocity=velocity, point_data=point_data, lines=lines,
                cell_data=cell_data)


def wall_segments(run) -> dict:
    """The walls as segments (2D) or quads (3D): points (2W or 4W, 3) [m], normal (W, 3),
    passes_striker (W,), corners (2 or 4, the points per wall).

    Wall w runs from point 2w to 2w + 1 along its plane, over the extent of every
    particle's projection on the plane during the run, plus a diameter either side;
    in 3D it is the quad of points 4w .. 4w + 3 (:func:`wall_quads`).
    """
    packing = run.packing
    if np.asarray(run.position).shape[-1] == 3:
        return wall_quads(run)
    wall_point = np.asarray(packing.wall_point, float).reshape(-1, 2)
    wall_normal = np.asarray(packing.wall_normal, float).reshape(-1, 2)
    positions = np.asarray(run.position, float).reshape(-1, 2)
    if len(positions) == 0:
        positions = np.asarray(packing.position, float).reshape(-1, 2)
    margin = 2.0 * float(np.max(run.radius, initial=0.0))
    points = []
    for point, normal in zip(wall_point, wall_normal):
        tangent = np.array([-normal[1], normal[0]])
        along = (positions - point) @ tangent
        low, high = (along.min() - margin, along.max() + margin) if len(along) else (0, 0)
        points += [point + low * tangent, point + high * tangent]
    points = np.array(points, float).reshape(-1, 2)
    passes = np.asarray(getattr(packing, "wall_passes_striker", np.zeros(len(wall_point))),
                        np.int64).reshape(-1)
    return dict(points=np.column_stack([points, np.zeros(len(points))]),
                normal=np.column_stack([wall_normal, np.zeros(len(wall_normal))]),
                passes_striker=passes, corners=2)


def plane_axes(normal) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (u, v) spanning the plane of the unit ``normal`` (3,), with
    (u, v, normal) right-handed: u is normal x e, e the axis least along the normal."""
    normal = np.asarray(normal, float)
    axis = np.zeros(3)
    axis[np.argmin(np.abs(normal))] = 1.0
    u = np.cross(normal, axis)
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def wall_quads(run) -> dict:
    """The walls of a 3D run as quads: points (4W, 3) [m], normal (W, 3), passes_striker (W,).

    Wall w is the rectangle of points 4w .. 4w + 3 (counter-clockwise seen from
    the domain side) in its plane, spanning every particle's projection on the
    plane during the run plus a diameter each side, along the axes of
    :func:`plane_axes`.
    """
    packing = run.packing
    wall_point = np.asarray(packing.wall_point, float).reshape(-1, 3)
    wall_normal = np.asarray(packing.wall_normal, float).reshape(-1, 3)
    positions = np.asarray(run.position, float).reshape(-1, 3)
    if len(positions) == 0:
        positions = np.asarray(packing.position, float).reshape(-1, 3)
    margin = 2.0 * float(np.max(run.radius, initial=0.0))
    passes = getattr(packing, "wall_passes_striker", None)
    passes = np.zeros(len(wall_point), np.int64) if passes is None else \
        np.asarray(passes, np.int64).reshape(-1)
    return dict(points=quad_corners(wall_point, wall_normal, positions, margin),
                normal=wall_normal, passes_striker=passes, corners=4)


def quad_corners(wall_point, wall_normal, points, margin: float) -> np.ndarray:
    """(4W, 3) [m] the corners of each wall's quad: the rectangle in the plane through
    wall_point (W, 3) normal to wall_normal (W, 3), along :func:`plane_axes`, that holds
    the projection of every one of ``points`` (P, 3) plus ``margin`` each side."""
    corners = []
    for point, normal in zip(np.asarray(wall_point, float), np.asarray(wall_normal, float)):
        u, v = plane_axes(normal)
        a, b = (points - point) @ u, (points - point) @ v
        (a0, a1), (b0, b1) = ((a.min() - margin, a.max() + margin),
                              (b.min() - margin, b.max() + margin)) if len(a) else ((0, 0),) * 2
        corners += [point + a0 * u + b0 * v, point + a1 * u + b0 * v,
                    point + a1 * u + b1 * v, point + a0 * u + b1 * v]
    return np.array(corners, float).reshape(-1, 3)


def _encode(values) -> str:
    """An array as VTK's inline binary: base64 of (UInt64 byte count, raw little-endian)."""
    array = np.ascontiguousarray(values)
    array = array.astype(array.dtype.newbyteorder("<"), copy=False)
    raw = array.tobytes()
    return base64.b64encode(np.array([len(raw)], HEADER).tobytes() + raw).decode("ascii")


def decode(text: str, dtype) -> np.ndarray:
    """The inverse of the writer's encoding (for tests and readers without VTK)."""
    raw = base64.b64decode(text.strip())
    size = int(np.frombuffer(raw[:HEADER.itemsize], HEADER)[0])
    return np.frombuffer(raw[HEADER.itemsize:HEADER.itemsize + size], np.dtype(dtype))


def _array(parent, name, values, components=1):
    values = np.asarray(values)
    integer = np.issubdtype(values.dtype, np.integer)
    values = values.astype(np.int64 if integer else np.float64)
    item = ET.SubElement(parent, "DataArray", type="Int64" if integer else "Float64",
                         Name=name, format="binary", NumberOfComponents=str(components))
    item.text = _encode(values.ravel())


def _root():
    return ET.Element("VTKFile", type="PolyData", version="1.0", byte_order="LittleEndian",
                      header_type="UInt64")


def _xml(frame: dict) -> str:
    n, lines = frame["n"], frame["lines"]
    root = _root()
    piece = ET.SubElement(ET.SubElement(root, "PolyData"), "Piece", NumberOfPoints=str(n),
                          NumberOfVerts=str(n), NumberOfLines=str(len(lines)),
                          NumberOfStrips="0", NumberOfPolys="0")
    _array(ET.SubElement(piece, "Points"), "position", frame["points"], 3)
    point_data = ET.SubElement(piece, "PointData", Scalars="radius", Vectors="velocity")
    for name, values in frame["point_data"].items():
        values = np.asarray(values)
        _array(point_data, name, values, values.shape[1] if values.ndim == 2 else 1)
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


def _walls_xml(walls: dict) -> str:
    count, corners = len(walls["normal"]), walls.get("corners", 2)
    root = _root()
    lines, polys = (count, 0) if corners == 2 else (0, count)  # segments in 2D, quads in 3D
    piece = ET.SubElement(ET.SubElement(root, "PolyData"), "Piece",
                          NumberOfPoints=str(corners * count), NumberOfVerts="0",
                          NumberOfLines=str(lines), NumberOfStrips="0",
                          NumberOfPolys=str(polys))
    _array(ET.SubElement(piece, "Points"), "position", walls["points"], 3)
    cell_data = ET.SubElement(piece, "CellData", Scalars="wall", Vectors="normal")
    _array(cell_data, "wall", np.arange(count, dtype=np.int64))
    _array(cell_data, "normal", walls["normal"], 3)
    _array(cell_data, "passes_striker", walls["passes_striker"])
    cells = ET.SubElement(piece, "Lines" if corners == 2 else "Polys")
    _array(cells, "connectivity", np.arange(corners * count, dtype=np.int64))
    _array(cells, "offsets", np.arange(corners, corners * count + 1, corners, dtype=np.int64))
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _write_pvd(path: Path, files: list[Path], times: list[float],
               walls: Path | None = None) -> Path:
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ET.SubElement(root, "Collection")
    for file, time in zip(files, times):
        ET.SubElement(collection, "DataSet", timestep=repr(time), group="", part="0",
                      file=file.name)
        if walls is not None:  # static: the same file at every time
            ET.SubElement(collection, "DataSet", timestep=repr(time), group="", part="1",
                          file=walls.name)
    ET.indent(root)
    return write_text(path, '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode")
                      + "\n")
