"""granchan lammps in 3D: the deck of a 3D packing, and the installed LAMMPS running it.

The 3D geometries come from another room (issue 24), so the packings here
are test_lammps.py's 2D set-ups turned into 3D by a rotation: a collision in
a plane of any orientation is the same collision, so LAMMPS's 3D run,
rotated back, must give granchan's 2D run (velocity Verlet at the same dt).
One rotation takes the plane's y axis to z (the walls become zplane walls,
fix wall/gran), the other is oblique (plane-region walls, fix
wall/gran/region; every spin has three components).
"""

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from test_lammps import _contact_time, _pair, _wall, needs_lammps

from granchan.io import lammps_deck
from granchan.io.lammps import export_deck, read_lammps_output, run_deck
from granchan.model.config import load_config
from granchan.model.geometry import build_packing
from granchan.simulation import simulate

# (x, y, z) -> (x, -z, y): the plane's y axis becomes z, its spin axis z becomes -y
QUARTER_TURN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _rotation(axis, angle):
    """Rodrigues' rotation matrix about the unit ``axis`` by ``angle`` [rad]."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross


OBLIQUE = _rotation([1.0, 2.0, 3.0], 0.7)
ROTATIONS = pytest.mark.parametrize("rotation", [QUARTER_TURN, OBLIQUE],
                                    ids=["zplane", "oblique"])


def lifted(packing, rotation):
    """The 2D packing in the plane of ``rotation`` (3, 3): x, y -> R (x, y, 0), spin -> R e_z w."""
    def turn(v):
        v = np.asarray(v, float).reshape(-1, 2)
        return np.column_stack([v, np.zeros(len(v))]) @ rotation.T
    return replace(packing, position=turn(packing.position), velocity=turn(packing.velocity),
                   omega=np.outer(packing.omega, rotation[:, 2]),
                   wall_point=turn(packing.wall_point), wall_normal=turn(packing.wall_normal))


def flattened(vectors, rotation):
    """(..., 3) vectors back in the 2D plane: the first two components of R^T v."""
    return (vectors @ rotation)[..., :2]


def _deck(tmp_path, text, rotation, overrides=()):
    config = load_config(text=text, overrides=overrides)
    packing = lifted(build_packing(config), rotation)
    return config, packing, export_deck(config, tmp_path, packing)


def _numbers(line):
    return np.array(line.split(), float)


def test_deck_of_a_3d_packing(tmp_path):
    text = _wall((0.0, 1.0)).replace("[contact]", """[[geometry.wall]]
