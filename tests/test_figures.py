"""The paper's figures (granchan.figures, `granchan plot`) and the run cache (granchan.batch.cache).

Every figure is drawn from small versions of the paper's configs (12 beads,
0.5 ms at dt = 1e-7 s). The tests check the numbers a figure plots against an
independent computation from a fresh simulation of the same config, not the
pixels; and that each image file is a real, non-empty image.
"""

import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from PIL import Image

from conftest import STEEL_M, invoke

from granchan.batch.cache import RunCache, run_key
from granchan.batch.groups import plan
from granchan.model.config import load_config
from granchan.figures import FIGURES, figure_configs, make_figures
from granchan.figures._style import plotted
from granchan.io.runfile import read_run, write_run
from granchan.simulation import simulate

SMALL = ("geometry.beads=12", "solver.duration=5e-4", "solver.dt=1e-7")
BEAD_MASS = STEEL_M


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return RunCache(tmp_path_factory.mktemp("cache"), progress=False)


@pytest.fixture(scope="module")
def drawn(cache):
    """Every figure drawn once from the small configs."""
    return make_figures(list(FIGURES), cache, SMALL)


@pytest.fixture(scope="module")
def fresh():
    """Independent simulations of every config the figures use, keyed by (figure, label)."""
    results = {}
    for name in FIGURES:
        for label, config in figure_configs(name, SMALL).items():
            key = run_key(config)
            results.setdefault(key, simulate(config))
            results[name, label] = results[key]
    return results


def _independent_peaks(result, count):
    """(peak force (K,) [N], peak time (K,) [s]) as the largest sample of each trace."""
    force = result.sensor_force[:, :count]
    index = np.argmax(force, axis=0)
    return force[index, np.arange(count)], result.sensor_time[index]


def _at_plotted(result, series):
    return np.asarray(series)[plotted(len(result.sensor_time))]


@pytest.mark.parametrize("name", list(FIGURES))
def test_figure_saves_a_nonempty_image(drawn, name, tmp_path):
    path = drawn[name].save(tmp_path, "png")
    with Image.open(path) as image:
        width, height = image.size
        extrema = image.convert("L").getextrema()
    assert path.stat().st_size > 5000
    assert 900 <= width <= 1200  # 3.5 in at 300 dpi
    assert extrema[0] < extrema[1]  # not a blank canvas


def test_fig3_plots_the_chain_sensor_traces_and_their_peaks(drawn, fresh):
    data, result = drawn["fig3"].data, fresh["fig3", "damped"]
    np.testing.assert_array_equal(data["time"], _at_plotted(result, result.sensor_time))
    np.testing.assert_array_equal(data["force"], _at_plotted(result, result.sensor_force))
    peak, when = _independent_peaks(result, result.sensor_force.shape[1])
    # The parabolic peak can only lie above the largest sample, and barely.
    assert np.all(data["peak_force"] >= peak) and np.allclose(data["peak_force"], peak, rtol=1e-3)
    assert np.allclose(data["peak_time"], when, atol=2 * 1e-7)
    np.testing.assert_array_equal(data["bead"], [1, 4, 7, 10])


def test_fig4_energy_is_the_ledger_and_undamped_total_is_conserved(drawn, fresh):
    for label in ("undamped", "damped"):
        curves, result = drawn["fig4"].data[label], fresh["fig4", label]
        kinetic = result.energy["translational_kinetic"]
        potential = result.energy["normal_elastic"]
        np.testing.assert_allclose(curves["kinetic"], _at_plotted(result, kinetic))
        np.testing.assert_allclose(curves["total"], _at_plotted(result, kinetic + potential))
    e0 = 0.5 * BEAD_MASS * 0.55**2
    undamped = drawn["fig4"].data["undamped"]["total"]
    damped = drawn["fig4"].data["damped"]["total"]
    assert np.max(np.abs(undamped - e0)) < 1e-4 * e0
    assert damped[-1] < undamped[-1]  # damping removed energy


