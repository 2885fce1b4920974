"""The reproduction report (granchan.report): its numbers, the open-choices study, the file.

Small versions of the paper's configs (12 beads, 0.5 ms, dt = 1e-7 s) with
the energy shares taken at 0.4 ms; each number is checked against an
independent computation from a fresh simulation.
"""

import dataclasses

import numpy as np
import pytest

from granchan.batch.cache import RunCache, run_key
from granchan.figures import figure_configs
from granchan.report.paper import NUMBERS, PAPER_NUMBERS, headline, verdict
from granchan.report.study import CHOICES, apply_setting, run_study
from granchan.report.write import main, write_report
from granchan.simulation import simulate

SMALL = ("geometry.beads=12", "solver.duration=5e-4", "solver.dt=1e-7")
AT = 4e-4  # [s] inside the small runs
LABELS = ("Axial only", "+ Rotational", "+ Axial dissipation", "+ Rotational dissipation")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return RunCache(tmp_path_factory.mktemp("cache"), progress=False)


def _translational(result, t):
    e = result.energy
    return np.interp(t, result.sensor_time, e["translational_kinetic"] + e["normal_elastic"])


def test_headline_numbers_match_independent_measurements(cache):
    head = headline(cache, SMALL, at=AT)
    chain = simulate(figure_configs("fig3", SMALL)["damped"])
    peaks = chain.sensor_force.max(axis=0)
    assert head.values["attenuation_1d"] == pytest.approx(100 * (1 - peaks[-2] / peaks[0]),
                                                          abs=0.05)
    end = chain.sensor_time[np.argmax(chain.sensor_force[:, -1])]
    assert head.values["energy_loss_1d"] == pytest.approx(
        100 * (1 - _translational(chain, end) / chain.initial_energy), abs=0.05)
    variants = [simulate(c) for c in figure_configs("fig6", SMALL).values()]
    e0 = variants[0].initial_energy
    drops = [100 * (_translational(a, AT) - _translational(b, AT)) / e0
             for a, b in zip(variants, variants[1:])]
    got = [head.values[k] for k in ("rotational_share", "axial_damping_loss",
                                    "rotational_damping_loss")]
    np.testing.assert_allclose(got, drops, atol=1e-9)
    assert head.values["force_sensor1"] == pytest.approx(variants[-1].sensor_force[:, 0].max(),
                                                         rel=1e-3)
    for key in ("exponent_0.1", "exponent_10"):
        assert 0.1 < head.values[key] < 0.25
        assert head.stderr[key] > 0


def test_a_choice_is_applied_only_where_it_can_change_the_run():
    configs = figure_configs("fig6", SMALL)
    every = tuple(True for _ in CHOICES)
    axial = configs["Axial only"]
    assert apply_setting(axial, every).toml == axial.toml  # no tangential force, no damping
    chain = figure_configs("fig3", SMALL)["damped"]
    changed = apply_setting(chain, every)
    assert changed.contact.damping_mass == "effective"
    assert changed.contact.wall_friction == chain.contact.wall_friction  # no walls
    full = configs["+ Rotational dissipation"]
    flipped = apply_setting(full, every).contact
    assert (flipped.damping_mass, flipped.wall_friction, flipped.wall_tangential_damping,
            flipped.wall_tangential_stiffness, flipped.coulomb_normal_force) == (
        "effective", 0.0, False, "mindlin", "elastic")


def test_the_skipped_choices_really_do_not_change_an_undamped_run():
    rotational = figure_configs("fig6", SMALL)["+ Rotational"]  # a_n = a_t = 0
    skipped = [c.override for c in CHOICES if not c.relevant(rotational)]
    assert len(skipped) == 3  # damping mass, wall damper, Coulomb cap's normal force
    a = simulate(rotational)
    b = simulate(rotational.with_overrides(skipped))
    np.testing.assert_array_equal(a.sensor_force, b.sensor_force)
    np.testing.assert_array_equal(a.energy["friction_loss"], b.energy["friction_loss"])


def test_study_measures_every_combination(cache):
    choices = CHOICES[:2]  # damping mass, wall friction
    study = run_study(cache, choices, SMALL, at=AT)
    assert len(study.settings) == 4
    paper, walls, mass, both = (study.values[f] for f in study.settings)  # (mass, walls) flips
    # The 1D chain has no walls: only the damping mass changes its numbers.
    assert walls["energy_loss_1d"] == paper["energy_loss_1d"]
    assert both["energy_loss_1d"] == mass["energy_loss_1d"]
    assert mass["energy_loss_1d"] < paper["energy_loss_1d"]  # half the damping mass
    # Frictionless walls take less from translation when rotation is on.
    assert walls["rotational_share"] < paper["rotational_share"]
    reference = figure_configs("fig6", SMALL)["+ Rotational"].with_overrides(
        ["solver.sensor_every=10", "solver.output_every=4000", "contact.wall_friction=0.0",
         f"solver.duration={AT}"])  # (the variants run to the shares' time: study.until)
    assert cache.lookup(reference) is not None  # the study's runs are in the cache
    assert run_key(reference) != run_key(figure_configs("fig6", SMALL)["+ Rotational"])