point = [-0.1, 0.0]
normal = [1.0, 0.0]
[[geometry.wall]]
point = [0.1, 0.2]
normal = [-0.6, -0.8]
[contact]""")
    config, packing, deck = _deck(tmp_path, text, QUARTER_TURN)
    script = deck.script.read_text()
    lines = script.splitlines()
    assert "dimension 3" in lines and "boundary m m m" in lines
    assert "enforce2d" not in script
    assert "dump state all custom 1 state.dump id x y z vx vy vz omegax omegay omegaz" in lines
    assert "#  - 3D: LAMMPS tracks no orientation" in script
    # walls: y = -2R becomes z = -2R (normal +z); x = -0.1 stays an x plane; the third is
    # oblique: a plane region through its point, normal with three components
    walls = [line for line in lines if line.startswith(("fix wall", "region wall"))]
    assert all(w.endswith(" zplane -0.01905 NULL") for w in walls if "wall0_" in w)
    assert all(w.endswith(" xplane -0.1 NULL") for w in walls if "wall1_" in w)
    (region,) = [w for w in walls if w.startswith("region wall2 ")]
    words = region.split()
    assert words[2] == "plane" and words[-2:] == ["side", "in"]
    np.testing.assert_array_equal(np.array(words[3:9], float),
                                  [*packing.wall_point[2], *packing.wall_normal[2]])
    assert any(w.startswith("fix wall2_type1_0 type1 wall/gran/region granular ") for w in walls)
    # the contact law is the 2D deck's, word for word
    flat = export_deck(config, tmp_path / "flat").script.read_text().splitlines()
    laws = lambda ls: [re.sub(r" (xplane|yplane|zplane|region).*", "", line)  # noqa: E731
                       for line in ls if line.startswith(("pair_", "fix wall"))]
    assert laws(lines) == laws(flat)
    # the data file: a box with z extents holding the beads, z, the spin's three components
    data = deck.data.read_text().splitlines()
    box = np.array([_numbers(line.rsplit(" ", 2)[0]) for line in data
                    if line.endswith(("xlo xhi", "ylo yhi", "zlo zhi"))])
    assert box.shape == (3, 2)
    assert np.all(box[:, 0] < packing.position.min(axis=0))
    assert np.all(box[:, 1] > packing.position.max(axis=0))
    first = data.index("Atoms # sphere") + 2
    atoms = np.array([_numbers(line) for line in data[first:first + packing.size]])
    np.testing.assert_array_equal(atoms[:, 4:7], packing.position)
    velocities = np.array([_numbers(line) for line in data[data.index("Velocities") + 2:]])
    np.testing.assert_array_equal(velocities[:, 1:4], packing.velocity)
    np.testing.assert_array_equal(velocities[:, 4:7], packing.omega)
    assert packing.omega[0] @ [0.0, -1.0, 0.0] == 20.0   # the spin about z is now about -y


def _lammps_2d(config, folder):
    deck = export_deck(config, folder)
    run_deck(deck.folder)
    return read_lammps_output(config, deck.folder, deck.packing)


def _momentum(run):
    return np.einsum("n,tnk->tk", run.packing.mass, run.velocity)


@ROTATIONS
@needs_lammps
def test_head_on_collision_in_3d_matches_granchan(tmp_path, rotation):
    config, packing, deck = _deck(tmp_path, _pair(), rotation)
    if rotation is OBLIQUE:  # the sensor reads x-forces: a chain along x only
        packing = replace(packing, sensors=np.zeros(0, np.int64))
        deck = export_deck(config, tmp_path, packing)
    run_deck(deck.folder)
    lammps = read_lammps_output(config, deck.folder, packing)
    granchan = simulate(config)
    assert lammps.position.shape == granchan.position.shape[:2] + (3,)
    assert lammps.omega.shape == lammps.position.shape
    assert np.isnan(lammps.orientation).all() and lammps.orientation.shape[-1] == 4
    # momentum is conserved through the collision, in all three components
    momentum = _momentum(lammps)
    scale = np.linalg.norm(momentum[0])
    np.testing.assert_allclose(momentum, momentum[0] + 0 * momentum, atol=1e-12 * scale)
    # LAMMPS's own 2D run of the same collision, to round-off (of the rotation)
    flat = _lammps_2d(config, tmp_path / "flat")
    np.testing.assert_allclose(flattened(lammps.velocity, rotation), flat.velocity,
                               rtol=0, atol=1e-10 * 0.55)
    np.testing.assert_allclose(flattened(lammps.position, rotation), flat.position,
                               rtol=0, atol=1e-15)
    # and granchan's, to the dashpots' half-step velocity (docs/lammps.md): first order in dt
    np.testing.assert_allclose(flattened(lammps.velocity, rotation), granchan.velocity,
                               rtol=0, atol=1e-5 * 0.55)
    out_of_plane = lammps.position @ rotation[:, 2]
    np.testing.assert_allclose(out_of_plane, 0.0, atol=1e-15)
    assert granchan.velocity[-1, 1, 0] > 0.5 and abs(granchan.velocity[-1, 0, 0]) < 0.05
    if len(packing.sensors):
        peak_l, peak_g = lammps.sensor_force[:, 0].max(), granchan.sensor_force[:, 0].max()
        assert peak_l == pytest.approx(peak_g, rel=1e-4) and peak_g > 100.0


@ROTATIONS
@needs_lammps
def test_spinning_wall_impact_in_3d_matches_granchan(tmp_path, rotation):
    """test_lammps's oblique spinning impact on a wall, with friction, Eq 16 stiffness and
    tangential damping, in a rotated plane: a zplane wall (fix wall/gran) or an oblique
    one (fix wall/gran/region)."""
    overrides = ["contact.rotational_damping=0.06375"]
    config, packing, deck = _deck(tmp_path, _wall((0.0, 1.0)), rotation, overrides)
    script = deck.script.read_text()
    assert ("zplane" in script) == (rotation is QUARTER_TURN)
    assert ("wall/gran/region" in script) == (rotation is OBLIQUE)
    run_deck(deck.folder)
    lammps = read_lammps_output(config, deck.folder, packing)
    granchan = simulate(config)
    mass, dt = granchan.packing.mass[0], config.solver.dt
    n2 = np.array([0.0, 1.0])
    velocity = flattened(lammps.velocity[:, 0], rotation)
    force_l = mass * np.diff(velocity @ n2) / dt
    force_g = mass * np.diff(granchan.velocity[:, 0] @ n2) / dt
    assert force_l.max() == pytest.approx(force_g.max(), rel=1e-4)
    overlap_l = 9.525e-3 - (flattened(lammps.position[:, 0], rotation)
                            - granchan.packing.wall_point[0]) @ n2
    overlap_g = 9.525e-3 - (granchan.position[:, 0] - granchan.packing.wall_point[0]) @ n2
    assert _contact_time(granchan.time, overlap_l) == pytest.approx(
        _contact_time(granchan.time, overlap_g), rel=1e-4)
    # the spin stays about the plane's normal, and changes as granchan's does
    spin = lammps.omega[:, 0] @ rotation
    np.testing.assert_allclose(spin[:, :2], 0.0, atol=1e-9 * 20.0)
    assert abs(granchan.omega[-1, 0] - 20.0) > 1.0
    assert spin[-1, 2] == pytest.approx(granchan.omega[-1, 0], rel=1e-3)


def test_3d_dump_reader(tmp_path):
    """read_states takes the 3D columns back by atom id, whatever their order."""
    from granchan.io.lammps_dumps import read_states

    rows = {1: "2 1 2 3 4 5 6 7 8 9", 0: "1 -1 -2 -3 -4 -5 -6 -7 -8 -9"}
    text = ""
    for step in (0, 5):
        text += (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS mm mm mm\n"
                 "-1 1\n-1 1\n-1 1\nITEM: ATOMS id x y z vx vy vz omegax omegay omegaz\n"
                 f"{rows[1]}\n{rows[0]}\n")
    (tmp_path / "state.dump").write_text(text)
    position, velocity, omega = read_states(tmp_path / "state.dump", 2, np.array([0, 5]), 3)
    expected = np.array([[-1, -2, -3], [1, 2, 3]], float)
    for t in range(2):
        np.testing.assert_array_equal(position[t], expected)
        np.testing.assert_array_equal(velocity[t], expected + 3 * np.sign(expected))
        np.testing.assert_array_equal(omega[t], expected + 6 * np.sign(expected))


def test_3d_dashpot_force_is_the_2d_one_in_its_plane():
    """The 3D dashpot x-force of a split law (read back when LAMMPS cannot report it)
    equals the 2D one for motion in the x-y plane."""
    from granchan.io.lammps_dumps import dashpot_x_force

    config = load_config(text=_pair(), overrides=["contact.rotational_damping=0.06375"])
    flat = build_packing(config)
    table = lammps_deck.dashpot_table(config, flat)
    i, j = np.array([1]), np.array([0])
    state2 = np.array([[0.0, 0.0, -0.1, 0.02, 30.0], [0.019, 0.001, 0.2, -0.05, -12.0]])
    state3 = np.array([[0.0, 0.0, 0.0, -0.1, 0.02, 0.0, 0.0, 0.0, 30.0],
                       [0.019, 0.001, 0.0, 0.2, -0.05, 0.0, 0.0, 0.0, -12.0]])
    flat_force = dashpot_x_force(i, j, state2, flat, table)
    lifted_force = dashpot_x_force(i, j, state3, lifted(flat, np.eye(3)), table)
    assert flat_force[0] != 0.0
    np.testing.assert_allclose(lifted_force, flat_force, rtol=1e-14)


@needs_lammps
def test_glancing_split_law_sensor_reads_as_in_2d(tmp_path):
    """A glancing, tangentially damped collision (the split law: the sensor's dashpot part
    is read back from the 3D sensing dump) gives the 2D deck's sensor force."""
    text = _pair().replace("velocity = [0.55, 0.0]", "velocity = [0.55, 0.12]")
    overrides = ["contact.rotational_damping=0.06375", "contact.friction=0.3"]
    config, packing, deck = _deck(tmp_path, text, QUARTER_TURN, overrides)
    assert "sensing.dump" in deck.script.read_text()
    run_deck(deck.folder)
    lammps = read_lammps_output(config, deck.folder, packing)
    flat = _lammps_2d(config, tmp_path / "flat")
    peak = flat.sensor_force.max()
    assert peak > 100.0
    np.testing.assert_allclose(lammps.sensor_force, flat.sensor_force, rtol=0,
                               atol=1e-9 * peak)
    spin = lammps.omega @ QUARTER_TURN
    assert np.abs(flat.omega[-1]).max() > 1.0              # the contact set them spinning
    np.testing.assert_allclose(spin[..., 2], flat.omega, rtol=0, atol=1e-9)


