"""`granchan synth` and `granchan fit` through typer's CliRunner: outputs, and every bad input."""

import json
import os
import re

import pytest

from conftest import CHAIN22, invoke

from granchan.model.config import load_config
from granchan.io.measured import read_measured


SENSORS = 8  # beads 1, 4, ..., 22


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A config and synthetic waveform and peaks files made by `granchan synth`."""
    folder = tmp_path_factory.mktemp("fit")
    config = folder / "chain.toml"
    config.write_text(CHAIN22)
    paths = {"config": config, "folder": folder}
    for name, extra in (("waves", []), ("peaks", ["--peaks"]),
                        ("volts", ["--peaks", "--calibration", "50"])):
        paths[name] = folder / f"{name}.csv"
        result = invoke("synth", str(config), "-o", str(paths[name]), "--seed", "7",
                        *extra)
        assert result.exit_code == 0, result.output
    return paths


def fit_args(files, measured, *extra):
    return ["fit", str(measured), "--config", str(files["config"]), "--workers", "2", *extra]


def test_synth_is_deterministic_and_says_what_it_is(files, tmp_path):
    again = tmp_path / "again.csv"
    result = invoke("synth", str(files["config"]), "-o", str(again), "--seed", "7")
    assert result.exit_code == 0, result.output
    assert again.read_bytes() == files["waves"].read_bytes()
    other = tmp_path / "other.csv"
    invoke("synth", str(files["config"]), "-o", str(other), "--seed", "8")
    assert other.read_bytes() != again.read_bytes()
    head = files["waves"].read_text().splitlines()[:4]
    assert head[0].startswith("# SYNTHETIC data")
    assert head[1] == f"# config: {files['config']}"
    assert "contact.axial_damping=0.006313" in head[2] and "solver.dt=1e-07" in head[2]
    assert head[3].startswith("# seed 7: 5 trials, gain noise 0.03")
    data = read_measured(files["waves"])
    assert data.sensors.tolist() == list(range(1, SENSORS + 1))
    assert data.trials.tolist() == [1, 2, 3, 4, 5]
    peaks = read_measured(files["peaks"])
    assert peaks.kind == "peaks" and len(peaks.sensor) == 5 * SENSORS
    volts = read_measured(files["volts"], 50.0)
    assert volts.peak_force.tolist() == pytest.approx(peaks.peak_force.tolist(), rel=1e-8)


def test_synth_noise_scatters_peaks_by_the_requested_fraction(files, tmp_path):
    path = tmp_path / "many.csv"
    result = invoke("synth", str(files["config"]), "-o", str(path), "--peaks",
                    "--trials", "200", "--noise", "0.05", "--seed", "1")
    assert result.exit_code == 0, result.output
    data = read_measured(path)
    first = data.peak_force[data.sensor == 1]
    assert first.std(ddof=1) / first.mean() == pytest.approx(0.05, rel=0.15)
    assert data.peak_time[data.sensor == 1].std() == pytest.approx(2e-6, rel=0.25)


def test_fit_json_output_config_and_plot(files, tmp_path):
    fitted, figure = tmp_path / "fitted.toml", tmp_path / "fit.png"
    result = invoke(*fit_args(files, files["waves"], "-p",
                              "contact.axial_damping=3e-3:0:0.05", "--json", "-o",
                              str(fitted), "--plot", str(figure), "--profile",
                              "contact.axial_damping:4e-3:8e-3:3"))
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    (param,) = report["parameters"]
    assert param["key"] == "contact.axial_damping" and param["initial"] == 3e-3
    assert abs(param["value"] - 6.313e-3) < 3 * param["stderr"]
    assert report["sensors"] == list(range(1, SENSORS + 1)) and report["target"] == "peaks"
    assert report["simulations"] >= 4 and report["wall_time_s"] > 0
    assert report["correlation"] == [[1.0]] and report["dof"] == SENSORS - 1
    assert len(report["profile"]["chi_square"]) == 3
    assert load_config(fitted).contact.axial_damping == pytest.approx(param["value"])
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fit_text_report_and_profile_only(files):
    result = invoke(*fit_args(files, files["volts"], "--calibration", "50", "-p",
                              "contact.axial_damping=3e-3", "--target", "peaks"))
    assert result.exit_code == 0, result.output
    assert "contact.axial_damping" in result.stdout and "reduced chi-square" in result.stdout
    result = invoke(*fit_args(files, files["waves"], "--target", "waveform",
                              "--align", "first-peak", "--profile",
                              "contact.axial_damping:5e-3:7e-3:3"))
    assert result.exit_code == 0, result.output
    assert "chi-square profile of contact.axial_damping" in result.stdout
    assert "4 simulations" in result.stdout


HEADER = "sensor,trial,time_s,force_N\n"
GOOD = "1,1,0,0\n1,1,1e-6,2\n1,1,2e-6,1\n"


@pytest.mark.parametrize("text, message", [
    ("sensor,trial,force_N\n1,1,3\n", r"bad.csv:1: header .*missing column time_s"),
    ("sensor,time_s,force_N\n1,0,3\n", r"bad.csv:1: header: missing column\(s\) trial"),
    (HEADER + GOOD + "1,2,0,x\n", r"bad.csv:5: column 4 \(force_N\): expected a number, got 'x'"),
    (HEADER + GOOD + "1,2,0,NaN\n", r"bad.csv:5: column 4 \(force_N\): expected a finite number"),
    (HEADER + GOOD + "1,1,1.5e-6,0\n", r"bad.csv:5: column 3 \(time_s\): expected a time after "
                                       r"2e-06 s"),
    (HEADER + GOOD + "9,1,0,0\n9,1,1e-6,2\n9,1,2e-6,1\n",
     rf"bad.csv:5: column 1 \(sensor\): sensor 9 does not exist; the config has sensor "
     rf"positions 1..{SENSORS}"),
    ("", r"bad.csv: empty file"),
    ("# nothing here\n", r"bad.csv: empty file"),
    (HEADER, r"bad.csv:1: header only, no data rows"),
    ("sensor,trial,time_s,voltage_V\n" + GOOD, r"bad.csv:1: column 4 \(voltage_V\): voltages "
                                               r"need --calibration"),
])
def test_malformed_files_fail_with_line_column_and_exit_2(files, text, message):
    bad = files["folder"] / "bad.csv"
    bad.write_text(text)
    result = invoke(*fit_args(files, bad, "-p", "contact.axial_damping"))
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("granchan: error: ")
    assert re.search(message, lines[0]), lines[0]
    assert result.stdout == ""  # nothing fitted, nothing reported


@pytest.mark.parametrize("extra, message", [
    (["-p", "contact.bogus"], "unknown config key"),
    (["-p", "contact.torque_arm"], "expected a numeric key"),
    ([], "nothing to do"),
    (["-p", "contact.axial_damping", "--target", "shape"], "--target: expected one of"),
    (["-p", "contact.axial_damping", "--align", "trigger"], "--align: expected one of"),
    (["-p", "contact.axial_damping", "--spread", "max"], "--spread: expected one of"),
    (["-p", "contact.axial_damping", "--align", "first-peak", "--set", "solver.dt=-1"],
     "solver.dt"),
    (["--profile", "contact.axial_damping:0:1", "-o", "x.toml"], "--profile"),
    (["--profile", "contact.axial_damping:0:1:3", "-o", "x.toml"], "nothing fitted to write"),
    (["-p", "contact.axial_damping", "--plot", "fit.xyz"], "unknown figure format 'xyz'"),
    (["-p", "contact.axial_damping", "--calibration", "2"], "applies to voltage_V data"),
])
def test_bad_options_exit_2(files, extra, message):
    result = invoke(*fit_args(files, files["peaks"], *extra))
    assert result.exit_code == 2, result.output
    assert message in result.stderr


def test_align_needs_peak_times(files, tmp_path):
    bare = tmp_path / "bare.csv"
    bare.write_text("sensor,trial,peak_force_N\n1,1,250\n2,1,240\n3,1,230\n")
    result = invoke(*fit_args(files, bare, "-p", "contact.axial_damping",
                              "--align", "first-peak"))
    assert result.exit_code == 2 and "--align first-peak needs peak times" in result.stderr


def test_synth_never_leaves_a_half_file(files, tmp_path, monkeypatch):
    target = tmp_path / "out.csv"
    result = invoke("synth", str(files["config"]), "-o", str(target), "--set",
                    "solver.dt=-1")
    assert result.exit_code == 2 and not target.exists()

    def disk_full(src, dst):  # the rename fails after the temporary file was written
        assert os.path.getsize(src) > 0
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", disk_full)
    result = invoke("synth", str(files["config"]), "-o", str(target), "--seed", "1")
    assert isinstance(result.exception, OSError)
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary


@pytest.mark.parametrize("extra, message", [
    (["--noise", "0.5"], "--noise: expected a relative scatter from 0 to 0.2"),
    (["--noise", "-0.1"], "--noise"),
    (["--every", "0us"], "--every: expected a positive sample interval"),
    (["--jitter", "fast"], "--jitter: expected a time such as 1ms"),
    (["--seed", "-3"], "--seed: expected a whole number >= 0"),
    (["--calibration", "0"], "--calibration: expected a positive N/V"),
])
def test_synth_bad_options_exit_2(files, tmp_path, extra, message):
    target = tmp_path / "out.csv"
    result = invoke("synth", str(files["config"]), "-o", str(target), *extra)
    assert result.exit_code == 2, result.output
    assert message in result.stderr and not target.exists()


def test_synth_leaves_out_sensors_the_wave_has_not_reached(files, tmp_path):
    target = tmp_path / "short.csv"
    result = invoke("synth", str(files["config"]), "-o", str(target), "--peaks",
                    "--seed", "1", "--set", "solver.duration=3e-4")
    assert result.exit_code == 0, result.output
    data = read_measured(target)
    kept = data.sensors.tolist()
    assert kept[0] == 1 and 1 < len(kept) < SENSORS  # the wave is ~0.1 ms per sensor
    assert kept == list(range(1, len(kept) + 1))
    left_out = ", ".join(str(s) for s in range(len(kept) + 1, SENSORS + 1))
    assert f"left out sensor(s) {left_out}: no peak inside the run" in target.read_text()


def test_fit_sensors_gains_and_warnings_in_json(files):
    result = invoke(*fit_args(files, files["peaks"], "-p",
                              "contact.axial_damping=3e-3:0:0.05", "--sensors", "1-6",
                              "--gain-error", "0.03", "--free-gain", "--json"))
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["sensors"] == [1, 2, 3, 4, 5, 6] and report["dof"] == 6 - 1 - 1
    assert report["gain_error"] == 0.03 and report["free_gain"] is True
    assert len(report["gains"]["sensor"]) == 6 and report["gains"]["overall"] > 0
    assert isinstance(report["warnings"], list)
    assert report["warnings"] == []  # the right config, a good fit
    result = invoke(*fit_args(files, files["peaks"], "-p",
                              "contact.axial_damping=1e-3:0:2e-3", "--json"))
    warnings = json.loads(result.stdout)["warnings"]
    assert any("sits on its bound 0.002" in w for w in warnings)
    # A header naming another config, settings that differ, and the misfit they cause.
    other = files["folder"] / "other.toml"
    other.write_text(files["config"].read_text().replace("beads = 22", "beads = 25"))
    result = invoke("fit", str(files["peaks"]), "-c", str(other), "--workers", "1",
                    "-p", "contact.axial_damping=7e-3:0:0.05", "--json")
    assert result.exit_code == 0, result.output
    warnings = json.loads(result.stdout)["warnings"]
    assert any("header names config" in w and "other.toml" in w for w in warnings)
    assert any("settings the fit's config does not have: geometry.beads=22" in w
               for w in warnings)
    assert any("reduced chi-square" in w and "far above 1" in w for w in warnings)
    lines = [line for line in result.stderr.splitlines() if line.startswith("granchan: warning")]
    assert len(lines) == len(warnings) == 3


def test_posterior_json_samples_and_corner_plot(files, tmp_path):
    chain, figure = tmp_path / "chain.csv", tmp_path / "fit.png"
    result = invoke(*fit_args(files, files["peaks"], "-p",
                              "contact.axial_damping=5e-3:0:0.05", "--posterior",
                              "--steps", "6", "--walkers", "4", "--samples",
                              str(chain), "--plot", str(figure), "--json"))
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    (param,) = report["parameters"]
    post = param["posterior"]
    assert post["credible_95"][0] <= post["credible_68"][0] <= post["median"]
    assert post["median"] <= post["credible_68"][1] <= post["credible_95"][1]
    assert 0 <= report["posterior"]["acceptance_fraction"] <= 1
    assert len(report["posterior"]["autocorrelation_time"]) == 1
    assert len(chain.read_text().splitlines()) == 2 + 6 * 4
    assert (tmp_path / "fit-corner.png").read_bytes()[:4] == b"\x89PNG"
    assert any("autocorrelation" in w for w in report["warnings"])  # 6 steps: too short


@pytest.mark.parametrize("extra, message", [
    (["--samples", "c.csv"], "--samples: saves the posterior's chain; give --posterior"),
    (["--gain-error", "2"], "--gain-error: expected a relative calibration uncertainty"),
    (["--sensors", "1-30"], "--sensors: no data for sensor(s) 9"),
])
def test_bad_fit_options_exit_2(files, extra, message):
    result = invoke(*fit_args(files, files["peaks"], "-p", "contact.axial_damping",
                              *extra))
    assert result.exit_code == 2, result.output
    assert message in result.stderr
