"""3D runs in ParaView and OVITO: every number an export writes is the run's.

The 3D kernel and run file come from another room (issue 24), so the runs
here are made up: a particles config of four beads lifted to 3D, three
frames of positions, velocities, 3-vector spins and unit quaternions, and
two walls, one along z and one oblique. The XDMF sidecar describes a run
file, so the test writes the 3D layout (docs/runfile.md) with h5py.
"""

from dataclasses import replace
from xml.etree import ElementTree as ET

import h5py
import numpy as np
import pytest

from granchan.io.export import CSV3_COLUMNS, export_trajectory
from granchan.io.vtk import decode, plane_axes
from granchan.io.xdmf import write_xdmf
from granchan.model.config import load_config
from granchan.model.geometry import build_packing
from granchan.run import Run

R = 9.525e-3
BEADS = """
[geometry]
kind = "particles"
[[geometry.particle]]
position = [0.0, 0.0]
velocity = [0.55, 0.0]
[[geometry.particle]]
position = [0.02, 0.0]
[[geometry.particle]]
position = [0.04, 0.001]
[[geometry.particle]]
position = [0.06, -0.002]
[solver]
dt = 1e-7
duration = 2e-7
output_every = 1
"""
# a wall along z (below the beads) and an oblique one ahead of them
WALL_POINT = np.array([[0.0, 0.0, -0.05], [0.1, 0.0, 0.0]])
WALL_NORMAL = np.array([[0.0, 0.0, 1.0], [-0.6, 0.0, -0.8]])


def made_up_run(frames=3, seed=4) -> Run:
    """A 3D Run of the four beads: ``frames`` saved states of random motion."""
    config = load_config(text=BEADS)
    flat = build_packing(config)
    rng = np.random.default_rng(seed)
    n = flat.size
    position0 = np.column_stack([flat.position, rng.uniform(-1e-3, 1e-3, n)])
    packing = replace(flat, position=position0, velocity=rng.normal(size=(n, 3)),
                      omega=rng.normal(size=(n, 3)), wall_point=WALL_POINT,
                      wall_normal=WALL_NORMAL, wall_normal_compliance=np.zeros(2),
                      wall_shear_compliance=np.zeros(2),
                      wall_passes_striker=np.array([False, True]),
                      wall_yield_pressure=np.full(2, np.inf),
                      material_index=np.array([0, 1, 1, 0]),
                      material_names=("default", "light"))
    position = position0 + rng.normal(scale=1e-4, size=(frames, n, 3))
    quaternion = rng.normal(size=(frames, n, 4))
    quaternion /= np.linalg.norm(quaternion, axis=2, keepdims=True)
    angle = 2.0 * np.arctan2(np.linalg.norm(quaternion[..., 1:], axis=2), quaternion[..., 0])
    dt = 1e-7
    samples = np.arange(frames) * dt
    energy = {name: np.zeros(frames) for name in (
        "translational_kinetic", "rotational_kinetic", "normal_elastic", "tangential_elastic",
        "normal_damping_loss", "tangential_damping_loss", "friction_loss", "stiffness_work",
        "plastic_loss")}
    return Run(config=config, packing=packing, dt=dt, duration=(frames - 1) * dt,
               steps=frames - 1, time=samples, position=position,
               velocity=rng.normal(size=(frames, n, 3)), angle=angle,
               omega=rng.normal(size=(frames, n, 3)), sensor_time=samples,
               sensor_force=np.zeros((frames, 0)), energy=energy, initial_energy=1.0,
               orientation=quaternion, _attrs={"dt": dt})


@pytest.fixture(scope="module")
def run3():
    return made_up_run()


def test_run_dimension_and_orientation(run3):
    assert run3.dimension == 3 and run3.orientation.shape == (3, 4, 4)
    flat = replace(run3, position=run3.position[..., :2], orientation=None,
                   packing=replace(run3.packing, position=run3.packing.position[:, :2]))
    assert flat.dimension == 2


def _array(element):
    return decode(element.text or "", np.int64 if element.get("type") == "Int64"
                  else np.float64)