@ROTATIONS
@needs_lammps
def test_granchans_3d_kernel_agrees_with_lammps_in_3d(tmp_path, rotation):
    """The spinning wall impact in 3D, both codes: granchan's 3D kernel and the 3D deck,
    to test_lammps.py's tolerances for 2D."""
    overrides = ["contact.rotational_damping=0.06375"]
    config, packing, deck = _deck(tmp_path, _wall((0.0, 1.0)), rotation, overrides)
    run_deck(deck.folder)
    lammps = read_lammps_output(config, deck.folder, packing)
    granchan = simulate(config, packing=packing)
    assert granchan.position.shape == lammps.position.shape
    normal, dt = rotation[:, 1], config.solver.dt
    mass = packing.mass[0]
    force = {name: mass * np.diff(run.velocity[:, 0] @ normal) / dt
             for name, run in (("lammps", lammps), ("granchan", granchan))}
    assert force["lammps"].max() == pytest.approx(force["granchan"].max(), rel=1e-4)
    overlap = {name: 9.525e-3 - (run.position[:, 0] - packing.wall_point[0]) @ normal
               for name, run in (("lammps", lammps), ("granchan", granchan))}
    assert _contact_time(granchan.time, overlap["lammps"]) == pytest.approx(
        _contact_time(granchan.time, overlap["granchan"]), rel=1e-4)
    axis = rotation[:, 2]
    assert abs(granchan.omega[-1, 0] @ axis - 20.0) > 1.0
    assert lammps.omega[-1, 0] @ axis == pytest.approx(granchan.omega[-1, 0] @ axis, rel=1e-3)


