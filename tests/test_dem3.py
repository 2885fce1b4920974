"""The 3D kernels (kernels/dem3.py, verlet3.py, law3.py), tested by physics.

- A planar run in 3D is the 2D run (the 2D kernels are the reference: they agree
  with LAMMPS and with an independent model).
- A 2D run turned by a rotation into a general 3D frame is the same run turned
  (the model has no preferred axes; this moves the walls, the normal's turning and
  the tangential spring's transport out of the xy plane).
- Without walls, momentum and angular momentum (orbital plus spin, with the exact
  torque arm R - d/2) are conserved; the ledger closes with sliding and damping.
- The Hertz collision's largest overlap; a free bead's orientation; the integrators'
  orders of convergence in 3D.
"""

import dataclasses
import math

import numpy as np
import pytest

import granchan
from granchan.model.config import load_config
from granchan.model.geometry import build_packing
from granchan.simulation import simulate

R = 9.525e-3


def lift(packing, rotation=None):
    """A 2D packing as the same packing in 3D (z = 0), then turned by ``rotation``."""
    q = np.eye(3) if rotation is None else rotation
    z = lambda a: np.ascontiguousarray(np.column_stack([a.reshape(-1, 2),  # noqa: E731
                                                        np.zeros(len(a))]) @ q.T)
    spin = np.zeros((packing.size, 3))
    spin[:, 2] = packing.omega
    return dataclasses.replace(packing, position=z(packing.position),
                               velocity=z(packing.velocity),
                               omega=np.ascontiguousarray(spin @ q.T),
                               wall_point=z(packing.wall_point),
                               wall_normal=z(packing.wall_normal))


def particles3(config, position, velocity, omega):
    """``config``'s packing (a particles config with as many beads) with 3D states."""
    base = build_packing(config)
    assert base.size == len(position)
    return dataclasses.replace(base, position=np.array(position, float),
                               velocity=np.array(velocity, float),
                               omega=np.array(omega, float),
                               wall_point=np.zeros((0, 3)), wall_normal=np.zeros((0, 3)))


def turn(seed=3):
    """A proper rotation with no special axes."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def relative(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def particles_config(n, extra="", **overrides):
    beads = "".join(f"[[geometry.particle]]\nposition = [{3 * R * k}, 0.0]\n"
                    for k in range(n))
    return load_config(text=f'[geometry]\nkind = "particles"\n{beads}\n{extra}',
                                overrides=overrides)


@pytest.mark.parametrize("name, integrator", [("hex121.toml", "rk4"),
                                              ("hex121.toml", "verlet"),
                                              ("hex121-plastic.toml", "rk4")])
def test_planar_3d_run_is_the_2d_run(name, integrator):
    config = granchan.load_config(f"configs/{name}", overrides={
        "solver.duration": 3e-4, "solver.integrator": integrator})
    flat = simulate(config)
    packing = build_packing(config)
    solid = simulate(config, packing=lift(packing))
    assert solid.complete and solid.position.shape[-1] == 3
    assert relative(solid.sensor_force, flat.sensor_force) < 1e-9
    assert relative(solid.position[..., :2], flat.position) < 1e-9
    assert relative(solid.omega[..., 2], flat.omega) < 1e-9
    assert np.all(solid.position[..., 2] == 0.0) and np.all(solid.omega[..., :2] == 0.0)
    for term in flat.energy:
        assert np.allclose(solid.energy[term], flat.energy[term], rtol=1e-9,
                           atol=1e-9 * flat.initial_energy), term


OBLIQUE = """
[[geometry.particle]]
position = [0.0, 0.009525]
velocity = [1.0, -1.0]
omega = 40.0

[[geometry.particle]]
position = [0.004, 0.030]
velocity = [0.0, -0.5]
omega = -60.0

[[geometry.wall]]
point = [0.0, 0.0]
normal = [0.0, 1.0]