def _point_array(piece, name):
    item = piece.find(f"PointData/DataArray[@Name='{name}']")
    values = _array(item)
    components = int(item.get("NumberOfComponents"))
    return values.reshape(-1, components) if components > 1 else values


def test_vtk_frames_carry_3d_points_spins_and_quaternions(run3, tmp_path):
    files = export_trajectory(run3, "vtk", tmp_path / "vtk", stem="beads")
    frames = [f for f in files if f.suffix == ".vtp" and not f.stem.endswith("_walls")]
    assert len(frames) == len(run3.time) and files[-1].name == "beads.pvd"
    for t, frame in enumerate(frames):
        piece = ET.parse(frame).getroot().find(".//Piece")
        points = _array(piece.find("Points/DataArray")).reshape(-1, 3)
        np.testing.assert_array_equal(points, run3.position[t])        # z from the run
        np.testing.assert_array_equal(_point_array(piece, "velocity"), run3.velocity[t])
        np.testing.assert_array_equal(_point_array(piece, "omega"), run3.omega[t])
        np.testing.assert_array_equal(_point_array(piece, "orientation"), run3.orientation[t])
        np.testing.assert_array_equal(_point_array(piece, "angle"), run3.angle[t])
        np.testing.assert_array_equal(_point_array(piece, "material"), [0, 1, 1, 0])
        np.testing.assert_array_equal(_point_array(piece, "radius"), run3.radius)


def _check_quads(corners, run):
    """Each wall's four corners: in its plane, a rectangle, covering every bead's projection."""
    beads = run.position.reshape(-1, 3)
    for w, (point, normal) in enumerate(zip(WALL_POINT, WALL_NORMAL)):
        quad = corners[4 * w:4 * w + 4]
        np.testing.assert_allclose((quad - point) @ normal, 0.0, atol=1e-15)
        sides = np.roll(quad, -1, axis=0) - quad
        np.testing.assert_allclose(np.sum(sides * np.roll(sides, -1, axis=0), axis=1), 0.0,
                                   atol=1e-15)                          # right angles
        # counter-clockwise seen from the domain: the quad's normal is the wall's
        face = np.cross(sides[0], sides[1])
        np.testing.assert_allclose(face / np.linalg.norm(face), normal, atol=1e-12)
        u, v = plane_axes(normal)
        for axis in (u, v):
            ends = (quad - point) @ axis
            along = (beads - point) @ axis
            assert ends.min() < along.min() - R and ends.max() > along.max() + R


def test_vtk_walls_are_quads_in_their_planes(run3, tmp_path):
    files = export_trajectory(run3, "vtk", tmp_path / "vtk")
    (walls,) = [f for f in files if f.name == "vtk_walls.vtp"]
    piece = ET.parse(walls).getroot().find(".//Piece")
    assert piece.get("NumberOfPolys") == "2" and piece.get("NumberOfLines") == "0"
    corners = _array(piece.find("Points/DataArray")).reshape(-1, 3)
    assert corners.shape == (8, 3)
    np.testing.assert_array_equal(_array(piece.find("Polys/DataArray[@Name='connectivity']")),
                                  np.arange(8))
    np.testing.assert_array_equal(_array(piece.find("Polys/DataArray[@Name='offsets']")),
                                  [4, 8])
    normal = _array(piece.find("CellData/DataArray[@Name='normal']")).reshape(-1, 3)
    np.testing.assert_array_equal(normal, WALL_NORMAL)
    np.testing.assert_array_equal(
        _array(piece.find("CellData/DataArray[@Name='passes_striker']")), [0, 1])
    _check_quads(corners, run3)


def test_plane_axes_are_orthonormal_and_right_handed():
    for normal in (*WALL_NORMAL, np.array([1.0, 2.0, -2.0]) / 3.0, np.array([0.0, -1.0, 0.0])):
        u, v = plane_axes(normal)
        np.testing.assert_allclose([u @ u, v @ v, u @ v, u @ normal, v @ normal],
                                   [1, 1, 0, 0, 0], atol=1e-15)
        np.testing.assert_allclose(np.cross(u, v), normal, atol=1e-15)