def test_fig5_traces_are_the_sensor_signals(drawn, fresh):
    data = drawn["fig5"].data
    assert data["division"] >= max(np.max(data[k]["force"]) for k in FIGURES_VARIANTS)
    for label in FIGURES_VARIANTS:
        result = fresh["fig5", label]
        index = np.searchsorted(result.sensor_time, data[label]["time"])
        np.testing.assert_array_equal(result.sensor_time[index], data[label]["time"])
        np.testing.assert_array_equal(result.sensor_force[index, :4], data[label]["force"])


FIGURES_VARIANTS = ("Axial only", "+ Rotational", "+ Axial dissipation",
                    "+ Rotational dissipation")


def test_fig6_and_fig7_peaks_and_speeds(drawn, fresh):
    for label in FIGURES_VARIANTS:
        result = fresh["fig6", label]
        peak, when = _independent_peaks(result, 4)
        six, seven = drawn["fig6"].data[label], drawn["fig7"].data[label]
        np.testing.assert_array_equal(six["position"], [1, 2, 3, 4])
        assert np.allclose(six["peak_force"], peak, rtol=1e-3)
        necks = result.packing.position[result.packing.sensors[:4]]
        distance = np.linalg.norm(np.diff(necks, axis=0), axis=1)
        np.testing.assert_allclose(distance, 2 * math.sqrt(3) * 9.525e-3, rtol=1e-12)
        assert np.allclose(seven["speed"], distance / np.diff(when), rtol=5e-3)
        np.testing.assert_array_equal(seven["position"], [1.5, 2.5, 3.5])
    # Rotation drains the wave: the last sensor sees less without it than with it.
    six = drawn["fig6"].data
    assert six["+ Rotational"]["peak_force"][-1] < six["Axial only"]["peak_force"][-1]
    assert six["+ Rotational dissipation"]["peak_force"][-1] < six["+ Rotational"][
        "peak_force"][-1]


def test_fig8_points_and_power_laws(drawn, fresh):
    data = drawn["fig8"].data
    for label in ("0.1 m/s", "0.5 m/s", "1 m/s", "5 m/s", "10 m/s"):
        result = fresh["fig8", label]
        assert result.packing.velocity[0, 0] == pytest.approx(float(label.split()[0]))
        peak, when = _independent_peaks(result, 4)
        necks = result.packing.position[result.packing.sensors[:4]]
        speed = np.linalg.norm(np.diff(necks, axis=0), axis=1) / np.diff(when)
        assert np.allclose(data[label]["force"], np.sqrt(peak[:-1] * peak[1:]), rtol=1e-3)
        assert np.allclose(data[label]["speed"], speed, rtol=5e-3)
        slope = np.polyfit(np.log(data[label]["force"]), np.log(data[label]["speed"]), 1)[0]
        assert data[label]["exponent"] == pytest.approx(slope, rel=1e-9)
        assert 0.1 < slope < 0.25  # near 1/6, as the paper finds
    assert len(drawn["fig8"].notes) == 5


def test_fig9_to_fig11_translational_energy(drawn, fresh):
    for name, terms in (("fig9", ("translational_kinetic",)), ("fig10", ("normal_elastic",)),
                        ("fig11", ("translational_kinetic", "normal_elastic"))):
        for label in FIGURES_VARIANTS:
            result = fresh[name, label]
            expected = sum(result.energy[t] for t in terms)
            np.testing.assert_allclose(drawn[name].data[label]["energy"],
                                       _at_plotted(result, expected))
    eleven = drawn["fig11"].data
    assert np.all(eleven["+ Rotational"]["energy"] <= eleven["Axial only"]["energy"] + 1e-9)
    assert "drops" not in eleven  # these runs end before the paper's 1 ms point


