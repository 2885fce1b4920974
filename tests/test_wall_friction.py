"""The wall-friction estimate: roots, precision intervals and the joint compromise on
curves whose answers are known; the settings reach only runs they can change."""

import numpy as np
import pytest

from granchan.figures._cases import case_configs
from granchan.report.paper import NUMBERS
from granchan.report.wall_friction import SHARE_KEYS, _setting, estimate, render_wall_friction


def linear_shares(roots, slopes):
    """Shares linear in mu_w, equal to the paper's value at roots[key]."""
    grid = np.linspace(0.0, 0.1, 11)
    return grid, {k: NUMBERS[k].paper + slopes[k] * (grid - roots[k]) for k in SHARE_KEYS}


def test_one_value_fits_all_three_when_the_roots_coincide():
    grid, shares = linear_shares(dict.fromkeys(SHARE_KEYS, 0.03), dict(zip(SHARE_KEYS,
                                                                          (400, -40, -300))))
    result = estimate(grid, shares, 100 - 200 * grid)
    for key in SHARE_KEYS:
        assert result[key].best == pytest.approx(0.03, abs=1e-5)
        lo, hi = result[key].interval  # within the paper's precision: tolerance / |slope|
        half = NUMBERS[key].tolerance() / abs({"rotational_share": 400, "axial_damping_loss": 40,
                                               "rotational_damping_loss": 300}[key])
        assert hi - lo == pytest.approx(2 * half, rel=0.05)
    joint = result["all"]
    assert joint.best == pytest.approx(0.03, abs=1e-5) and joint.force10 == pytest.approx(94.0)
    assert all(abs(joint.misfit[k]) < NUMBERS[k].tolerance() for k in SHARE_KEYS)


def test_disagreeing_roots_and_a_share_out_of_reach():
    roots = dict(zip(SHARE_KEYS, (0.01, 0.02, 0.5)))  # the last is outside the grid
    grid, shares = linear_shares(roots, dict(zip(SHARE_KEYS, (400, -40, -30))))
    result = estimate(grid, shares, np.full(len(grid), 50.0))
    assert result["rotational_share"].best == pytest.approx(0.01, abs=1e-5)
    assert result["rotational_damping_loss"].best is None
    joint = result["all"]
    assert not all(abs(joint.misfit[k]) < NUMBERS[k].tolerance() for k in SHARE_KEYS)


def test_settings_reach_only_the_runs_they_change():
    variants = case_configs("variants")
    axial, full = variants["Axial only"], list(variants.values())[-1]
    assert _setting(axial, 0.01, "effective").toml == axial.toml  # no tangential contacts
    changed = _setting(full, 0.01, "effective")
    assert changed.contact.wall_friction == 0.01 and changed.contact.damping_mass == "effective"
    undamped = variants["+ Rotational"]
    assert _setting(undamped, 0.01, "effective").contact.damping_mass == "bead"


def test_render_names_the_verdict():
    from granchan.report.wall_friction import WallFrictionStudy

    grid, shares = linear_shares(dict(zip(SHARE_KEYS, (0.01, 0.02, 0.03))),
                                 dict(zip(SHARE_KEYS, (400, -40, -300))))
    study = WallFrictionStudy(grid, {"bead": shares}, {"bead": 60 - grid},
                              {"bead": estimate(grid, shares, 60 - grid)})
    text = "\n".join(render_wall_friction(study))
    assert "no single value fits all three" in text and "mu_w = 0.0100 to 0.0300" in text


def test_the_section_does_not_change_with_wall_time_or_the_cache():
    """figures/REPORT.md is committed: make figures must leave a fresh clone clean."""
    import dataclasses

    from granchan.report.wall_friction import WallFrictionStudy

    grid, shares = linear_shares(dict(zip(SHARE_KEYS, (0.01, 0.02, 0.03))),
                                 dict(zip(SHARE_KEYS, (400, -40, -300))))
    study = WallFrictionStudy(grid, {"bead": shares}, {"bead": 60 - grid},
                              {"bead": estimate(grid, shares, 60 - grid)})
    again = dataclasses.replace(study, seconds=study.seconds + 37.0, runs=study.runs + 5)
    assert render_wall_friction(again) == render_wall_friction(study)
