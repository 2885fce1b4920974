"""granchan.simulation, the whole time loop: solver.integrator = "verlet" against RK4,
solver.threads on a single run, and the conservation laws (the energy ledger, linear and
angular momentum)."""

import h5py
import numpy as np
import pytest

from conftest import STEEL_M, STEEL_R, WIDE_PACKING, invoke, run_text

import granchan.loop as loop_module
from granchan.model.config import load_config
from granchan.errors import ConfigError
from granchan.model.geometry import build_packing
from granchan.kernels import dem
from granchan.io.runfile import write_run
from granchan.simulation import _Contacts, simulate

CHANNEL = """
[geometry]
kind = "hex-channel"
beads = 36
[solver]
dt = 5e-8
duration = 6e-4
output_every = 400
"""

WIDE = WIDE_PACKING

VERLET = ["solver.integrator=verlet"]
THREADED = ["solver.threads=2"]


def peak_forces(result):
    return result.sensor_force.max(axis=0)


def test_verlet_peak_forces_and_ledger_match_rk4():
    rk4 = run_text(CHANNEL)
    verlet = run_text(CHANNEL, VERLET)
    assert verlet.complete and verlet.extras["integrator"] == "verlet"
    strong = peak_forces(rk4) > 1.0  # sensors the wave reached [N]
    assert strong.sum() >= 5
    assert np.allclose(peak_forces(verlet)[strong], peak_forces(rk4)[strong], rtol=1e-5)
    assert verlet.closure_error < 1e-5  # docs/integrators.md: O(dt^2), 1.5e-6 at 5e-8 s
    for term in ("rotational_kinetic", "tangential_damping_loss", "friction_loss"):
        assert abs(verlet.energy[term][-1] - rk4.energy[term][-1]) < 1e-3 * rk4.initial_energy


def test_verlet_is_second_order():
    # smooth, conservative forces (Hertz only): the state error against RK4
    # and the ledger's closure error fall as dt^2
    text = CHANNEL + "[contact]\ntangential = false\naxial_damping = 0.0\n"
    short = ["solver.duration=2e-4"]
    reference = run_text(text, short + ["solver.dt=1e-8"])

    def error(dt):
        result = run_text(text, short + VERLET + [f"solver.dt={dt}"])
        return (np.abs(result.position[-1] - reference.position[-1]).max(),
                np.abs(result.velocity[-1] - reference.velocity[-1]).max(), result.closure_error)

    coarse, fine = error(1e-7), error(5e-8)
    for e1, e2 in zip(coarse, fine):
        assert 3.5 < e1 / e2 < 4.5
    assert fine[2] < 1e-6


def test_verlet_hertz_collision_is_elastic_and_symmetric():
    result = run_text("""
[geometry]
kind = "particles"
[[geometry.particle]]
position = [0.0, 0.0]
velocity = [0.55, 0.0]
[[geometry.particle]]
position = [0.01905, 0.0]
[contact]
axial_damping = 0.0
[solver]
dt = 5e-8
duration = 1.5e-4
output_every = 10
""", VERLET)
    v = result.velocity[-1]
    assert v[0, 0] == pytest.approx(0.0, abs=1e-6) and v[1, 0] == pytest.approx(0.55, rel=1e-6)
    assert result.closure_error < 1e-6
    assert result.initial_energy == pytest.approx(0.5 * STEEL_M * 0.55**2, rel=1e-12)


def test_verlet_does_not_depend_on_chunks_or_rebuilds(monkeypatch):
    whole = run_text(WIDE, VERLET)
    assert whole.rebuilds > 0
    monkeypatch.setattr(loop_module, "CHUNK_SECONDS", 0.0)  # one step a chunk
    chunked = run_text(WIDE, VERLET)
    assert np.array_equal(whole.position, chunked.position)
    assert np.array_equal(whole.sensor_force, chunked.sensor_force)


def test_verlet_fused_steps_change_no_number():
    """2D velocity Verlet fuses a step's correction with the next step's kick and drift
    where no sample, output or rebuild reads the corrected state (verlet.correct_kick, with
    the truncation rates taken at the corrected velocities before they are written):
    sampling every 7 steps gives, at those steps, the bits of sampling every step (where
    nothing is fused), through Coulomb truncations and list rebuilds."""
    runs = {every: run_text(WIDE, VERLET + [f"solver.sensor_every={every}",
                                            "solver.output_every=350"]) for every in (1, 7)}
    every_step, sparse = runs[1], runs[7]
    assert sparse.complete and sparse.rebuilds > 0
    assert sparse.energy["friction_loss"][-1] > 0.0  # (Coulomb truncations on the way)
    assert np.array_equal(every_step.sensor_force[::7], sparse.sensor_force)
    for term in every_step.energy:
        assert np.array_equal(every_step.energy[term][::7], sparse.energy[term]), term
    for name in ("position", "velocity", "angle", "omega"):
        assert np.array_equal(getattr(every_step, name), getattr(sparse, name)), name