def test_verdicts_follow_the_papers_precision():
    loss = NUMBERS["energy_loss_1d"]  # 21.5%, one decimal
    assert verdict(loss, 21.54) == "agrees"
    assert verdict(loss, 21.6).startswith("differs (higher")
    force = NUMBERS["force_sensor1"]  # "about 300 N": within 10%
    assert verdict(force, 318.0) == "agrees" and verdict(force, 340.0).startswith("differs")


def test_report_file_has_every_number_and_the_study(cache, tmp_path):
    path = write_report(tmp_path / "REPORT.md", cache, overrides=SMALL, at=AT,
                        choices=CHOICES[:2])
    text = path.read_text()
    for number in PAPER_NUMBERS:
        assert f"| {number.what} |" in text
    for heading in ("## The paper's numbers", "## The open choices", "### One choice at a time",
                    "### The closest setting for each number", "### Conclusion"):
        assert heading in text
    assert "Not the paper's set-up" in text
    assert text.count("| damping_mass=effective, wall_friction=0 |") >= 1
    assert "## Bead-wall friction as a continuous unknown" in text


def test_report_command_fails_in_one_line(tmp_path, capsys):
    code = main(["-o", str(tmp_path / "R.md"), "--cache", str(tmp_path / "c"), "--no-study",
                 "-q", "--set", "contact.frction=1"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("granchan: error:") and "\n" not in err


def test_report_text_does_not_change_with_the_checkout(cache, tmp_path):
    """`make figures` must leave a fresh clone clean: no code digest, and docs/model.md cited."""
    path = write_report(tmp_path / "R.md", cache, overrides=SMALL, at=AT, choices=CHOICES[:1])
    text = path.read_text()
    assert "digest" not in text
    assert "docs/model.md" in text and " MODEL.md" not in text


def test_variants_stopped_at_the_shares_time_give_the_study_the_same_numbers():
    """The study runs the four 1-2-1 variants only to the shares' time (study.until): on the
    paper's own configs, with the study's sampling, every energy sample and sensor sample
    up to the 1 ms point is the 2 ms run's bit for bit, and so are the numbers the study
    reads (channel_numbers, the peak force at Fig 6's position 10)."""
    from granchan.analysis import wave_table
    from granchan.figures._cases import case_configs
    from granchan.report.paper import SHARE_TIME, channel_numbers
    from granchan.report.study import STUDY_SAMPLING, until

    variants = case_configs("variants", list(STUDY_SAMPLING))
    whole = {k: simulate(c) for k, c in variants.items()}
    cut = {k: simulate(c) for k, c in until(variants, SHARE_TIME).items()}
    for label in variants:
        a, b = whole[label], cut[label]
        n = len(b.sensor_time)
        assert b.sensor_time[-1] == pytest.approx(SHARE_TIME) and n < len(a.sensor_time)
        assert np.array_equal(a.sensor_time[:n], b.sensor_time)
        assert np.array_equal(a.sensor_force[:n], b.sensor_force)
        for term, series in a.energy.items():
            assert np.array_equal(series[:n], b.energy[term]), term
    assert channel_numbers(cut, SHARE_TIME) == channel_numbers(whole, SHARE_TIME)
    full = list(variants)[-1]
    assert wave_table(cut[full]).peak_force[9] == wave_table(whole[full]).peak_force[9]


@pytest.mark.parametrize("flips", [(False,) * 5, (True,) * 5], ids=["paper", "alternatives"])
def test_speed_runs_stopped_past_their_peaks_give_the_study_the_same_exponents(flips):
    """The study runs the full model at the five striker speeds only to study.SPEED_UNTIL:
    with the study's sampling, on the paper's setting and with every alternative, the Fig 8
    exponents (and their standard errors) from the samples up to there are those of the
    2 ms runs, exactly; each stop is past the last peak the fit reads (a stopped run is the
    longer run's first steps bit for bit, as the variants' test shows)."""
    from granchan.analysis import wave_table
    from granchan.report.paper import exponent_numbers, paper_configs
    from granchan.report.study import (SPEED_UNTIL, STUDY_SAMPLING, apply_setting,
                                       until_peaks)

    speeds = {k: apply_setting(c, flips) for k, c in
              paper_configs((), STUDY_SAMPLING)[2].items()}
    whole = {k: simulate(c) for k, c in speeds.items()}
    cut = {}
    for (label, config), stopped in zip(speeds.items(), until_peaks(speeds).values()):
        run, n = whole[label], int(round(stopped.solver.duration / config.solver.dt)) // 10 + 1
        assert stopped.solver.duration == SPEED_UNTIL[config.striker.velocity] < 2e-3
        assert wave_table(run).peak_time[:10].max() < 0.8 * stopped.solver.duration
        cut[label] = dataclasses.replace(run, sensor_time=run.sensor_time[:n],
                                         sensor_force=run.sensor_force[:n])
    assert exponent_numbers(cut) == exponent_numbers(whole)
