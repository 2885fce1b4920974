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
:func:`write_xdmf` is what :func:`granchan.io.runfile.write_run` calls after
each run; it reads the run file with h5py only (no import of the run-file
module, so the two do not import each other).
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.etree import ElementTree as ET

import h5py

from granchan.errors import InputError
from granchan.io.atomic import write_text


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