def _perturbed_state(text):
    cfg = load_config(text=text)
    pk = build_packing(cfg)
    contacts = _Contacts(pk, cfg)
    contacts.rebuild(pk.position, *[np.empty(0)] * 4)
    n, p, q = pk.size, len(contacts.pair_i), len(contacts.wall_of)
    rng = np.random.default_rng(7)
    y = np.concatenate([(pk.position + rng.normal(0, 2e-5, (n, 2))).ravel(),
                        rng.normal(0, 0.3, 2 * n), rng.normal(0, 1, n), rng.normal(0, 30, n),
                        rng.normal(0, 3e-6, p), rng.normal(0, 3e-6, q), np.zeros(p + q),
                        rng.random(dem.N_LEDGER)])
    return pk, contacts, y


@pytest.mark.parametrize("integrator", ["rk4", "verlet"])
def test_single_run_with_threads_runs_on_one_thread_with_the_same_numbers(integrator):
    # a single run has one (serial) kernel: solver.threads counts ensemble batches
    serial = run_text(WIDE, [f"solver.integrator={integrator}"])
    asked = run_text(WIDE, [f"solver.integrator={integrator}"] + THREADED)
    assert serial.rebuilds > 0 and serial.rebuilds == asked.rebuilds
    assert asked.extras["threads"] == 1
    for name in ("position", "velocity", "angle", "omega", "sensor_force"):
        assert np.array_equal(getattr(serial, name), getattr(asked, name)), name
    for term, series in serial.energy.items():
        assert np.array_equal(series, asked.energy[term]), term


def test_run_file_records_integrator_and_threads(tmp_path):
    cfg = load_config(text=WIDE, overrides=VERLET + ["solver.duration=1e-5"])
    path = write_run(tmp_path / "v.h5", cfg, simulate(cfg))
    with h5py.File(path) as f:
        assert f.attrs["integrator"] == "verlet" and f.attrs["threads"] == 1


def test_cli_threads_option(tmp_path, write_config):
    config = write_config(WIDE)
    out = tmp_path / "t.h5"
    result = invoke("run", str(config), "-o", str(out), "--threads", "2",
                    "--set", "solver.duration=1e-5")
    assert result.exit_code == 0, result.output
    # one line says that a single run uses one thread, and where large runs go
    notes = [line for line in result.output.splitlines() if "a single run uses one" in line]
    assert len(notes) == 1 and "granchan lammps" in notes[0] and notes[0].startswith(
        "solver.threads = 2"), result.output
    with h5py.File(out) as f:
        assert f.attrs["threads"] == 1
        assert f.attrs["integrator"] == "rk4"
        assert "threads = 2" in f.attrs["config"]  # the config as asked
    bad = invoke("run", str(config), "-q", "--threads", "0")
    assert bad.exit_code == 2


def test_unknown_integrator_is_a_one_line_error():
    with pytest.raises(ConfigError, match='solver.integrator: expected one of "rk4", "verlet", '
                                          'got "euler"'):
        load_config(text=CHANNEL, overrides=["solver.integrator=euler"])


# Conservation laws: the energy ledger, linear and angular momentum

LEDGER_CHANNEL = """
[geometry]
kind = "hex-channel"
beads = 36
[solver]
dt = 5e-8
duration = 1e-3
"""

CHAIN = """
[geometry]
kind = "chain"
beads = 40
[contact]
tangential = false
[solver]
dt = 5e-8
duration = 1e-3
"""

UNDAMPED = ["contact.axial_damping=0", "contact.rotational_damping=0"]


def ledger_error(result):
    return np.abs(result.ledger_total - result.initial_energy).max() / result.initial_energy


@pytest.mark.parametrize("text", [CHAIN, LEDGER_CHANNEL], ids=["chain", "channel"])
def test_undamped_ledger_stays_at_initial_energy(text):
    result = run_text(text, UNDAMPED)
    assert ledger_error(result) < 1e-6
    assert result.initial_energy == pytest.approx(0.5 * 28.2e-3 * 0.55**2, rel=1e-12)