def test_fig12_fig13_normalised_by_striker_energy(drawn, fresh):
    for label, speed in zip(("0.1 m/s", "1 m/s", "10 m/s"), (0.1, 1.0, 10.0)):
        result = fresh["fig12", label]
        e0 = 0.5 * BEAD_MASS * speed**2
        twelve, thirteen = drawn["fig12"].data[label], drawn["fig13"].data[label]
        assert twelve["initial_energy"] == pytest.approx(e0, rel=1e-12)
        e = result.energy
        np.testing.assert_allclose(
            twelve["translational"],
            _at_plotted(result, (e["translational_kinetic"] + e["normal_elastic"]) / e0))
        np.testing.assert_allclose(thirteen["rotational_kinetic"],
                                   _at_plotted(result, e["rotational_kinetic"] / e0))
        # By the ledger, what left translation and was not lost to normal
        # damping went through the tangential contacts.
        through_rotation = 1.0 - (e["translational_kinetic"] + e["normal_elastic"]
                                  + e["normal_damping_loss"]) / e0
        np.testing.assert_allclose(thirteen["rotational"], _at_plotted(result, through_rotation),
                                   atol=1e-6)


def test_measured_overlay_shows_trial_means(cache, tmp_path, fresh):
    result = fresh["fig6", "+ Rotational dissipation"]
    rows = ["# synthetic: two trials scaled by 0.9 and 1.1", "sensor,trial,time_s,force_N"]
    keep = slice(0, None, 10)
    for trial, gain in ((1, 0.9), (2, 1.1)):
        for k in range(4):
            rows += [f"{k + 1},{trial},{t:.9e},{gain * f:.9e}" for t, f in
                     zip(result.sensor_time[keep], result.sensor_force[keep, k])]
    csv = tmp_path / "measured.csv"
    csv.write_text("\n".join(rows) + "\n")
    from granchan.io.measured import read_measured

    measured = read_measured(csv)
    six = make_figures(["fig6"], cache, SMALL, measured)["fig6"].data["measured"]
    peak, _ = _independent_peaks(result, 4)
    assert np.allclose(six["peak_force"], peak, rtol=2e-3)  # mean of 0.9 and 1.1 times
    assert np.allclose(six["std"], 0.1 * np.sqrt(2) * peak, rtol=2e-2)
    seven = make_figures(["fig7"], cache, SMALL, measured)["fig7"].data["measured"]
    sim = make_figures(["fig7"], cache, SMALL)["fig7"].data["+ Rotational dissipation"]
    assert np.allclose(seven["speed"], sim["speed"], rtol=2e-2)
    out = invoke(*["plot", "fig4", "--measured", str(csv), "--cache",
                   str(cache.directory), "-o", str(tmp_path)] + _sets())
    assert out.exit_code == 2 and "shows no measurements" in out.output, out.output


def _sets():
    return [arg for item in SMALL for arg in ("--set", item)]


