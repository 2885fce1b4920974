"""``granchan plot RUN.h5``: plots of one's own runs (granchan/figures/user.py), on a chain,
a channel and a packing."""

import numpy as np
import pytest

from conftest import invoke

from granchan.analysis import energy_series, wave_table
from granchan.figures.user import bead_force_map, parse_only, plot_runs
from granchan.errors import InputError
from granchan.io.contacts import read_contacts
from granchan.io.runfile import read_run

FAST = ["--set", "solver.dt=1e-7", "--set", "solver.output_every=100", "--set",
        "output.xdmf=false", "-q"]


def _run(tmp, config, name, *extra):
    path = tmp / f"{name}.h5"
    result = invoke("run", config, "-o", str(path), *FAST, *extra)
    assert result.exit_code == 0, result.output
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("user-plots")
    return {
        "chain": _run(tmp, "configs/chain64.toml", "chain", "--set", "solver.duration=2e-4"),
        "chain-contacts": _run(tmp, "configs/chain64.toml", "chain-contacts", "--set",
                               "solver.duration=2e-4", "--set", "output.contacts=true"),
        "channel": _run(tmp, "configs/hex121.toml", "channel", "--set", "solver.duration=2e-4",
                        "--set", "geometry.beads=30"),
        "packing": _run(tmp, "configs/square.toml", "packing", "--set",
                        "solver.duration=2e-4", "--set", "geometry.columns=6"),
    }


@pytest.mark.parametrize("kind", ["chain", "channel", "packing"])
def test_plot_run_writes_every_plot(runs, kind, tmp_path):
    result = invoke("plot", str(runs[kind]), "-o", str(tmp_path))
    assert result.exit_code == 0, result.output
    for name in ("traces", "map", "peaks", "energy"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000, name


def test_only_and_overlay(runs, tmp_path):
    result = invoke("plot", str(runs["chain"]), str(runs["chain-contacts"]),
                    "-o", str(tmp_path), "--only", "peaks,map", "--format", "svg")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.svg", "peaks.svg"]


def test_run_files_and_figure_names_do_not_mix(runs):
    result = invoke("plot", str(runs["chain"]), "fig6")
    assert result.exit_code == 2
    assert "not both: fig6" in result.stderr
    bad = invoke("plot", str(runs["chain"]), "--only", "trace")
    assert bad.exit_code == 2 and "--only" in bad.stderr and "'trace'" in bad.stderr
    with pytest.raises(InputError):
        parse_only("maps")
    ignored = invoke("plot", str(runs["chain"]), "--set", "striker.velocity=2")
    assert ignored.exit_code == 2 and "--set: only for the paper's figures" in ignored.stderr


def test_map_follows_the_solitary_wave_down_the_chain(runs):
    run = read_run(runs["chain"])
    time, force, _ = bead_force_map(run)
    front = force.argmax(axis=1)[1:]              # the most loaded bead at each saved state
    assert np.all(np.diff(front) >= 0) and front[-1] >= front[0] + 4
    # from the saved contact lists (elastic + damping force) where the run has them
    with_contacts = read_run(runs["chain-contacts"])
    time_c, force_c, what = bead_force_map(with_contacts)
    frames = read_contacts(runs["chain-contacts"])
    assert what.startswith("normal contact force")
    k = len(time_c) // 2
    rows = frames.frame(k)
    assert force_c[k].max() == frames.normal_force[rows].max()
    np.testing.assert_allclose(force_c[1:].max(axis=1), force[1:].max(axis=1), rtol=0.05)


def test_plotted_numbers_are_the_analysis(runs):
    channel = read_run(runs["channel"])
    results = plot_runs({"channel": channel})
    peaks = results["peaks"].data["channel"]
    table = wave_table(channel)
    np.testing.assert_array_equal(peaks["peak_force"], table.peak_force)
    np.testing.assert_allclose(peaks["x_mid"], 0.5 * (table.position[1:, 0]
                                                      + table.position[:-1, 0]))
    # the stacked ledger is the whole energy: its top minus W_K is E0
    ledger = results["energy"].data["channel"]
    stacked = sum(ledger[k] for k in ("translational_kinetic", "rotational_kinetic",
                                      "normal_elastic", "tangential_elastic",
                                      "normal_damping_loss", "tangential_damping_loss",
                                      "friction_loss"))
    np.testing.assert_allclose(stacked - ledger["stiffness_work"], ledger["initial_energy"],
                               rtol=1e-6)
    assert len(ledger["time"]) <= len(energy_series(channel)["time"])
    traces = results["traces"].data
    assert traces["division"] >= channel.sensor_force.max()