def test_frictionless_elastic_channel_conserves_mechanical_energy():
    # no dissipation channel at all: the ledger reduces to KE + PE (+ rotation = 0)
    result = run_text(LEDGER_CHANNEL, UNDAMPED + ["contact.tangential=false"])
    e = result.energy
    mechanical = e["translational_kinetic"] + e["normal_elastic"]
    assert np.abs(mechanical / result.initial_energy - 1).max() < 1e-6
    assert np.all(e["rotational_kinetic"] == 0) and np.all(e["friction_loss"] == 0)


@pytest.mark.parametrize("overrides", [
    [],                                                    # the paper's full model
    ["contact.coulomb_normal_force=elastic"],
    ["contact.damping_mass=effective", "contact.wall_tangential_damping=false"],
    ["contact.wall_tangential_stiffness=mindlin", "contact.torque_arm=exact"],
    ["contact.friction=0.5", "contact.wall_friction=0.02"],
    ["contact.rotational_damping=0"],                     # sliding without dashpot
], ids=["paper", "elastic-cap", "effective-mass", "mindlin-exact", "high-friction", "no-ct"])
def test_damped_and_sliding_ledger_closes(overrides):
    result = run_text(LEDGER_CHANNEL, overrides)
    e = result.energy
    losses = e["normal_damping_loss"][-1] + e["tangential_damping_loss"][-1] \
        + e["friction_loss"][-1]
    assert losses > 0.05 * result.initial_energy  # real dissipation happened
    assert ledger_error(result) < 1e-6
    # each loss channel only grows
    for term in ("normal_damping_loss", "tangential_damping_loss", "friction_loss"):
        assert np.all(np.diff(e[term]) >= -1e-15 * result.initial_energy)


def test_damped_chain_ledger_closes():
    result = run_text(CHAIN)
    assert result.energy["normal_damping_loss"][-1] > 0.01 * result.initial_energy
    assert ledger_error(result) < 1e-6


CLUSTER = """
[geometry]
kind = "particles"
{particles}
[contact]
torque_arm = "{arm}"
friction = 0.3
axial_damping = 0.01
rotational_damping = 0.05
[solver]
dt = 2e-8
duration = 3e-4
output_every = 50
"""


def cluster_text(arm, seed=3):
    """Five beads flying into each other with spins; no walls."""
    rng = np.random.default_rng(seed)
    centres = [(0.0, 0.0), (0.0195, 0.004), (-0.0193, -0.003), (0.002, 0.0194), (0.001, -0.0196)]
    tables = []
    for k, (x, y) in enumerate(centres):
        vx, vy = (0.0, 0.0) if k == 0 else -np.array([x, y]) / np.hypot(x, y) * rng.uniform(1, 3)
        tables.append(f"[[geometry.particle]]\nposition = [{x}, {y}]\n"
                      f"velocity = [{vx}, {vy}]\nomega = {rng.uniform(-300, 300)}\n")
    return CLUSTER.format(particles="\n".join(tables), arm=arm)


def momenta(result):
    m = result.packing.mass
    inertia = result.packing.inertia
    linear = np.einsum("n,tnk->tk", m, result.velocity)
    pos, vel = result.position, result.velocity
    orbital = np.einsum("n,tn->t", m, pos[..., 0] * vel[..., 1] - pos[..., 1] * vel[..., 0])
    spin = result.omega @ inertia
    return linear, orbital + spin


def test_linear_and_exact_arm_angular_momentum_conserved():
    result = run_text(cluster_text("exact"))
    assert result.energy["friction_loss"][-1] + result.energy["tangential_damping_loss"][-1] > 0
    linear, angular = momenta(result)
    scale_p = np.abs(linear[0]).max() + np.linalg.norm(result.velocity[0], axis=1) @ \
        result.packing.mass
    scale_l = np.abs(result.packing.inertia * result.omega[0]).sum() + scale_p * STEEL_R
    assert np.abs(linear - linear[0]).max() < 1e-13 * scale_p
    assert np.abs(angular - angular[0]).max() < 1e-11 * scale_l
    assert result.closure_error < 1e-6