def _dump_frames(text):
    """[(step, box (3, 2), columns, table)] of a LAMMPS text dump."""
    lines, frames, k = text.splitlines(), [], 0
    while k < len(lines):
        assert lines[k] == "ITEM: TIMESTEP"
        n = int(lines[k + 3])
        box = np.array([line.split() for line in lines[k + 5:k + 8]], float)
        columns = lines[k + 8].split()[2:]
        table = np.array([line.split() for line in lines[k + 9:k + 9 + n]], float)
        frames.append((int(lines[k + 1]), box, columns, table))
        k += 9 + n
    return frames


def test_lammps_dump_has_z_spin_vectors_and_quaternions(run3, tmp_path):
    (dump,) = export_trajectory(run3, "lammps-dump", tmp_path / "beads.dump")
    frames = _dump_frames(dump.read_text())
    assert [step for step, *_ in frames] == [0, 1, 2]
    for t, (_, box, columns, table) in enumerate(frames):
        assert columns == ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "omegax",
                           "omegay", "omegaz", "mass", "quatw", "quati", "quatj", "quatk"]
        col = {name: k for k, name in enumerate(columns)}
        pick = lambda *names: table[:, [col[c] for c in names]]  # noqa: E731
        np.testing.assert_array_equal(table[:, 0], np.arange(1, 5))
        np.testing.assert_array_equal(table[:, 1], [1, 2, 2, 1])       # material index + 1
        np.testing.assert_array_equal(pick("x", "y", "z"), run3.position[t])
        np.testing.assert_array_equal(pick("vx", "vy", "vz"), run3.velocity[t])
        np.testing.assert_array_equal(pick("omegax", "omegay", "omegaz"), run3.omega[t])
        np.testing.assert_array_equal(pick("quatw", "quati", "quatj", "quatk"),
                                      run3.orientation[t])
        np.testing.assert_array_equal(pick("radius", "mass")[:, 0], run3.radius)
        # the box holds every bead, z included
        assert np.all(box[:, 0] < run3.position[t].min(axis=0))
        assert np.all(box[:, 1] > run3.position[t].max(axis=0))


def test_lammps_dump_without_orientation_and_every(run3, tmp_path):
    run = replace(run3, orientation=None)
    (dump,) = export_trajectory(run, "lammps-dump", tmp_path / "b.dump", every=2)
    frames = _dump_frames(dump.read_text())
    assert [step for step, *_ in frames] == [0, 2]
    assert frames[0][2][-1] == "mass"
    np.testing.assert_array_equal(frames[1][3][:, 2:5], run.position[2])


def test_csv_rows_are_the_run(run3, tmp_path):
    (table,) = export_trajectory(run3, "csv", tmp_path / "beads.csv")
    rows = table.read_text().splitlines()
    assert tuple(rows[0].split(",")) == CSV3_COLUMNS
    assert len(rows) == 1 + 3 * 4
    cells = [row.split(",") for row in rows[1:]]
    assert [c[2] for c in cells[:4]] == ["default", "light", "light", "default"]
    values = np.array([[float(v) for v in c[3:]] for c in cells]).reshape(3, 4, -1)
    np.testing.assert_array_equal(values[..., 0:3], run3.position)
    np.testing.assert_array_equal(values[..., 3:6], run3.velocity)
    np.testing.assert_array_equal(values[..., 6], run3.angle)
    np.testing.assert_array_equal(values[..., 7:10], run3.omega)
    np.testing.assert_array_equal(values[..., 10:14], run3.orientation)


def test_export_trajectory_rejects_xdmf(run3, tmp_path):
    from granchan.errors import ConfigError

    with pytest.raises(ConfigError, match="xdmf describes a run file"):
        export_trajectory(run3, "xdmf", tmp_path / "a.xdmf")


# --------------------------------------------------------------------------
# XDMF: a 3D run file's sidecar
# --------------------------------------------------------------------------
def write_run_file3(path, run):
    """The run-file datasets the sidecar reads, in the 3D layout (docs/runfile.md)."""
    with h5py.File(path, "w") as f:
        f["time"] = run.time
        for name in ("position", "velocity", "omega", "angle", "orientation"):
            f[f"state/{name}"] = getattr(run, name)
        f["particles/radius"] = run.radius
        f["particles/mass"] = run.mass
        f["particles/material_index"] = run.packing.material_index
        f["particles/initial_position"] = run.packing.position
        f["walls/point"] = run.packing.wall_point
        f["walls/normal"] = run.packing.wall_normal
    return path


