"""3D runs through the whole pipeline: conservation on the FCC crystal, the run file's
3D layout, checkpoints and --resume, ensembles, sweeps and a fit (issue 24)."""

import h5py
import numpy as np
import pytest

from granchan.batch.sweep import run_sweep
from granchan.ensemble import alone_reason, simulate_many
from granchan.errors import Interrupted
from granchan.fitting.fit import fit
from granchan.fitting.parameters import parse_parameter
from granchan.fitting.problem import FitProblem
from granchan.fitting.synth import synthesize
from granchan.io.atomic import write_text
from granchan.io.measured import read_measured
from granchan.io.runfile import read_run
from granchan.model.config import load_config
from granchan.simulation import simulate
from granchan.streamed import checkpoint_path, partial_path, run_to_file

FCC = "configs/fcc-impact.toml"
SMALL = """
[geometry]
kind = "fcc"
dimension = 3
cells = [3, 2, 2]

[striker]
velocity = 0.55

[contact]
friction = 0.099
torque_arm = "exact"

[solver]
dt = 1e-7
duration = 6e-5
output_every = 50
"""


@pytest.fixture(autouse=True)
def _pinned_clock(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")


def test_fcc_crystal_conserves_momentum_and_angular_momentum():
    """FCC 4 x 4 x 4 cells, no walls, the exact arm: drifts against the striker's own
    momentum m v and angular momentum m |r x v| about the crystal's corner."""
    config = load_config(FCC, overrides={"contact.torque_arm": "exact",
                                         "solver.output_every": 20})
    run = simulate(config)
    assert run.complete and run.energy["friction_loss"][-1] > 0.0
    m = run.packing.mass[:, None]
    corner = run.packing.position[1:].min(axis=0)
    r = run.position - corner
    p = (m * run.velocity).sum(axis=1)
    ang = (m * np.cross(r, run.velocity)).sum(axis=1) + (run.packing.inertia[:, None]
                                                         * run.omega).sum(axis=1)
    striker_p = np.linalg.norm(m[0] * run.packing.velocity[0])
    striker_l = np.linalg.norm(m[0] * np.cross(run.packing.position[0] - corner,
                                               run.packing.velocity[0]))
    assert np.abs(p - p[0]).max() <= 1e-9 * striker_p
    assert np.abs(ang - ang[0]).max() <= 1e-7 * striker_l
    assert run.closure_error < 1e-6
    # the wave went in: most of the striker's energy is in the crystal at the end
    assert run.energy["translational_kinetic"][-1] > 0.1 * run.initial_energy
    assert np.abs(run.velocity[-1, 1:]).max() > 0.05


def test_a_3d_run_file_has_the_3d_layout_and_reads_back(tmp_path):
    config = load_config(text=SMALL, name="small")
    memory = simulate(config)
    path = memory.save(tmp_path / "small.h5")
    with h5py.File(path) as f:
        n, t = memory.packing.size, len(memory.time)
        assert f["state/position"].shape == (t, n, 3)
        assert f["state/velocity"].shape == (t, n, 3)
        assert f["state/omega"].shape == (t, n, 3)
        assert f["state/orientation"].shape == (t, n, 4)
        assert "state/angle" not in f
        assert f["walls/point"].shape[1:] in ((3,), ())
        assert f.attrs["schema_version"] == 2
    back = read_run(path)
    for name in ("position", "velocity", "omega", "orientation", "angle", "sensor_force"):
        assert np.array_equal(getattr(back, name), getattr(memory, name)), name
    assert back.dimension == 3 and back.packing.omega.shape == (n, 3)
    assert np.allclose(np.linalg.norm(back.orientation, axis=-1), 1.0)
    streamed = run_to_file(config, tmp_path / "streamed.h5")
    assert streamed.complete
    assert np.array_equal(read_run(tmp_path / "streamed.h5").orientation, memory.orientation)
    flat = simulate(load_config("configs/two-beads.toml"))
    with h5py.File(flat.save(tmp_path / "flat.h5")) as f:
        assert f.attrs["schema_version"] == 1  # a 2D file keeps schema 1's layout


def test_an_interrupted_3d_run_resumes_to_the_same_numbers(tmp_path):
    config = load_config(text=SMALL, name="small", overrides={"solver.integrator": "verlet"})
    whole = run_to_file(config, tmp_path / "whole.h5")
    path = tmp_path / "resumed.h5"
    with pytest.raises(Interrupted, match="--resume"):
        run_to_file(config, path, stop=lambda loop: loop.step >= 233)
    assert checkpoint_path(path).exists() and partial_path(path).exists()
    resumed = run_to_file(config, path, resume=True)
    assert resumed.complete and whole.complete
    a, b = read_run(tmp_path / "whole.h5"), read_run(path)
    for name in ("position", "velocity", "omega", "orientation", "sensor_force"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for term in a.energy:
        assert np.array_equal(a.energy[term], b.energy[term]), term


def test_3d_ensemble_members_run_one_by_one_and_say_so(caplog):
    configs = [load_config(text=SMALL, name="small", overrides={"striker.velocity": v})
               for v in (0.3, 0.6)]
    assert "geometry.dimension = 3" in alone_reason(configs[0])
    with caplog.at_level("WARNING"):
        runs = simulate_many(configs)
    assert "dimension = 3" in caplog.text
    for config, run in zip(configs, runs):
        alone = simulate(config)
        assert np.array_equal(run.sensor_force, alone.sensor_force)
        assert np.array_equal(run.orientation, alone.orientation)


def test_a_3d_sweep_writes_one_3d_file_per_point(tmp_path):
    config = write_text(tmp_path / "small.toml", SMALL)
    result = run_sweep(config, ["striker.velocity=0.3,0.6"], output_dir=tmp_path / "sweep",
                       workers=1, overrides=["solver.duration=3e-5"])
    files = sorted((tmp_path / "sweep").glob("*.h5"))
    assert len(files) == 2 and len(result.points) == 2
    peaks = []
    for path in files:
        run = read_run(path)
        assert run.complete and run.position.shape[-1] == 3
        peaks.append(run.sensor_force.max())
    assert peaks[0] != peaks[1]


def test_a_fit_on_a_3d_crystal_recovers_the_axial_damping(tmp_path):
    """Synthetic sensor waveforms (noise as the lab's) of an 8 x 2 x 2 crystal, the paper's
    a_n; the fit's 1-sigma error is a real constraint and covers the truth."""
    truth = 6.313e-3
    config = load_config(text=SMALL.replace("cells = [3, 2, 2]", "cells = [8, 2, 2]"),
                         name="crystal", overrides={"contact.axial_damping": truth,
                                                    "solver.duration": 2e-4})
    result = simulate(config)
    csv = write_text(tmp_path / "m.csv", synthesize(config, seed=4, result=result))
    data = read_measured(csv)
    start = parse_parameter("contact.axial_damping=3e-3:0:0.05", config)
    fitted = fit(FitProblem(config, data), [start], workers=1)
    value, error = fitted.values[0], fitted.stderr[0]
    assert fitted.success
    assert error < 0.5 * truth
    assert abs(value - truth) < 2.0 * error
