"""granchan.model.geometry3 and geometry.dimension: packings in space.

By geometry, not snapshots: the sc, fcc and hcp lattices have their nearest
neighbours at exactly 2R with coordination 6, 12 and 12 inside; the striker
touches the first bead in its way with zero overlap; the walls touch the
outermost beads; every planar kind lifted to z = 0 is its 2D packing; and
``dimension = 2`` (the default) leaves every shipped config as it was.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import STEEL_R

from granchan.errors import ConfigError
from granchan.model.config import load_config
from granchan.model.geometry import build_packing
from granchan.model.geometry3 import lattice_sites

R = STEEL_R
ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.toml"))
PLANAR = [p for p in CONFIGS if load_config(p).geometry.dimension == 2]
COORDINATION = {"sc": 6, "fcc": 12, "hcp": 12}
PER_CELL = {"sc": 1, "fcc": 4, "hcp": 4}


def lattice(kind, cells=(3, 3, 3), extra=""):
    """The packing of a 3D lattice config."""
    return build_packing(load_config(text=f'[geometry]\nkind = "{kind}"\ndimension = 3\n'
                                          f"cells = {list(cells)}\n{extra}"))


def distances(points):
    """(B, B) centre distances [m], inf on the diagonal."""
    d = np.linalg.norm(points[:, None] - points[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return d


def perpendicular(points, aim, direction):
    """Distances [m] of points (B, 3) from the line through aim along the unit direction."""
    offset = points - aim
    return np.linalg.norm(offset - (offset @ direction)[:, None] * direction, axis=1)


# --------------------------------------------------------------------------
# The lattices
# --------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["sc", "fcc", "hcp"])
def test_nearest_neighbours_touch_with_the_lattices_coordination(kind):
    beads = lattice_sites(kind, (4, 4, 4), R)
    d = distances(beads)
    assert d.min() == pytest.approx(2 * R, rel=1e-12)
    touching = np.abs(d - 2 * R) < 1e-9 * R
    coordination = touching.sum(axis=1)
    # interior: every lattice site within 2R of it lies inside the packing's extent
    low, high = beads.min(axis=0), beads.max(axis=0)
    interior = np.all((beads - low > 2 * R * (1 - 1e-9)) & (high - beads > 2 * R * (1 - 1e-9)),
                      axis=1)
    assert interior.sum() >= 8
    assert np.all(coordination[interior] == COORDINATION[kind])
    assert coordination.max() == COORDINATION[kind] and coordination.min() >= 3


def test_hcp_stacks_close_packed_layers_abab_along_z():
    beads = lattice_sites("hcp", (2, 2, 3), R)
    layers = np.unique(beads[:, 2])
    assert np.allclose(np.diff(layers), 2 * math.sqrt(2 / 3) * R, rtol=1e-12)
    xy = [beads[beads[:, 2] == z][:, :2] for z in layers]
    assert np.array_equal(xy[0], xy[2]) and np.array_equal(xy[1], xy[3])  # A B A B ...
    assert not np.isin(xy[1][:, 1], xy[0][:, 1]).any()  # B sits over A's triangle centres


@pytest.mark.parametrize("kind", ["sc", "fcc", "hcp"])
@pytest.mark.parametrize("cells", [(1, 1, 1), (2, 3, 4)])
def test_bead_counts_and_numbering(kind, cells):
    config = load_config(text=f'[geometry]\nkind = "{kind}"\ndimension = 3\n'
                              f"cells = {list(cells)}\n")
    packing = build_packing(config)
    beads = PER_CELL[kind] * math.prod(cells)
    assert config.geometry.beads == beads and packing.size == beads + 1
    x, y, z = packing.position[1:].T
    assert np.array_equal(np.lexsort((z, y, x)), np.arange(beads))  # by x, then y, then z


def test_default_cells_are_4_x_4_x_4():
    config = load_config(text='[geometry]\nkind = "fcc"\ndimension = 3\n')
    assert config.geometry.cells == [4, 4, 4] and config.geometry.box_walls is False
    assert build_packing(config).size == 4 * 64 + 1


@pytest.mark.parametrize("kind", ["sc", "fcc", "hcp"])
def test_packing_contract_in_space(kind):
    packing = lattice(kind, extra="box_walls = true")
    n, w = packing.size, len(packing.wall_point)
    assert packing.dimension == 3
    shapes = {"position": (n, 3), "velocity": (n, 3), "omega": (n, 3), "radius": (n,),
              "mass": (n,), "inertia": (n,), "wall_point": (w, 3), "wall_normal": (w, 3),
              "wall_normal_compliance": (w,), "wall_shear_compliance": (w,)}
    for name, shape in shapes.items():
        value = getattr(packing, name)
        assert value.shape == shape and value.dtype == np.float64, name
        assert value.flags["C_CONTIGUOUS"], name
    assert np.allclose(np.linalg.norm(packing.wall_normal, axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.all(packing.radius == R) and not packing.omega.any()
    assert not packing.velocity[1:].any()


# --------------------------------------------------------------------------
# Striker, sensors, walls
# --------------------------------------------------------------------------
@pytest.mark.parametrize("kind, cells, touched", [
    ("sc", (3, 3, 3), 1), ("sc", (4, 4, 4), 4), ("fcc", (3, 3, 3), 2), ("fcc", (4, 4, 4), 2),
    ("hcp", (3, 3, 3), 2), ("hcp", (2, 3, 4), None)])
def test_striker_moves_along_x_through_the_face_centre_and_just_touches(kind, cells, touched):
    packing = lattice(kind, cells)
    striker, beads = packing.position[0], packing.position[1:]
    assert np.array_equal(packing.velocity[0], [0.55, 0.0, 0.0])
    low, high = beads.min(axis=0), beads.max(axis=0)
    assert striker[1] == 0.5 * (low[1] + high[1]) and striker[2] == 0.5 * (low[2] + high[2])
    gap = np.linalg.norm(beads - striker, axis=1) - 2 * R
    assert abs(gap.min()) < 1e-12 * R  # touching, overlap zero to round-off
    contacts = np.sum(np.abs(gap) < 1e-9 * R)
    assert contacts >= 1 and (touched is None or contacts == touched)
    # the bead it touches is the first its straight path meets: none is nearer along +x
    near = perpendicular(beads, striker, np.array([1.0, 0.0, 0.0])) < 2 * R
    assert np.all(gap[near] > -1e-12 * R) and striker[0] < beads[:, 0].min()


@pytest.mark.parametrize("kind, cells", [("sc", (3, 3, 3)), ("sc", (4, 4, 4)),
                                         ("fcc", (4, 4, 4)), ("hcp", (3, 3, 3))])
def test_auto_sensors_are_the_beads_nearest_the_striker_line_in_order_of_x(kind, cells):
    packing = lattice(kind, cells)
    line = perpendicular(packing.position[1:], packing.position[0], np.array([1.0, 0.0, 0.0]))
    sensors = packing.sensors
    assert len(sensors) >= cells[0]
    assert np.all(np.abs(line[sensors - 1] - line.min()) < 1e-9 * R)
    others = np.setdiff1d(np.arange(1, packing.size), sensors)
    assert np.all(line[others - 1] > line.min() + 1e-6 * R)
    assert np.all(np.diff(packing.position[sensors, 0]) >= 0)


def test_sensors_of_an_odd_sc_crystal_are_its_central_row_and_fcc_rows_pass_at_r():
    sc = lattice("sc", (5, 3, 3))
    assert np.array_equal(sc.sensors, [5, 14, 23, 32, 41])  # the centre (y, z) row
    assert np.all(sc.position[sc.sensors, 1:] == sc.position[0, 1:])
    fcc = lattice("fcc", (4, 4, 4))
    line = perpendicular(fcc.position[fcc.sensors], fcc.position[0], np.array([1.0, 0, 0]))
    assert np.allclose(line, R, rtol=1e-12) and len(fcc.sensors) == 16


def test_explicit_sensor_beads_are_kept():
    packing = lattice("fcc", extra="[sensors]\nbeads = [1, 50, 108]")
    assert list(packing.sensors) == [1, 50, 108]
    with pytest.raises(ConfigError, match="bead 109 does not exist"):
        lattice("fcc", extra="[sensors]\nbeads = [109]")


@pytest.mark.parametrize("kind", ["sc", "fcc", "hcp"])
def test_box_walls_touch_the_outer_beads_on_five_faces(kind):
    packing = lattice(kind, (3, 2, 4), extra="box_walls = true")
    normals = packing.wall_normal
    assert normals.tolist() == [[0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [-1, 0, 0]]
    gaps = np.array([(packing.position - p) @ n - packing.radius
                     for p, n in zip(packing.wall_point, normals)])
    assert np.all(np.abs(gaps[:, 1:].min(axis=1)) < 1e-12 * R)  # each touches a bead
    assert np.all(gaps > -1e-12 * R)  # the striker included: the -x face is open
    e, nu = 210e9, 0.27
    assert np.allclose(packing.wall_normal_compliance, (1 - nu**2) / e, rtol=1e-12)
    assert np.all(packing.wall_shear_compliance > 0)


def test_end_wall_alone_closes_the_far_x_face():
    packing = lattice("fcc", extra='end = "wall"')
    assert packing.wall_normal.tolist() == [[-1.0, 0.0, 0.0]]
    assert packing.wall_point[0, 0] == pytest.approx(packing.position[:, 0].max() + R)


def test_a_larger_striker_of_another_material_touches_the_first_bead():
    packing = lattice("fcc", extra='[striker]\nmaterial = "stainless-steel"\nradius = 0.015')
    assert packing.radius[0] == 0.015 and packing.position[0, 0] < 0
    gap = np.linalg.norm(packing.position[1:] - packing.position[0], axis=1) - (0.015 + R)
    assert abs(gap.min()) < 1e-12 * R
    assert packing.position[0, 1] == pytest.approx(packing.position[1:, 1].mean(), rel=1e-12)
    assert packing.material_names == ("stainless-steel", "default")


def test_a_striker_at_an_angle_moves_in_the_x_y_plane_and_just_touches():
    packing = lattice("sc", (4, 5, 5), extra="[striker]\nangle_degrees = 20.0")
    direction = np.array([math.cos(math.radians(20.0)), math.sin(math.radians(20.0)), 0.0])
    assert np.allclose(packing.velocity[0], 0.55 * direction, rtol=1e-15, atol=0)
    gap = np.linalg.norm(packing.position[1:] - packing.position[0], axis=1) - 2 * R
    assert abs(gap.min()) < 1e-12 * R and packing.position[0, 2] == 4 * R  # z: the centre


# --------------------------------------------------------------------------
# The plane lifted into space; dimension 2 unchanged
# --------------------------------------------------------------------------
@pytest.mark.parametrize("path", PLANAR, ids=[p.stem for p in PLANAR])
def test_planar_kinds_in_space_are_their_packing_at_z_0(path):
    flat = build_packing(load_config(path))
    if load_config(path).geometry.kind == "particles":  # explicit tables: 3D takes 3-vectors
        with pytest.raises(ConfigError, match=r"position: expected 3 numbers, got 2"):
            load_config(path, ["geometry.dimension=3"])
        return
    lifted = build_packing(load_config(path, ["geometry.dimension=3"]))
    assert lifted.dimension == 3 and flat.dimension == 2
    for name in ("position", "velocity", "wall_point", "wall_normal"):
        value, planar = getattr(lifted, name), getattr(flat, name)
        assert value.shape == (len(planar), 3) and value.flags["C_CONTIGUOUS"]
        assert np.array_equal(value[:, :2], planar) and not value[:, 2].any(), name
    assert np.array_equal(lifted.omega, np.column_stack([0 * flat.omega, 0 * flat.omega,
                                                         flat.omega]))
    for field in dataclasses.fields(flat):
        if field.name not in ("position", "velocity", "omega", "wall_point", "wall_normal"):
            a, b = getattr(lifted, field.name), getattr(flat, field.name)
            assert (np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b), field.name


@pytest.mark.parametrize("path", PLANAR, ids=[p.stem for p in PLANAR])
def test_dimension_2_is_the_default_and_changes_nothing(path):
    config = load_config(path)
    assert config.geometry.dimension == 2 and "dimension" not in config.toml
    default = build_packing(config)
    explicit = build_packing(load_config(path, ["geometry.dimension=2"]))
    n, w = default.size, len(default.wall_point)
    assert default.position.shape == (n, 2) and default.omega.shape == (n,)
    assert default.wall_point.shape == (w, 2) and default.wall_normal.shape == (w, 2)
    for field in dataclasses.fields(default):
        a, b = getattr(default, field.name), getattr(explicit, field.name)
        assert (np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b), field.name


def test_the_chain_in_space_is_the_chain():
    flat = build_packing(load_config(text='[geometry]\nkind = "chain"\nbeads = 10'))
    lifted = build_packing(load_config(text='[geometry]\nkind = "chain"\nbeads = 10\n'
                                            "dimension = 3"))
    assert np.array_equal(lifted.position[:, 0], 2 * R * (np.arange(11) - 1.0))
    assert np.array_equal(lifted.position[:, 0], flat.position[:, 0])
    assert np.array_equal(lifted.sensors, flat.sensors)


# --------------------------------------------------------------------------
# kind = "particles" in space
# --------------------------------------------------------------------------
PARTICLES3 = """
[geometry]
kind = "particles"
dimension = 3
[[geometry.particle]]
position = [-0.03, 0.0, 0.001]
velocity = [1.0, 0.0, 0.0]
omega = [0.0, 5.0, 0.0]
[[geometry.particle]]
position = [0.0, 0.0, 0.0]
[[geometry.wall]]
point = [0.0, 0.0, -0.02]
normal = [0.0, 0.0, 2.0]
"""


def test_particles_in_space_take_3_vectors():
    config = load_config(text=PARTICLES3)
    packing = build_packing(config)
    assert packing.dimension == 3
    assert packing.position.tolist() == [[-0.03, 0.0, 0.001], [0.0, 0.0, 0.0]]
    assert packing.velocity.tolist() == [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    assert packing.omega.tolist() == [[0.0, 5.0, 0.0], [0.0, 0.0, 0.0]]
    assert packing.wall_normal.tolist() == [[0.0, 0.0, 1.0]]  # normalised
    assert packing.wall_point.shape == (1, 3) and packing.omega.flags["C_CONTIGUOUS"]
    assert load_config(text=config.toml).resolved == config.resolved


@pytest.mark.parametrize("old, new, message", [
    ("position = [0.0, 0.0, 0.0]", "position = [0.0, 0.0]", "geometry.particle[1].position"),
    ("velocity = [1.0, 0.0, 0.0]", "velocity = [1.0, 0.0]", "geometry.particle[0].velocity"),
    ("omega = [0.0, 5.0, 0.0]", "omega = [5.0]", "geometry.particle[0].omega"),
    ("omega = [0.0, 5.0, 0.0]", "omega = 5.0", "geometry.particle[0].omega"),
    ("point = [0.0, 0.0, -0.02]", "point = [0.0, -0.02]", "geometry.wall[0].point"),
    ("normal = [0.0, 0.0, 2.0]", "normal = [0.0, 1.0]", "geometry.wall[0].normal"),
])
def test_a_vector_of_the_wrong_length_names_the_file_key_and_length(write_config, old, new,
                                                                    message):
    path = write_config(PARTICLES3.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    text = str(err.value)
    assert text.startswith(f"{path}: {message}") and "expected 3 numbers" in text
    assert "\n" not in text


def test_a_3_vector_in_the_plane_says_which_dimension_it_needs():
    with pytest.raises(ConfigError, match=r"position: expected 2 numbers, got 3 \(3 numbers "
                                          r"need geometry.dimension = 3\)"):
        load_config(text=PARTICLES3.replace("dimension = 3", "dimension = 2"))


@pytest.mark.parametrize("old, new, message", [
    ("position = [0.0, 0.0, 0.0]", "position = [-0.03, 0.0, 0.015]", "particles 0 and 1 overlap"),
    ("point = [0.0, 0.0, -0.02]", "point = [0.0, 0.0, -0.005]", r"geometry.wall\[0\]: particle"),
])
def test_overlaps_in_space_are_found(old, new, message):
    with pytest.raises(ConfigError, match=message):
        build_packing(load_config(text=PARTICLES3.replace(old, new)))


# --------------------------------------------------------------------------
# Config errors and the shipped 3D config
# --------------------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ('[geometry]\nkind = "fcc"', 'geometry.kind: "fcc" is a 3D lattice; expected '
                                 "geometry.dimension = 3, got 2"),
    ('[geometry]\nkind = "sc"\ndimension = 3\nbeads = 8', "geometry.beads: not used with"),
    ('[geometry]\nkind = "hcp"\ndimension = 3\ncells = [2, 2]',
     "geometry.cells: expected 3 numbers, got 2"),
    ('[geometry]\nkind = "hcp"\ndimension = 3\ncells = [2, 0, 2]',
     r"geometry.cells\[1\]: expected a value >= 1"),
    ('[geometry]\nkind = "square"\ncells = [2, 2, 2]', 'geometry.cells: only used with kind = "fcc"'),
    ('[geometry]\nkind = "chain"\ndimension = 3\nbox_walls = true', "geometry.box_walls: only"),
    ('[geometry]\ndimension = 1', "geometry.dimension: expected one of 2, 3, got 1"),
    ('[geometry]\nkind = "fcc"\ndimension = 3\nend = "wall"\n[precompression]\nforce = 20.0',
     "precompression.force: in 3D precompression is for the planar kinds only"),
])
def test_config_errors_are_one_line(text, message):
    with pytest.raises(ConfigError, match=message) as err:
        build_packing(load_config(text=text))
    assert "\n" not in str(err.value)


def test_fcc_impact_config():
    config = load_config(ROOT / "configs" / "fcc-impact.toml")
    assert load_config(text=config.toml).resolved == config.resolved
    assert config.geometry.kind == "fcc" and config.geometry.cells == [4, 4, 4]
    packing = build_packing(config)
    assert packing.size == 257 and packing.dimension == 3 and len(packing.wall_point) == 0
    assert config.striker.velocity == 0.55 and config.solver.dt == 1e-7
    assert config.contact.tangential and config.contact.friction == 0.099
    assert len(packing.sensors) == 16
