"""The XDMF sidecar of a run file: ``RUN.xdmf`` beside ``RUN.h5`` for ParaView.

A light XML description of the datasets already in the run file (nothing is
copied): a temporal collection of one Polyvertex grid per saved state, each
point a particle, with 2D positions (GeometryType "XY", z = 0) and the point
attributes radius, mass, material (index into the /particles material_names
attribute), velocity_x, velocity_y, omega (the spin about z) and angle.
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
        for name in ("time", "state/position", "state/velocity", "state/omega",
                     "state/angle", "particles/radius", "particles/mass"):
            if name not in f:
                raise InputError(f"{run_path}: not a complete granchan run file: missing /{name}")
        times = f["time"][()]
        steps, n, _ = f["state/position"].shape
        has_material = "particles/material_index" in f
    href = os.path.relpath(run_path.resolve(), path.resolve().parent).replace(os.sep, "/")
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name="particles", GridType="Collection",
                           CollectionType="Temporal")
    for t in range(steps):
        grid = ET.SubElement(series, "Grid", Name=f"state_{t}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(float(times[t])))
        ET.SubElement(grid, "Topology", TopologyType="Polyvertex", NumberOfElements=str(n),
                      NodesPerElement="1")
        geometry = ET.SubElement(grid, "Geometry", GeometryType="XY")
        _slab(geometry, href, "/state/position", (steps, n, 2), (t, 0, 0), (1, n, 2), (n, 2))
        _attribute(grid, "radius", href, "/particles/radius", (n,))
        _attribute(grid, "mass", href, "/particles/mass", (n,))
        if has_material:
            _attribute(grid, "material", href, "/particles/material_index", (n,), "Int")
        for k, axis in enumerate("xy"):
            attr = _attribute_element(grid, f"velocity_{axis}")
            _slab(attr, href, "/state/velocity", (steps, n, 2), (t, 0, k), (1, n, 1), (n,))
        for name in ("omega", "angle"):
            attr = _attribute_element(grid, name)
            _slab(attr, href, f"/state/{name}", (steps, n), (t, 0), (1, n), (n,))
    ET.indent(root)
    return write_text(path, '<?xml version="1.0" ?>\n' + ET.tostring(root, encoding="unicode")
                      + "\n")


def _dims(shape) -> str:
    return " ".join(str(int(s)) for s in shape)


def _heavy(parent, href, dataset, shape, number_type="Float"):
    item = ET.SubElement(parent, "DataItem", Dimensions=_dims(shape), NumberType=number_type,
                         Precision="8", Format="HDF")
    item.text = f"{href}:{dataset}"
    return item


def _slab(parent, href, dataset, shape, start, count, result):
    """A HyperSlab DataItem: ``count`` values from ``start`` of an HDF5 dataset of ``shape``."""
    slab = ET.SubElement(parent, "DataItem", ItemType="HyperSlab", Dimensions=_dims(result),
                         Type="HyperSlab")
    select = ET.SubElement(slab, "DataItem", Dimensions=f"3 {len(shape)}", NumberType="Int",
                           Format="XML")
    select.text = " ".join([_dims(start), _dims((1,) * len(shape)), _dims(count)])
    _heavy(slab, href, dataset, shape)
    return slab


def _attribute_element(grid, name):
    return ET.SubElement(grid, "Attribute", Name=name, AttributeType="Scalar", Center="Node")


def _attribute(grid, name, href, dataset, shape, number_type="Float"):
    _heavy(_attribute_element(grid, name), href, dataset, shape, number_type)
