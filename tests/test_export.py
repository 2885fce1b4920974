"""ParaView sidecar and exports: the XDMF must describe datasets that exist, with their shapes."""

from xml.etree import ElementTree as ET

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from granchan.cli import app
from granchan.model.config import load_config
from granchan.io.export import export_run, write_xdmf
from granchan.io.runfile import read_run, write_run
from granchan.simulate import simulate

SMALL = """
[materials.light]
base = "aluminium"
[geometry]
kind = "chain"
beads = 6
bead_materials = ["light", "default"]
radius_spread = 0.02
seed = 11
[solver]
dt = 1e-7
duration = 2e-5
output_every = 50
"""


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "small.h5"
    cfg = load_config(text=SMALL)
    write_run(path, cfg, simulate(cfg))
    return path


def heavy_items(element):
    """(hdf path, declared dims) of every HDF DataItem under element."""
    for item in element.iter("DataItem"):
        if item.get("Format") == "HDF":
            yield item.text.strip(), tuple(int(d) for d in item.get("Dimensions").split())


def test_xdmf_sidecar_points_at_datasets_with_the_right_shapes(run_file):
    sidecar = run_file.with_suffix(".xdmf")
    assert sidecar.exists()                                   # written by write_run
    root = ET.parse(sidecar).getroot()
    assert root.tag == "Xdmf"
    run = read_run(run_file)
    n, steps = len(run.radius), len(run.time)
    grids = root.findall("./Domain/Grid/Grid")
    assert root.find("./Domain/Grid").get("CollectionType") == "Temporal"
    assert len(grids) == steps
    with h5py.File(run_file, "r") as f:
        for t, grid in enumerate(grids):
            assert float(grid.find("Time").get("Value")) == run.time[t]
            assert grid.find("Topology").get("NumberOfElements") == str(n)
            for reference, dims in heavy_items(grid):
                file_name, dataset = reference.split(":")
                assert (run_file.parent / file_name).resolve() == run_file.resolve()
                assert dataset in f and f[dataset].shape == dims, reference
            for slab in grid.iter("DataItem"):
                if slab.get("ItemType") != "HyperSlab":
                    continue
                select, heavy = list(slab)
                rank = int(select.get("Dimensions").split()[1])
                start, stride, count = np.array(select.text.split(), int).reshape(3, rank)
                shape = f[heavy.text.split(":")[1]].shape
                assert np.all(start + (count - 1) * stride < shape)
                result = tuple(int(d) for d in slab.get("Dimensions").split())
                assert np.prod(count) == np.prod(result)
                assert start[0] == t                      # the slab of this state
            names = {a.get("Name") for a in grid.findall("Attribute")}
            assert {"radius", "velocity_x", "velocity_y", "omega", "material"} <= names
    assert read_run(run_file).attrs["disorder_seed"] == 11


def test_xdmf_can_be_switched_off_and_rewritten(tmp_path):
    cfg = load_config(text=SMALL, overrides=["output.xdmf=false"])
    path = write_run(tmp_path / "quiet.h5", cfg, simulate(cfg))
    assert not path.with_suffix(".xdmf").exists()
    assert write_xdmf(path) == path.with_suffix(".xdmf") and path.with_suffix(".xdmf").exists()


def test_lammps_csv_and_vtk_exports(run_file, tmp_path):
    run = read_run(run_file)
    n, steps = len(run.radius), len(run.time)
    (dump,) = export_run(run_file, "lammps-dump", tmp_path / "a.dump")
    text = dump.read_text().splitlines()
    assert text.count("ITEM: TIMESTEP") == steps
    header = text.index("ITEM: ATOMS id type x y z vx vy vz radius omegaz mass")
    first = np.array([line.split() for line in text[header + 1:header + 1 + n]], float)
    np.testing.assert_array_equal(first[:, 2:4], run.position[0])
    np.testing.assert_array_equal(first[:, 8], run.radius)
    assert list(first[:3, 1]) == [1.0, 2.0, 1.0]           # striker, light, default

    (table,) = export_run(run_file, "csv", tmp_path / "a.csv", every=2)
    rows = table.read_text().splitlines()
    assert rows[0].startswith("time,particle,material,x,y")
    assert len(rows) == 1 + n * len(range(0, steps, 2))
    last = rows[-1].split(",")
    np.testing.assert_allclose(float(last[3]), run.position[(steps - 1) // 2 * 2, n - 1, 0])

    files = export_run(run_file, "vtk", tmp_path / "vtk")
    assert len(files) == steps
    lines = files[-1].read_text().splitlines()
    assert lines[0].startswith("# vtk DataFile") and f"POINTS {n} double" in lines
    assert f"POINT_DATA {n}" in lines and "VECTORS velocity double" in lines


def test_export_command(run_file, tmp_path):
    runner = CliRunner()
    ok = runner.invoke(app, ["export", str(run_file), "--format", "csv", "-o",
                             str(tmp_path / "b.csv")])
    assert ok.exit_code == 0 and (tmp_path / "b.csv").exists()
    bad = runner.invoke(app, ["export", str(run_file), "--format", "pdb"])
    assert bad.exit_code == 2
    assert 'expected one of "xdmf", "lammps-dump", "csv", "vtk", got "pdb"' in bad.output
    missing = runner.invoke(app, ["export", str(tmp_path / "none.h5"), "--format", "xdmf"])
    assert missing.exit_code == 2