def test_paper_arm_angular_momentum_drift_is_within_overlap_bound():
    exact = run_text(cluster_text("exact"))
    paper = run_text(cluster_text("paper"))
    _, l_exact = momenta(exact)
    _, l_paper = momenta(paper)
    drift = np.abs(l_paper - l_paper[0]).max()
    # With arm R the pair torques miss the orbital moment by d_n f_t per
    # contact: |dL| <= max(d_n) * (total tangential impulse), and the
    # tangential impulse is at most mu * (normal impulse) + damping; bound the
    # latter by the total momentum exchanged, sum m |v| * 2.
    m = paper.packing.mass
    exchanged = 2 * (np.linalg.norm(paper.velocity[0], axis=1) @ m
                     + np.abs(paper.packing.inertia * paper.omega[0]).sum() / STEEL_R)
    bound = paper.max_overlap_ratio * STEEL_R * exchanged
    assert 1e-3 * bound < drift < bound  # it drifts, and no more than O(d_n/R)
    assert np.abs(l_exact - l_exact[0]).max() < 1e-3 * drift


def test_kernels_cold_reads_memory_and_the_cache(monkeypatch):
    import granchan.simulation as simulate_module
    from granchan.kernels import rk4

    run_text(WIDE, ["solver.duration=1e-6"])  # compiled or loaded now: in memory
    assert not simulate_module.kernels_cold("rk4")
    # no overloads in memory: the on-disk index decides (this machine's cache holds it)
    monkeypatch.setattr(rk4.integrate, "overloads", {})
    assert not simulate_module.kernels_cold("rk4")
    monkeypatch.setattr(rk4.integrate._cache._cache_file, "_source_stamp", ("sha256", "other"))
    assert simulate_module.kernels_cold("rk4")  # a stale index: the sources changed


def test_a_cold_first_run_says_it_compiles_in_one_line(tmp_path, write_config, monkeypatch):
    import granchan.batch.sweep as sweep_module
    import granchan.simulation as simulation_module

    warmed = []
    monkeypatch.setattr(simulation_module, "kernels_cold", lambda integrator, dimension=2: True)
    monkeypatch.setattr(sweep_module, "warm_up",
                        lambda integrator, dimension=2: warmed.append(integrator))
    config = write_config(WIDE)
    result = invoke("run", str(config), "-o", str(tmp_path / "c.h5"), "--set",
                    "solver.duration=1e-6", "--set", "solver.integrator=verlet")
    assert result.exit_code == 0, result.output
    lines = [line for line in result.output.splitlines() if "compiling" in line]
    assert lines == [lines[0]] and lines[0].startswith(
        "compiling the simulation kernels, first run only... ") and lines[0].endswith(" s")
    assert warmed == ["verlet"]
    quiet = invoke("run", str(config), "-q", "-o", str(tmp_path / "q.h5"), "--set",
                   "solver.duration=1e-6")
    assert quiet.exit_code == 0 and "compiling" not in quiet.output and len(warmed) == 1


@pytest.mark.parametrize("variant", [[], ["solver.integrator=verlet"],
                                     ["contact.normal=thornton",
                                      "material.yield_pressure=1.5e9"]],
                         ids=["rk4", "verlet", "thornton"])
def test_identical_beads_share_one_coefficient_row_with_the_same_numbers(monkeypatch, variant):
    """Identical particles: one coefficient row serves every pair (dem.row_step), and the
    run is bit for bit the run with a row per pair (walls, sliding, opened contacts and,
    but for the plastic run, whose beads stay closer, list rebuilds included)."""
    import granchan.simulation as simulation

    config = load_config(text=WIDE_PACKING, overrides=variant + [
        "striker.velocity=10.0", "solver.duration=1e-3"])  # (fast: lists rebuilt)
    loop = simulation.prepare(config)
    assert loop.contacts.pair_coef.shape[0] == 1 < len(loop.contacts.pair_i)
    shared = simulation.simulate(config)
    monkeypatch.setattr(simulation, "identical_particles", lambda *a: False)
    assert len(simulation.prepare(config).contacts.pair_coef) == len(loop.contacts.pair_i)
    per_pair = simulation.simulate(config)
    assert shared.complete and (shared.rebuilds > 0 or "thornton" in str(variant))
    for name in ("position", "velocity", "angle", "omega", "sensor_force"):
        assert np.array_equal(getattr(shared, name), getattr(per_pair, name)), name
    for term, series in shared.energy.items():
        assert np.array_equal(series, per_pair.energy[term]), term


def test_particles_that_differ_keep_a_row_per_pair():
    import granchan.simulation as simulation

    config = load_config("configs/disordered-chain.toml")
    loop = simulation.prepare(config)
    assert len(loop.contacts.pair_coef) == len(loop.contacts.pair_i) > 1
    assert simulation.identical_particles(loop.packing, False) is False
