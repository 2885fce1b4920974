"""The top-level Python API (granchan/api.py) and the documented example that uses it."""

import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import granchan
from granchan.errors import ConfigError
from granchan.io.runfile import Run

ROOT = Path(__file__).resolve().parents[1]

TWO_BEADS = """
[geometry]
kind = "chain"
beads = 1
end = "free"
[contact]
tangential = false
axial_damping = 0.0
[solver]
dt = 1e-7
duration = 3e-4
output_every = 50
[output]
xdmf = false
"""


def test_import_compiles_and_loads_nothing():
    code = ("import sys, granchan; assert callable(granchan.simulate); "
            "print(sorted(m for m in ('numba', 'h5py', 'granchan.simulation', 'scipy') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout
    assert out.strip() == "[]"


def test_simulate_save_and_open_run_agree(write_config, tmp_path):
    path = write_config(TWO_BEADS)
    run = granchan.simulate(path, {"striker.velocity": 1.0})
    assert run.complete and run.closure_error < 1e-6
    saved = run.save(tmp_path / "two.h5")
    again = granchan.open_run(saved)
    assert isinstance(again, Run)
    np.testing.assert_array_equal(again.sensor_force, run.sensor_force)
    np.testing.assert_array_equal(again.position, run.position)
    # momentum of the striker goes to the bead: an elastic head-on collision swaps speeds
    np.testing.assert_allclose(again.velocity[-1, :, 0], [0.0, 1.0], atol=1e-6)


def test_simulate_takes_a_loaded_config_and_overrides(write_config):
    config = granchan.load_config(write_config(TWO_BEADS), {"striker.velocity": 2.0})
    assert config.striker.velocity == 2.0
    slow = granchan.simulate(config, ["striker.velocity=0.5"])
    assert slow.initial_energy == pytest.approx(0.5 * 28.2e-3 * 0.25, rel=1e-12)


def test_simulate_many_is_simulate_per_config(write_config):
    path = write_config(TWO_BEADS)
    runs = granchan.simulate_many([path, granchan.load_config(path, {"striker.velocity": 3.0})])
    single = granchan.simulate(path, {"striker.velocity": 3.0})
    assert len(runs) == 2
    np.testing.assert_array_equal(runs[1].sensor_force, single.sensor_force)


def test_the_api_names_stay_plain_functions_whatever_is_imported(write_config):
    # (v2: importing the module granchan.simulate bound it over the function)
    import importlib
    import inspect
    import pkgutil

    for info in pkgutil.walk_packages(granchan.__path__, "granchan."):
        if not info.name.endswith("__main__"):  # (that one runs the CLI)
            importlib.import_module(info.name)
    for name in ("simulate", "simulate_many", "open_run", "load_config"):
        value = getattr(granchan, name)
        assert inspect.isfunction(value), (name, value)
        assert value.__module__ == "granchan.api", name
    assert "Simulate a config" in granchan.simulate.__doc__  # help() shows the function's
    from granchan.run import Run

    run = granchan.simulate(write_config(TWO_BEADS))
    back = granchan.open_run(run.save(write_config(TWO_BEADS).with_suffix(".h5")))
    assert run.complete and type(run) is Run and type(back) is Run


def test_bad_override_is_one_clear_error_that_names_the_key_not_set(write_config):
    config = write_config(TWO_BEADS)
    for overrides in ({"striker.velocity": "fast"}, ["striker.velocity=fast"]):
        with pytest.raises(ConfigError, match=r'^striker.velocity: expected a number, got '
                                              r'"fast"$'):
            granchan.simulate(config, overrides)
        with pytest.raises(ConfigError, match=r"^striker.velocity: expected a number"):
            granchan.load_config(config, overrides)
    with pytest.raises(ConfigError, match=r"^contact.fricton: unknown key 'fricton' in "
                                          r"\[contact\]; expected one of"):
        granchan.load_config(config, {"contact.fricton": 0.1})
    with pytest.raises(ConfigError, match=r"^striker.velocity: expected a speed >= 0"):
        granchan.load_config(config).with_overrides({"striker.velocity": -1})
    with pytest.raises(ConfigError, match=r"^overrides: 'striker.velocity': expected "
                                          r"section.key=value$"):
        granchan.simulate(config, ["striker.velocity"])


def test_analysis_functions_at_the_top_level():
    assert granchan.wave_table is granchan.analysis.wave_table
    assert granchan.energy_report is granchan.analysis.energy_report
    with pytest.raises(AttributeError):
        granchan.no_such_function


def test_documented_example_runs_and_recovers_nesterenko(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    example = runpy.run_path(str(ROOT / "examples" / "api_example.py"))
    result = example["main"](tmp_path)
    assert abs(result["exponent"] - 1 / 6) < 0.01    # V ~ F^(1/6) in a Hertzian chain
    assert result["closure_error"] < 1e-6
    assert result["path"].exists()
    assert "granchan.wave_table(granchan.open_run(path))" in (ROOT / "docs/api.md").read_text()


def test_a_run_pickles_and_still_saves(write_config, tmp_path):
    import pickle

    run = pickle.loads(pickle.dumps(granchan.simulate(write_config(TWO_BEADS))))
    again = granchan.open_run(run.save(tmp_path / "p.h5"))
    np.testing.assert_array_equal(again.sensor_force, run.sensor_force)


def test_runs_wave_tables_and_contact_frames_print_as_one_line_summaries(write_config,
                                                                         tmp_path):
    chain = write_config('[geometry]\nkind = "chain"\nbeads = 12\n[sensors]\nbeads = [2, 6, 10]'
                         '\n[solver]\ndt = 1e-7\nduration = 1e-4\noutput_every = 100\n'
                         '[output]\nxdmf = false\ncontacts = true\n', "chain.toml")
    run = granchan.simulate(chain)
    assert repr(run) == (
        f"<Run 'chain' (chain), complete: 13 particles, 1000 rk4 steps of 1e-07 s; "
        f"11 saved states, 1001 samples of 3 sensors; E0 = {run.initial_energy:.4g} J; "
        "in memory>")
    saved = granchan.open_run(run.save(tmp_path / "chain.h5"))
    assert repr(saved).endswith(f"; from {tmp_path / 'chain.h5'}>")
    table = granchan.wave_table(saved)
    text = repr(table)
    assert text.startswith(f"<WaveTable of {tmp_path / 'chain.h5'}: 3 sensors (beads 2, 6, "
                           "10), ")
    assert "\n" not in text and len(text) < 200
    frames = repr(saved.contacts)
    assert frames.startswith("<ContactFrames: 11 frames, ") and frames.endswith(
        "t = 0 to 0.0001 s>")
    assert all(len(repr(x)) < 300 for x in (run, saved, table, saved.contacts))


def test_simulate_many_with_a_checkpoint_dir_keeps_a_batch_through_ctrl_c(write_config,
                                                                          tmp_path,
                                                                          sigint_raises):
    """A real SIGINT while a batch runs: the call raises Interrupted at the next chunk
    boundary with the batch saved in checkpoint_dir; the same call again continues it and
    gives the uninterrupted runs, and the progress counts members up to their number."""
    import signal

    from granchan.errors import Interrupted

    path = write_config(TWO_BEADS)
    configs = [granchan.load_config(path, {"striker.velocity": 0.5 + 0.1 * k}) for k in range(3)]
    whole = granchan.simulate_many(configs)
    sent = []

    def ctrl_c(done, total):
        if done > 0.3 * total and not sent:
            sent.append(done)
            signal.raise_signal(signal.SIGINT)

    folder = tmp_path / "ckpt"
    with pytest.raises(Interrupted):
        granchan.simulate_many(configs, progress=ctrl_c, checkpoint_dir=folder)
    assert len(list(folder.glob(".batch-*.checkpoint"))) == 1
    seen = []
    again = granchan.simulate_many(configs, progress=lambda d, t: seen.append((d, t)),
                                   checkpoint_dir=folder)
    assert seen[0][0] > 0.3 * 3 and seen[-1] == (3, 3)
    assert not list(folder.glob(".batch-*.checkpoint"))
    for a, b in zip(whole, again):
        np.testing.assert_array_equal(a.sensor_force, b.sensor_force)
        np.testing.assert_array_equal(a.position, b.position)


def test_simulate_many_with_outputs_writes_each_run_file_from_rows_on_disk(
        write_config, tmp_path, sigint_raises, monkeypatch):
    """outputs=: each config's run file, byte for byte what run.save writes, also after a
    Ctrl-C with checkpoint_dir (the rows on disk are continued); the runs returned are
    read back without states."""
    import signal

    from granchan.errors import Interrupted

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    path = write_config(TWO_BEADS)
    configs = [granchan.load_config(path, {"striker.velocity": 0.5 + 0.1 * k}) for k in range(3)]
    saved = [run.save(tmp_path / f"saved{k}.h5")
             for k, run in enumerate(granchan.simulate_many(configs))]
    files = [tmp_path / "out" / f"run{k}.h5" for k in range(3)]
    runs = granchan.simulate_many(configs, outputs=files)
    assert all(run.position.shape[0] == 0 and run.complete for run in runs)
    assert [f.read_bytes() for f in files] == [f.read_bytes() for f in saved]
    sent = []

    def ctrl_c(done, total):
        if done > 0.3 * total and not sent:
            sent.append(done)
            signal.raise_signal(signal.SIGINT)

    again = [tmp_path / "again" / f"run{k}.h5" for k in range(3)]
    with pytest.raises(Interrupted):
        granchan.simulate_many(configs, progress=ctrl_c, checkpoint_dir=tmp_path / "ckpt",
                               outputs=again)
    assert not any(f.exists() for f in again) and sent
    granchan.simulate_many(configs, checkpoint_dir=tmp_path / "ckpt", outputs=again)
    assert [f.read_bytes() for f in again] == [f.read_bytes() for f in saved]
    assert not list((tmp_path / "again").glob(".*.tmp"))  # the row files are gone
    with pytest.raises(ValueError, match="2 outputs for 3 configs"):
        granchan.simulate_many(configs, outputs=files[:2])


def test_simulate_many_with_outputs_writes_runs_that_ran_alone_whole(write_config, tmp_path,
                                                                    monkeypatch):
    """A 3D run and one recording contacts run alone (simulate): their files are run.save's
    too, byte for byte, orientations and contact frames included."""
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    path = write_config(TWO_BEADS)
    configs = [granchan.load_config(path, {"geometry.dimension": 3}),
               granchan.load_config(path, {"output.contacts": True})]
    saved = [run.save(tmp_path / f"saved{k}.h5")
             for k, run in enumerate(granchan.simulate(c) for c in configs)]
    files = [tmp_path / "out" / f"run{k}.h5" for k in range(2)]
    runs = granchan.simulate_many(configs, outputs=files)
    assert runs[0].dimension == 3 and runs[1].contacts is not None
    assert [f.read_bytes() for f in files] == [f.read_bytes() for f in saved]