@needs_lammps
def test_fcc_impact_with_box_walls_agrees_with_granchan(tmp_path):
    """configs/fcc-impact.toml with its five box walls (yplane and zplane walls, an x wall behind): the full model,
    257 beads, sensor peaks within 5e-3 (measured 1.8e-3 at most, 4e-4 the median: the
    2D split-law differences, docs/lammps.md, over many more contacts)."""
    from pathlib import Path

    from granchan.io.lammps import lammps_experiment
    from granchan.io.runfile import read_run

    path = Path(__file__).resolve().parents[1] / "configs" / "fcc-impact.toml"
    config = load_config(path, overrides=["geometry.box_walls=true"])
    _, written, _ = lammps_experiment(config, tmp_path, run=True)
    lammps, granchan = read_run(written), simulate(config)
    script = (tmp_path / lammps_deck.DECK).read_text()
    assert "dimension 3" in script and "zplane" in script and "yplane" in script
    assert lammps.position.shape == granchan.position.shape
    peaks_l, peaks_g = lammps.sensor_force.max(axis=0), granchan.sensor_force.max(axis=0)
    assert peaks_g[0] > 100.0
    np.testing.assert_allclose(peaks_l, peaks_g, rtol=5e-3)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _cluster_text():
    """A striker spinning about x, y and z meets a cluster of three touching beads, each
    spinning about its own axis; friction, normal and tangential damping; no walls."""
    d = 2 * 9.525e-3
    first = 1.0005 * d * _unit([1.0, 0.3, 0.2])
    beads = [(np.zeros(3), [0.6, 0.05, -0.03], [30.0, -20.0, 40.0]),
             (first, [0.0, 0.0, 0.0], [-15.0, 10.0, 25.0]),
             (first + d * _unit([0.5, -0.8, 0.3]), [0.0, 0.0, 0.0], [-10.0, 25.0, 5.0]),
             (first + d * _unit([0.4, 0.2, -0.9]), [0.0, 0.0, 0.0], [20.0, 0.0, -30.0])]
    text = '[geometry]\nkind = "particles"\ndimension = 3\n'
    for position, velocity, omega in beads:
        text += (f"[[geometry.particle]]\nposition = {[float(x) for x in position]}\n"
                 f"velocity = {velocity}\nomega = {omega}\n")
    return text + """
[sensors]
beads = []
[contact]
friction = 0.3
axial_damping = 6.313e-3
rotational_damping = 6.375e-2
[solver]
integrator = "verlet"
duration = 1.5e-4
output_every = 50
"""


@needs_lammps
def test_an_oblique_cluster_impact_agrees_with_lammps_in_3d(tmp_path):
    """Issue 24's LAMMPS 3D test: an oblique impact on a small cluster with spins about
    x, y and z (pair_style granular, hertz/material-equivalent hertz, damping tsuji,
    tangential mindlin; the 3D deck of granchan lammps), final velocities within 1e-3
    and spins within 1e-2 of the largest."""
    from granchan.io.lammps import lammps_experiment
    from granchan.io.runfile import read_run

    config = load_config(text=_cluster_text(), name="cluster")
    _, written, _ = lammps_experiment(config, tmp_path, run=True)
    lammps, granchan = read_run(written), simulate(config)
    assert "dimension 3" in (tmp_path / lammps_deck.DECK).read_text()
    assert granchan.energy["friction_loss"][-1] > 0.0  # contacts slid
    moved = granchan.velocity[-1, 1:]
    assert np.all(np.linalg.norm(moved, axis=1) > 0.01)  # every bead of the cluster was hit
    speed = np.abs(granchan.velocity[-1]).max()
    spin = np.abs(granchan.omega[-1]).max()
    assert np.abs(lammps.velocity[-1] - granchan.velocity[-1]).max() <= 1e-3 * speed
    assert np.abs(lammps.omega[-1] - granchan.omega[-1]).max() <= 1e-2 * spin
    # the spins changed by far more than the tolerance: the tangential law is tested
    assert np.abs(granchan.omega[-1] - granchan.omega[0]).max() > 0.1 * spin