[contact]
friction = 0.3
wall_friction = 0.2
torque_arm = "exact"
"""


@pytest.mark.parametrize("integrator", ["rk4", "verlet"])
def test_a_turned_2d_run_is_the_3d_run_turned(integrator):
    """Oblique sphere-sphere and sphere-wall impacts with spin and friction (the 2D
    impacts of Chung & Ooi's tests) in a frame turned about no special axis."""
    config = load_config(text='[geometry]\nkind = "particles"\n' + OBLIQUE,
                                  overrides={"solver.duration": 3e-4,
                                             "solver.integrator": integrator})
    flat = simulate(config)
    q = turn()
    solid = simulate(config, packing=lift(build_packing(config), q))
    assert solid.complete
    back = lambda a: a @ q  # noqa: E731  (rows r -> q^T r)
    v = back(solid.velocity)
    w = back(solid.omega)
    assert relative(v[..., :2], flat.velocity) < 1e-9
    assert np.max(np.abs(v[..., 2])) < 1e-9 * np.max(np.abs(flat.velocity))
    assert relative(w[..., 2], flat.omega) < 1e-9
    assert np.max(np.abs(w[..., :2])) < 1e-9 * np.max(np.abs(flat.omega))
    assert relative(back(solid.position)[..., :2], flat.position) < 1e-9
    for term in ("translational_kinetic", "rotational_kinetic", "friction_loss",
                 "tangential_damping_loss", "normal_damping_loss"):
        assert np.allclose(solid.energy[term], flat.energy[term], rtol=1e-8,
                           atol=1e-9 * flat.initial_energy), term
    assert flat.energy["friction_loss"][-1] > 0.0  # the contacts slid


def cluster(arm="exact", integrator="rk4", dt=1e-8, duration=1.5e-4):
    """Five beads meeting obliquely in 3D, spinning about x, y and z; no walls."""
    config = particles_config(5, '[contact]\nfriction = 0.3\ntorque_arm = "%s"\n' % arm,
                              **{"solver.dt": dt, "solver.duration": duration,
                                 "solver.integrator": integrator, "solver.sensor_every": 10,
                                 "solver.output_every": 10})
    position = [[0, 0, 0], towards(1.002, [1, 0.15, -0.1]), towards(1.001, [-0.05, 1, 0.2]),
                towards(1.003, [0.1, -0.25, -1]), towards(1.004, [-0.6, -0.6, 0.6])]
    velocity = [[0.6, 0.2, -0.1], [-0.5, 0.1, 0.3], [0.1, -0.7, 0.0], [0.0, 0.2, 0.6],
                [0.3, 0.35, -0.3]]
    omega = [[80, -30, 10], [-20, 50, 40], [0, 0, -90], [60, 0, 0], [10, 20, 30]]
    packing = particles3(config, position, velocity, omega)
    return config, packing, simulate(config, packing=packing)


def towards(gap, direction):
    """A bead centre at ``gap`` x 2R from the origin along ``direction``."""
    u = np.asarray(direction, float)
    return list(gap * 2 * R * u / np.linalg.norm(u))


def momenta(run, k):
    m = run.packing.mass[:, None]
    p = (m * run.velocity[k]).sum(axis=0)
    orbital = (m * np.cross(run.position[k], run.velocity[k])).sum(axis=0)
    spin = (run.packing.inertia[:, None] * run.omega[k]).sum(axis=0)
    return p, orbital + spin


def test_momentum_and_angular_momentum_are_conserved_without_walls():
    _, packing, run = cluster()
    assert run.complete and run.energy["friction_loss"][-1] > 0.0
    assert run.energy["normal_elastic"].max() > 0.0
    scale_p = float(np.max(np.linalg.norm(packing.mass[:, None] * packing.velocity, axis=1)))
    p0, l0 = momenta(run, 0)
    worst_p = max(np.linalg.norm(momenta(run, k)[0] - p0) for k in range(len(run.time)))
    worst_l = max(np.linalg.norm(momenta(run, k)[1] - l0) for k in range(len(run.time)))
    scale_l = scale_p * 4 * R
    assert worst_p < 1e-12 * scale_p
    assert worst_l < 1e-9 * scale_l
    # with the paper's arm R the torques do not balance the tangential forces' moment
    _, _, paper = cluster(arm="paper")
    drift = max(np.linalg.norm(momenta(paper, k)[1] - l0) for k in range(len(paper.time)))
    assert drift > 100 * worst_l


def test_the_ledger_closes_in_3d_with_sliding_and_damping():
    config, packing, run = cluster()
    assert run.closure_error < 1e-9
    assert run.energy["friction_loss"][-1] > 1e-4 * run.initial_energy
    _, _, verlet = cluster(integrator="verlet")
    assert verlet.closure_error < 1e-5


def test_hertz_head_on_along_a_skew_axis():
    """The largest overlap of an undamped head-on impact: (5 m* v^2 / (4 A))^(2/5)
    (Johnson, Contact Mechanics, Sec. 11.4), and the beads rebound with their speeds."""
    config = particles_config(2, "[contact]\naxial_damping = 0.0\nrotational_damping = 0.0\n",
                              **{"solver.dt": 2e-9, "solver.duration": 1.2e-4,
                                 "solver.sensor_every": 1})
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    v = 0.7
    packing = particles3(config, [-R * 1.0001 * axis, R * 1.0001 * axis],
                         [v * axis, -v * axis], np.zeros((2, 3)))
    run = simulate(config, packing=packing)
    from granchan.model.contact import pair_coefficients

    a = pair_coefficients(packing.radius, packing.mass, packing.youngs_modulus,
                          packing.poisson_ratio, np.array([0]), np.array([1]), tangential=True,
                          axial_damping=0.0, rotational_damping=0.0, friction=0.1,
                          damping_mass="bead")[0, 0]
    reduced = packing.mass[0] / 2
    deepest = (5 * reduced * (2 * v) ** 2 / (4 * a)) ** 0.4
    assert run.max_overlap_ratio * R == pytest.approx(deepest, rel=1e-4)
    assert np.allclose(run.velocity[-1], [-v * axis, v * axis], rtol=1e-6, atol=1e-9)


def test_a_free_bead_turns_about_its_spin_axis():
    config = particles_config(1, **{"solver.dt": 1e-6, "solver.duration": 1e-3,
                                    "solver.output_every": 100})
    for integrator in ("rk4", "verlet"):
        config = load_config(text=config.toml,
                                      overrides={"solver.integrator": integrator})
        w = np.array([300.0, -200.0, 500.0])
        run = simulate(config, packing=particles3(config, [[0, 0, 0]], [[0, 0, 0]], [w]))
        speed = np.linalg.norm(w)
        half = 0.5 * speed * run.time
        exact = np.column_stack([np.cos(half), np.sin(half)[:, None] * w / speed])
        assert np.allclose(run.orientation[:, 0], exact, atol=1e-9), integrator
        assert np.allclose(np.linalg.norm(run.orientation, axis=-1), 1.0, atol=1e-14)
        angle = np.mod(speed * run.time + np.pi, 2 * np.pi) - np.pi
        assert np.allclose(run.angle[:, 0], np.abs(angle), atol=1e-8)


@pytest.mark.parametrize("integrator, order, steps", [("rk4", 4, (1.6e-7, 8e-8, 1e-8)),
                                                      ("verlet", 2, (8e-8, 4e-8, 5e-9))])
def test_the_integrators_keep_their_order_in_3d(integrator, order, steps):
    """The cluster's final state against a run at a far smaller step; errors shrink by
    2^order when dt halves. Smooth forces: the beads start pressed together and stay so
    (a contact's onset, F ~ d^1.5, would limit RK4 to 2.5: tests/test_rk4.py), and
    nothing slides (friction high) or damps."""
    finals = []
    for dt in steps:  # (RK4's errors at 4e-8 are already near round-off: 5e-12)
        config = particles_config(3, "[contact]\nfriction = 10.0\naxial_damping = 0.0\n"
                                  "rotational_damping = 0.0\n",
                                  **{"solver.dt": dt, "solver.duration": 2e-5,
                                     "solver.integrator": integrator,
                                     "solver.output_every": int(round(2e-5 / dt))})
        packing = particles3(config, [[0, 0, 0], towards(0.9995, [1, 0.2, -0.15]),
                                      towards(0.999, [-0.1, 0.15, 1])],
                             [[0.3, 0.1, 0.2], [-0.4, 0.0, 0.1], [0.0, 0.1, -0.5]],
                             [[50, -20, 10], [0, 30, -40], [-25, 0, 60]])
        run = simulate(config, packing=packing)
        assert run.energy["normal_elastic"].min() > 0.0  # pressed throughout
        finals.append(np.concatenate([run.velocity[-1].ravel(), run.omega[-1].ravel() * R]))
    coarse = np.linalg.norm(finals[0] - finals[2])
    fine = np.linalg.norm(finals[1] - finals[2])
    measured = math.log2(coarse / fine)
    assert abs(measured - order) < 0.4, measured


@pytest.mark.parametrize("name", ["chain64.toml", "hex121.toml", "square.toml",
                                  "precompressed-chain.toml"])
def test_geometry_dimension_3_gives_the_2d_numbers(name):
    """The config route: ``geometry.dimension = 3`` on a 2D config (its packing lifted to
    z = 0 by granchan.model.geometry3; a precompressed one relaxed in its plane) gives the
    2D run's numbers."""
    short = {"solver.duration": 2e-4}
    flat = simulate(load_config(f"configs/{name}", overrides=short))
    solid = simulate(load_config(f"configs/{name}", overrides={**short,
                                                              "geometry.dimension": 3}))
    assert solid.dimension == 3 and flat.dimension == 2
    assert relative(solid.sensor_force, flat.sensor_force) < 1e-9
    assert relative(solid.velocity[..., :2], flat.velocity) < 1e-9
    assert abs(solid.closure_error - flat.closure_error) < 1e-9


FLYING_PAIR = """
[[geometry.particle]]
position = [0.0, 0.0]
velocity = [5.01, 0.3]
omega = 150.0

[[geometry.particle]]
position = [0.01905, 0.0]
velocity = [4.99, 0.3]
omega = -40.0

[contact]
friction = 0.3
"""


def test_a_contact_keeps_its_3d_spring_through_list_rebuilds():
    """Two beads pressed together while flying at 5 m/s: the contact lives through list
    rebuilds, its 3-vector xi carried over; turned into a general frame, the run is the 2D
    run turned (whose carry-over is tested in 2D)."""
    config = load_config(text='[geometry]\nkind = "particles"\n' + FLYING_PAIR,
                         overrides={"solver.duration": 2e-4, "solver.output_every": 20})
    flat = simulate(config)
    q = turn(7)
    solid = simulate(config, packing=lift(build_packing(config), q))
    assert solid.rebuilds >= 2 and flat.rebuilds >= 2
    touching = np.flatnonzero(flat.energy["tangential_elastic"] > 0)
    assert touching.size and flat.sensor_time[touching[-1]] - flat.sensor_time[touching[0]] \
        > 1e-4  # one contact, through the rebuilds
    assert relative((solid.velocity @ q)[..., :2], flat.velocity) < 1e-9
    assert relative((solid.omega @ q)[..., 2], flat.omega) < 1e-9
    assert np.allclose(solid.energy["tangential_elastic"], flat.energy["tangential_elastic"],
                       rtol=1e-8, atol=1e-12 * flat.initial_energy)


@pytest.mark.parametrize("case", ["cluster", "flying pair"])
def test_verlet_fused_steps_change_no_number(case):
    """Velocity Verlet in 3D fuses a step's correction with the next step's kick where no
    sample, output or rebuild reads the corrected state (verlet3.correct_kick3): sampling
    every 7 steps gives, at those steps, the bits of sampling every step (where nothing
    is fused), through Coulomb truncations and list rebuilds."""
    if case == "cluster":
        config, packing, _ = cluster(integrator="verlet", duration=6e-5)
    else:
        config = load_config(text='[geometry]\nkind = "particles"\n' + FLYING_PAIR,
                             overrides={"solver.duration": 1.5e-4,
                                        "solver.integrator": "verlet"})
        packing = lift(build_packing(config), turn(7))
    runs = {}
    for every in (1, 7):
        c = load_config(text=config.toml, overrides={"solver.sensor_every": every,
                                                     "solver.output_every": 7 * 50})
        runs[every] = simulate(c, packing=packing)
    every_step, sparse = runs[1], runs[7]
    assert sparse.complete and sparse.energy["friction_loss"][-1] > 0.0
    assert np.array_equal(every_step.sensor_force[::7], sparse.sensor_force)
    for term in every_step.energy:
        assert np.array_equal(every_step.energy[term][::7], sparse.energy[term]), term
    for name in ("position", "velocity", "omega", "orientation"):
        assert np.array_equal(getattr(every_step, name), getattr(sparse, name)), name
    if case == "flying pair":
        assert sparse.rebuilds >= 1
