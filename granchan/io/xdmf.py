"""The XDMF sidecar of a run file: ``RUN.xdmf`` beside ``RUN.h5`` for ParaView.

A light XML description of the datasets already in the run file (nothing is
copied). Each dataset is declared once under the Domain, and the frames refer
to it by name (``Reference="XML"``), with a short HyperSlab per state field,
so the sidecar is about 1.5 KB per frame whatever the number of particles:
a temporal collection of one Polyvertex grid per saved state, each
point a particle, with 2D positions (GeometryType "XY", z = 0) and the point
attributes radius, mass, material (index into the /particles material_names
attribute), velocity_x, velocity_y, omega (the spin about z) and angle (those
the run saved: output.fields).

A 3D run file (/state/position (T, N, 3)) gets GeometryType "XYZ", the
vector attributes velocity and omega (3 components), the scalar angle and
the orientation quaternion as four scalars orientation_w, orientation_x,
orientation_y, orientation_z (VTK's XDMF reader reads an N x 4 "Matrix" as
one tuple of 4N values), and, beside the temporal collection, a static grid ``walls``: each
wall a quadrilateral in its plane covering the run's bounding box plus a
diameter (granchan.io.vtk.quad_corners), with the cell attributes wall (its
index) and normal (into the domain), inline (the run file holds only the
planes).
:func:`write_xdmf` is what :func:`granchan.io.runfile.write_run` calls after
each run; it reads the run file with h5py only (no import of the run-file
module, so the two do not import each other).
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.etree import ElementTree as ET

import h5py
import numpy as np

from granchan.errors import InputError
from granchan.io.atomic import write_text
from granchan.io.vtk import quad_corners


def write_xdmf(run_path: str | Path, output: str | Path | None = None) -> Path:
    """Write the XDMF sidecar of a run file (default ``RUN.xdmf`` beside it); returns its path.

    It points into the run file by a path relative to the sidecar's folder,
    so the two can be moved together. Written atomically (temporary name, rename).
    """
    run_path = Path(run_path)
    path = Path(output) if output is not None else run_path.with_suffix(".xdmf")
    try:
        f = h5py.File(run_path, "r")
    except OSError:
        raise InputError(f"{run_path}: not an HDF5 file (expected a granchan run file)") from None
    with f:
        for name in ("time", "state/position", "particles/radius", "particles/mass"):
            if name not in f:
                raise InputError(f"{run_path}: not a complete granchan run file: missing /{name}")
        times = f["time"][()]
        if f["state/position"].shape[-1] == 3:
            return write_text(path, _xdmf3(f, run_path, path))
        steps, n, _ = f["state/position"].shape
        present = {name for name in ("velocity", "omega", "angle", "material_index")
                   if f"state/{name}" in f or f"particles/{name}" in f}
    href = os.path.relpath(run_path.resolve(), path.resolve().parent).replace(os.sep, "/")
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    # the datasets, once; every frame refers to them by name (SHARED)
    _heavy(domain, href, "/state/position", (steps, n, 2), "position")
    for name in ("velocity", "omega", "angle"):
        if name in present:
            _heavy(domain, href, f"/state/{name}", (steps, n, 2)[:3 if name == "velocity"
                                                               else 2], name)
    constant = [("radius", "/particles/radius", "Float"), ("mass", "/particles/mass", "Float")]
    if "material_index" in present:
        constant.append(("material", "/particles/material_index", "Int"))
    for name, dataset, number in constant:
        _heavy(domain, href, dataset, (n,), name, number)
    ET.SubElement(domain, "Topology", Name="points", TopologyType="Polyvertex",
                  NumberOfElements=str(n), NodesPerElement="1")
    series = ET.SubElement(domain, "Grid", Name="particles", GridType="Collection",
                           CollectionType="Temporal")
    # one frame built with placeholders, then repeated as text (building ~15
    # elements per frame with ElementTree took most of a short run's write time)
    frame = ET.tostring(_frame(series, "@T@", "@TIME@", n, constant, present),
                        encoding="unicode")
    frames = "".join(frame.replace("@TIME@", repr(float(time))).replace("@T@", str(t))
                     for t, time in enumerate(times[:steps]))
    text = ET.tostring(root, encoding="unicode").replace(frame, frames)
    return write_text(path, '<?xml version="1.0" ?>\n' + text + "\n")


def _frame(series, t, time, n, constant, present):
    """The grid of saved state ``t`` at ``time`` (both as text) under ``series``."""
    grid = ET.SubElement(series, "Grid", Name=f"state_{t}")  # GridType Uniform: the default
    ET.SubElement(grid, "Time", Value=time)
    ET.SubElement(grid, "Topology", Reference="/Xdmf/Domain/Topology[1]")
    geometry = ET.SubElement(grid, "Geometry", GeometryType="XY")
    _slab(geometry, "position", (t, 0, 0), (1, n, 2), (n, 2))
    for name, _, _ in constant:
        _reference(_attribute_element(grid, name), name)
    if "velocity" in present:
        for k, axis in enumerate("xy"):
            _slab(_attribute_element(grid, f"velocity_{axis}"), "velocity", (t, 0, k),
                  (1, n, 1), (n,))
    for name in ("omega", "angle"):
        if name in present:
            _slab(_attribute_element(grid, name), name, (t, 0), (1, n), (n,))
    return grid


SHARED = '/Xdmf/Domain/DataItem[@Name="{}"]'  # XPath of a dataset declared once


def _dims(shape) -> str:
    return " ".join(s if isinstance(s, str) else str(int(s)) for s in shape)


def _heavy(parent, href, dataset, shape, name, number_type="Float"):
    item = ET.SubElement(parent, "DataItem", Name=name, Dimensions=_dims(shape),
                         NumberType=number_type, Precision="8", Format="HDF")
    item.text = f"{href}:{dataset}"
    return item


def _reference(parent, name):
    item = ET.SubElement(parent, "DataItem", Reference="XML")
    item.text = SHARED.format(name)
    return item


def _slab(parent, name, start, count, result):
    """A HyperSlab DataItem: ``count`` values from ``start`` of the shared dataset ``name``."""
    slab = ET.SubElement(parent, "DataItem", ItemType="HyperSlab", Dimensions=_dims(result))
    # (Format XML is the default)
    select = ET.SubElement(slab, "DataItem", Dimensions=f"3 {len(start)}")
    select.text = " ".join([_dims(start), _dims((1,) * len(start)), _dims(count)])
    _reference(slab, name)
    return slab


def _attribute_element(grid, name):
    return ET.SubElement(grid, "Attribute", Name=name)  # Scalar, Center Node: the defaults


# --------------------------------------------------------------------------
# 3D run files
# --------------------------------------------------------------------------
VECTORS3 = {"velocity": 3, "omega": 3, "orientation": 4}  # state field -> components


def _xdmf3(f, run_path: Path, path: Path) -> str:
    """The sidecar text of an open 3D run file ``f`` (the module docstring)."""
    times = f["time"][()]
    steps, n, _ = f["state/position"].shape
    present = [name for name in ("velocity", "omega", "angle", "orientation")
               if f"state/{name}" in f]
    href = os.path.relpath(run_path.resolve(), path.resolve().parent).replace(os.sep, "/")
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    _heavy(domain, href, "/state/position", (steps, n, 3), "position")
    for name in present:
        tail = (VECTORS3[name],) if name in VECTORS3 else ()
        _heavy(domain, href, f"/state/{name}", (steps, n, *tail), name)
    constant = [("radius", "/particles/radius", "Float"), ("mass", "/particles/mass", "Float")]
    if "particles/material_index" in f:
        constant.append(("material", "/particles/material_index", "Int"))
    for name, dataset, number in constant:
        _heavy(domain, href, dataset, (n,), name, number)
    ET.SubElement(domain, "Topology", Name="points", TopologyType="Polyvertex",
                  NumberOfElements=str(n), NodesPerElement="1")
    series = ET.SubElement(domain, "Grid", Name="particles", GridType="Collection",
                           CollectionType="Temporal")
    frame = ET.tostring(_frame3(series, "@T@", "@TIME@", n, constant, present),
                        encoding="unicode")
    frames = "".join(frame.replace("@TIME@", repr(float(time))).replace("@T@", str(t))
                     for t, time in enumerate(times[:steps]))
    _walls3(domain, f)
    text = ET.tostring(root, encoding="unicode").replace(frame, frames)
    return '<?xml version="1.0" ?>\n' + text + "\n"


def _frame3(series, t, time, n, constant, present):
    grid = ET.SubElement(series, "Grid", Name=f"state_{t}")
    ET.SubElement(grid, "Time", Value=time)
    ET.SubElement(grid, "Topology", Reference="/Xdmf/Domain/Topology[1]")
    geometry = ET.SubElement(grid, "Geometry", GeometryType="XYZ")
    _slab(geometry, "position", (t, 0, 0), (1, n, 3), (n, 3))
    for name, _, _ in constant:
        _reference(_attribute_element(grid, name), name)
    for name in present:
        if name == "orientation":  # four scalars (the module docstring)
            for k, part in enumerate("wxyz"):
                _slab(_attribute_element(grid, f"orientation_{part}"), name, (t, 0, k),
                      (1, n, 1), (n,))
        elif name in VECTORS3:
            attribute = ET.SubElement(grid, "Attribute", Name=name, AttributeType="Vector")
            _slab(attribute, name, (t, 0, 0), (1, n, 3), (n, 3))
        else:
            _slab(_attribute_element(grid, name), name, (t, 0), (1, n), (n,))
    return grid


def _walls3(domain, f) -> None:
    """The static grid of the walls' quads (none without walls)."""
    if "walls/point" not in f or len(f["walls/point"]) == 0:
        return
    wall_point = np.asarray(f["walls/point"][()], float).reshape(-1, 3)
    wall_normal = np.asarray(f["walls/normal"][()], float).reshape(-1, 3)
    position = f["state/position"]
    low, high = np.full(3, np.inf), np.full(3, -np.inf)
    for t in range(position.shape[0]):  # frame by frame: the states may not fit in memory
        frame = position[t]
        low, high = np.minimum(low, frame.min(axis=0)), np.maximum(high, frame.max(axis=0))
    if not np.all(np.isfinite(low)):
        frame = np.asarray(f["particles/initial_position"][()] if "particles/initial_position"
                           in f else np.zeros((1, 3)), float).reshape(-1, 3)
        low, high = frame.min(axis=0), frame.max(axis=0)
    box = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                    for z in (low[2], high[2])])
    margin = 2.0 * float(np.max(f["particles/radius"][()], initial=0.0))
    corners = quad_corners(wall_point, wall_normal, box, margin)
    count = len(wall_point)
    grid = ET.SubElement(domain, "Grid", Name="walls")
    topology = ET.SubElement(grid, "Topology", TopologyType="Quadrilateral",
                             NumberOfElements=str(count), NodesPerElement="4")
    _inline(topology, np.arange(4 * count).reshape(count, 4), "Int")
    _inline(ET.SubElement(grid, "Geometry", GeometryType="XYZ"), corners, "Float")
    _inline(ET.SubElement(grid, "Attribute", Name="wall", Center="Cell"), np.arange(count),
            "Int")
    _inline(ET.SubElement(grid, "Attribute", Name="normal", AttributeType="Vector",
                          Center="Cell"), wall_normal, "Float")


def _inline(parent, values, number_type) -> None:
    """An XML DataItem holding ``values`` as text (17 significant digits)."""
    values = np.asarray(values)
    item = ET.SubElement(parent, "DataItem", Dimensions=_dims(values.shape),
                         NumberType=number_type, Precision="8", Format="XML")
    item.text = " ".join(str(int(v)) if number_type == "Int" else repr(float(v))
                         for v in values.ravel())