def _evaluate(root, item, f):
    """The values a DataItem stands for: references followed, HyperSlabs cut from HDF5."""
    if item.get("Reference") == "XML":
        xpath = item.text.strip()
        item = root.find("./" + xpath[len("/Xdmf/"):])
    dims = tuple(int(d) for d in item.get("Dimensions").split())
    if item.get("ItemType") == "HyperSlab":
        select, heavy = list(item)
        data = _evaluate(root, heavy, f)
        start, stride, count = np.array(select.text.split(), int).reshape(3, -1)
        cut = tuple(slice(a, a + s * c, s) for a, s, c in zip(start, stride, count))
        return data[cut].reshape(dims)
    if item.get("Format") == "HDF":
        dataset = item.text.strip().split(":")[1]
        assert f[dataset].shape == dims
        return f[dataset][()]
    return np.array(item.text.split(), float).reshape(dims)


def test_xdmf_of_a_3d_run_file_points_at_its_numbers(run3, tmp_path):
    path = write_run_file3(tmp_path / "beads.h5", run3)
    sidecar = write_xdmf(path)
    root = ET.parse(sidecar).getroot()
    grids = root.findall("./Domain/Grid[@Name='particles']/Grid")
    assert len(grids) == len(run3.time)
    with h5py.File(path, "r") as f:
        for t, grid in enumerate(grids):
            assert float(grid.find("Time").get("Value")) == run3.time[t]
            geometry = grid.find("Geometry")
            assert geometry.get("GeometryType") == "XYZ"
            np.testing.assert_array_equal(_evaluate(root, geometry.find("DataItem"), f),
                                          run3.position[t])
            attributes = {a.get("Name"): a for a in grid.findall("Attribute")}
            for name, kind in (("velocity", "Vector"), ("omega", "Vector"), ("angle", None)):
                assert attributes[name].get("AttributeType") == kind
                np.testing.assert_array_equal(
                    _evaluate(root, attributes[name].find("DataItem"), f),
                    getattr(run3, name)[t])
            for k, part in enumerate("wxyz"):  # four scalars: what VTK's XDMF reader reads
                np.testing.assert_array_equal(
                    _evaluate(root, attributes[f"orientation_{part}"].find("DataItem"), f),
                    run3.orientation[t, :, k])
            np.testing.assert_array_equal(
                _evaluate(root, attributes["radius"].find("DataItem"), f), run3.radius)
            np.testing.assert_array_equal(
                _evaluate(root, attributes["material"].find("DataItem"), f), [0, 1, 1, 0])
        walls = root.find("./Domain/Grid[@Name='walls']")
        topology = walls.find("Topology")
        assert topology.get("TopologyType") == "Quadrilateral"
        assert topology.get("NumberOfElements") == "2"
        np.testing.assert_array_equal(_evaluate(root, topology.find("DataItem"), f),
                                      np.arange(8).reshape(2, 4))
        corners = _evaluate(root, walls.find("Geometry/DataItem"), f)
        normal = walls.find("Attribute[@Name='normal']")
        assert normal.get("Center") == "Cell" and normal.get("AttributeType") == "Vector"
        np.testing.assert_array_equal(_evaluate(root, normal.find("DataItem"), f), WALL_NORMAL)
    _check_quads(corners, run3)


def test_xdmf_of_a_3d_run_file_without_walls_or_spins(run3, tmp_path):
    path = write_run_file3(tmp_path / "bare.h5", run3)
    with h5py.File(path, "a") as f:
        del f["walls/point"], f["walls/normal"], f["state/orientation"], f["state/omega"]
        f["walls/point"] = np.zeros((0, 3))
        f["walls/normal"] = np.zeros((0, 3))
    root = ET.parse(write_xdmf(path)).getroot()
    assert root.find("./Domain/Grid[@Name='walls']") is None
    names = {a.get("Name") for a in root.find("./Domain/Grid/Grid").findall("Attribute")}
    assert names == {"radius", "mass", "material", "velocity", "angle"}
