"""solver.integrator = "verlet" against RK4, and the threaded kernel against the serial one."""

import h5py
import numba
import numpy as np
import pytest

from conftest import STEEL_M, invoke, run_text

import granchan.loop as loop_module
from granchan.model.config import load_config
from granchan.errors import ConfigError
from granchan.model.geometry import build_packing
from granchan.kernels import dem, parallel
from granchan.io.runfile import write_run
from granchan.simulate import _Contacts, simulate

CHANNEL = """
[geometry]
kind = "hex-channel"
beads = 36
[solver]
dt = 5e-8
duration = 6e-4
output_every = 400
"""

# rows = 3 columns = 8 with an end wall, a fast striker: sliding contacts,
# wall contacts, contacts that open, and contact-list rebuilds
WIDE = """
[geometry]
kind = "hex-packing"
rows = 3
columns = 8
end = "wall"
[striker]
velocity = 10.0
[solver]
dt = 2e-7
duration = 4e-4
output_every = 100
"""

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


@pytest.mark.parametrize("truncate", [True, False])
def test_threaded_evaluation_equals_serial_bit_for_bit(truncate):
    pk, c, y = _perturbed_state(WIDE + '[contact]\ntorque_arm = "exact"\n')
    n, s = pk.size, len(pk.sensors)
    slot = np.full(n, -1, np.int64)
    slot[pk.sensors] = np.arange(s)
    out = []
    bodies = dem.Bodies(pk.radius, pk.mass, pk.inertia, pk.wall_point, pk.wall_normal)
    sensing = dem.Sensing(slot, pk.position[:, 0].copy(), pk.sensors)
    options = dem.LawOptions(True, True)
    for threaded in (False, True):
        state, deriv = y.copy(), np.zeros_like(y)
        probe = dem.new_probe(s)
        args = (state, deriv, c.lists, bodies, options, truncate, True, sensing, probe)
        if threaded:
            parallel.evaluate(*args, parallel.incidence_of(c.lists, n),
                              parallel.new_scratch(c.lists, True))
        else:
            dem.evaluate(*args)
        out.append((state, deriv) + tuple(probe))
    touching = np.count_nonzero(out[0][1][6 * n:6 * n + len(c.pair_i)])
    assert touching > 10  # the perturbed state has many live contacts
    for serial, threaded in zip(*out):
        assert np.array_equal(serial, threaded)


@pytest.mark.parametrize("integrator", ["rk4", "verlet"])
def test_threaded_run_equals_serial_run(integrator):
    serial = run_text(WIDE, [f"solver.integrator={integrator}"])
    threaded = run_text(WIDE, [f"solver.integrator={integrator}"] + THREADED)
    assert serial.rebuilds > 0 and serial.rebuilds == threaded.rebuilds
    assert threaded.extras["threads"] == min(2, numba.config.NUMBA_NUM_THREADS)
    for name in ("position", "velocity", "angle", "omega", "sensor_force"):
        assert np.array_equal(getattr(serial, name), getattr(threaded, name)), name
    for term, series in serial.energy.items():
        assert np.array_equal(series, threaded.energy[term]), term


def test_run_file_records_integrator_and_threads(tmp_path):
    cfg = load_config(text=WIDE, overrides=VERLET + ["solver.duration=1e-5"])
    path = write_run(tmp_path / "v.h5", cfg, simulate(cfg))
    with h5py.File(path) as f:
        assert f.attrs["integrator"] == "verlet" and f.attrs["threads"] == 1


def test_cli_threads_option(tmp_path, write_config):
    config = write_config(WIDE)
    out = tmp_path / "t.h5"
    result = invoke("run", str(config), "-q", "-o", str(out), "--threads", "2",
                    "--set", "solver.duration=1e-5")
    assert result.exit_code == 0, result.output
    with h5py.File(out) as f:
        assert f.attrs["threads"] == min(2, numba.config.NUMBA_NUM_THREADS)
        assert f.attrs["integrator"] == "rk4"
    bad = invoke("run", str(config), "-q", "--threads", "0")
    assert bad.exit_code == 2


def test_unknown_integrator_is_a_one_line_error():
    with pytest.raises(ConfigError, match='solver.integrator: expected one of "rk4", "verlet", '
                                          'got "euler"'):
        load_config(text=CHANNEL, overrides=["solver.integrator=euler"])