def test_plot_cli_lists_writes_and_rejects(cache, tmp_path):
    listed = invoke("plot", "--list")
    assert listed.exit_code == 0
    assert all(name in listed.output for name in FIGURES)
    made = invoke(*["plot", "fig6", "fig10", "-o", str(tmp_path), "--format", "svg",
                    "--cache", str(cache.directory), "-q"] + _sets())
    assert made.exit_code == 0, made.output
    assert (tmp_path / "fig6.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "fig10.svg").stat().st_size > 5000
    for args, message in ((["plot", "fig2"], "unknown figure 'fig2'"),
                          (["plot", "fig6", "--format", "jpg"], "--format"),
                          (["plot"], "name a figure"),
                          (["plot", "fig6", "--set", "contact.frction=1"], "frction")):
        bad = invoke(*args + ["--cache", str(cache.directory)])
        assert bad.exit_code == 2, bad.output
        assert message in bad.output and "Traceback" not in bad.output


CONFIG = """
[geometry]
kind = "hex-channel"
beads = 6
[solver]
dt = 1e-7
duration = 1e-5
"""


def test_cache_reruns_a_changed_config_and_not_an_unchanged_one(tmp_path):
    cache = RunCache(tmp_path / "runs", progress=False)
    config = load_config(text=CONFIG, name="small")
    first = cache.ensure([config])[0]
    stamp = first.stat().st_mtime_ns
    assert (cache.simulated, cache.reused) == (1, 0)
    # Unchanged (even under another name, or written differently): reused.
    same = load_config(text=CONFIG.replace("beads = 6", "beads = 6  # the same"), name="other")
    assert cache.ensure([config, same]) == [first, first]
    assert (cache.simulated, cache.reused) == (1, 1)
    assert first.stat().st_mtime_ns == stamp
    # Changed: simulated again, into another file; the old one stays valid.
    faster = config.with_overrides(["striker.velocity=0.6"])
    second = cache.ensure([faster])[0]
    assert second != first and cache.simulated == 2
    assert read_run(second, states=False).attrs["config"] == faster.toml
    assert cache.lookup(config) == first


def test_cache_ignores_a_file_whose_recorded_config_differs(tmp_path):
    cache = RunCache(tmp_path / "runs", progress=False)
    config = load_config(text=CONFIG, name="small")
    other = config.with_overrides(["striker.velocity=0.3"])
    # A file under config's name holding another run (a stale or foreign file).
    write_run(cache.path_for(config), other, simulate(other))
    assert cache.lookup(config) is None
    path = cache.ensure([config])[0]
    assert read_run(path, states=False).attrs["config"] == config.toml
    assert cache.simulated == 1


def test_cache_parallel_runs_match_serial(tmp_path):
    configs = [load_config(text=CONFIG, overrides=[f"striker.velocity={v}"], name=f"v{v}")
               for v in (0.4, 0.8)]
    parallel = RunCache(tmp_path / "parallel", jobs=2, progress=False).ensure(configs)
    serial = RunCache(tmp_path / "serial", jobs=1, progress=False).ensure(configs)
    for a, b in zip(parallel, serial):
        np.testing.assert_array_equal(read_run(a).sensor_force, read_run(b).sensor_force)


def _assert_same_run_files(path_a, path_b):
    with h5py.File(path_a) as a, h5py.File(path_b) as b:
        assert {k for k in a.attrs if k != "created"} == {k for k in b.attrs if k != "created"}
        for key in a.attrs:
            if key != "created":
                assert np.array_equal(a.attrs[key], b.attrs[key]), key
        names = []
        a.visit(names.append)
        for name in names:
            if isinstance(a[name], h5py.Dataset):
                assert np.array_equal(a[name][()], b[name][()]), name


@pytest.mark.parametrize("jobs", [1, 2])
def test_cache_runs_a_topology_group_as_one_batch_with_the_files_of_single_runs(
        tmp_path, monkeypatch, jobs):
    configs = [load_config(text=CONFIG, overrides=[f"striker.velocity={0.4 + 0.1 * k}"],
                           name=f"v{k}") for k in range(8)]
    assert plan(configs, workers=jobs) == [list(range(8))]  # one batch, no single run
    calls = []
    monkeypatch.setattr("granchan.simulation.simulate", lambda *a, **k: calls.append(a))
    cache = RunCache(tmp_path / "batched", jobs=jobs, progress=False)
    paths = cache.ensure(configs)  # (jobs=2: in a worker, where simulate is not patched)
    monkeypatch.undo()
    assert calls == [] and cache.simulated == 8
    for config, path in zip(configs, paths):
        alone = tmp_path / f"alone-{config.name}.h5"
        write_run(alone, config, simulate(config))
        _assert_same_run_files(path, alone)
    assert cache.ensure(configs) == paths and cache.reused == 8  # found the batch's files


def test_a_cache_batch_past_its_memory_bound_streams_its_rows_into_the_same_files(
        tmp_path, monkeypatch):
    """A batch whose rows pass cache.STREAM_ABOVE (here 0) streams them to row files as
    it runs and writes each entry from them: byte for byte the entries of the batch that
    held its rows, and no row file is left."""
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")  # (the files record when they were written)
    configs = [load_config(text=CONFIG, overrides=[f"striker.velocity={0.4 + 0.1 * k}"],
                           name=f"v{k}") for k in range(8)]
    held = RunCache(tmp_path / "held", jobs=1, progress=False).ensure(configs)
    monkeypatch.setattr("granchan.batch.cache.STREAM_ABOVE", 0)
    streamed = []
    import granchan.io.member_file as member_file

    real = member_file.MemberFile.append_states
    monkeypatch.setattr(member_file.MemberFile, "append_states",
                        lambda self, rows: streamed.append(1) or real(self, rows))
    paths = RunCache(tmp_path / "streamed", jobs=1, progress=False).ensure(configs)
    assert streamed  # (the rows went through the row files)
    for a, b in zip(held, paths):
        assert Path(a).read_bytes() == Path(b).read_bytes()
    assert not list((tmp_path / "streamed").glob(".*"))  # (no row file left)


def test_cache_plan_splits_a_group_between_workers_and_keeps_small_groups_alone():
    wide = [load_config(text=CONFIG, overrides=[f"striker.velocity={0.4 + 0.01 * k}"])
            for k in range(17)]
    other = [load_config(text=CONFIG, overrides=["geometry.beads=9"])]
    batches = plan(wide + other, workers=2)
    assert batches == [list(range(8)), list(range(8, 17)), [17]]
    assert plan(wide[:7], workers=2) == [[k] for k in range(7)]  # narrower than MIN_WIDTH


# --------------------------------------------------------------------------
# Readability: keys, labels and markers (issue 14)
# --------------------------------------------------------------------------
def _render(result):
    import io

    result.figure.savefig(io.BytesIO(), format="png", dpi=50)
    return result.figure


def test_fig3_has_a_sensor_key_and_leaves_the_free_end_unjoined(cache):
    # 13 beads: the sensors 1, 4, ..., 13 end on the free-end bead
    result = make_figures(["fig3"], cache, ("geometry.beads=13",) + SMALL[1:])["fig3"]
    fig = _render(result)
    bars = [ax for ax in fig.axes if ax.get_ylabel() == "Sensor bead"]
    assert len(bars) == 1
    ticks = [t.get_text() for t in bars[0].get_yticklabels()]
    beads = [str(b) for b in result.data["bead"]]
    assert beads[-1] == "13"
    assert ticks[0] == beads[0] and ticks[-1] == beads[-1] and set(ticks) <= set(beads)
    (main,) = [ax for ax in fig.axes if ax.get_xlabel() == "Time [ms]"]
    (inset,) = main.child_axes
    joined = [line for line in inset.get_lines() if line.get_linestyle() == "--"]
    count = len(result.data["peak_force"])
    assert len(joined) == 1 and len(joined[0].get_xdata()) == count - 1


def test_fig7_names_the_intervals(drawn):
    (ax,) = drawn["fig7"].figure.axes
    assert "interval" in ax.get_xlabel().lower()
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels[:2] == ["1-2", "2-3"]
    np.testing.assert_array_equal(ax.get_xticks()[:2], [1.5, 2.5])


def test_fig8_speeds_differ_by_marker_and_read_on_white(drawn):
    from matplotlib.colors import to_rgb

    (ax,) = drawn["fig8"].figure.axes
    points = [line for line in ax.get_lines() if line.get_linestyle() == "None"]
    markers = [line.get_marker() for line in points]
    assert len(points) == 5 and len(set(markers)) == 5
    for line in points:   # relative luminance well below white's 1.0 (WCAG: contrast >= 3:1)
        r, g, b = (c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4
                   for c in to_rgb(line.get_color()))
        assert 1.05 / (0.2126 * r + 0.7152 * g + 0.0722 * b + 0.05) >= 3.0


def test_fig11_legend_stays_off_the_axes(drawn):
    fig = _render(drawn["fig11"])
    (ax,) = fig.axes
    legend = ax.get_legend()
    assert legend.get_window_extent().y0 >= ax.get_window_extent().y1 - 1


def test_fig13_keys_colour_and_line_style_under_their_own_titles(drawn):
    (ax,) = drawn["fig13"].figure.axes
    legends = [a for a in ax.get_children() if type(a).__name__ == "Legend"]
    titles = sorted(legend.get_title().get_text() for legend in legends)
    assert titles == ["Energy", "Striker speed"]
    speeds = next(lg for lg in legends if lg.get_title().get_text() == "Striker speed")
    assert all("m/s" in t.get_text() for t in speeds.get_texts())
