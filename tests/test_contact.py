"""granchan.model.contact: the contact coefficients reduce to the paper's."""

import numpy as np
import pytest

from granchan.model.contact import (FRICTION, HERTZ, MINDLIN, NORMAL_DAMPING, TANGENTIAL_DAMPING,
                              normal_compliance, pair_coefficients, shear_compliance,
                              wall_coefficients)

from conftest import STEEL_E, STEEL_M, STEEL_NU, STEEL_R

OPTIONS = dict(tangential=True, axial_damping=6.313e-3, rotational_damping=6.375e-2)


def steel(n):
    return (np.full(n, STEEL_R), np.full(n, STEEL_M), np.full(n, STEEL_E), np.full(n, STEEL_NU))


def test_identical_beads_give_the_papers_coefficients():
    rows = pair_coefficients(*steel(2), np.array([0]), np.array([1]), friction=0.099,
                             damping_mass="bead", **OPTIONS)[0]
    e, nu, r = STEEL_E, STEEL_NU, STEEL_R
    assert rows[HERTZ] == pytest.approx(np.sqrt(2 * r) * e / (3 * (1 - nu**2)), rel=1e-12)
    assert rows[HERTZ] == pytest.approx(1.0421e10, rel=1e-4)  # MODEL.md
    assert rows[MINDLIN] == pytest.approx(np.sqrt(2 * r) * e / ((1 + nu) * (2 - nu)), rel=1e-12)
    assert rows[NORMAL_DAMPING] == pytest.approx(6.313e-3 * np.sqrt(STEEL_M * rows[HERTZ]))
    assert rows[TANGENTIAL_DAMPING] / rows[NORMAL_DAMPING] == pytest.approx(6.375e-2 / 6.313e-3)
    assert rows[FRICTION] == 0.099
    effective = pair_coefficients(*steel(2), np.array([0]), np.array([1]), friction=0.099,
                                  damping_mass="effective", **OPTIONS)[0]
    assert effective[NORMAL_DAMPING] == pytest.approx(rows[NORMAL_DAMPING] / np.sqrt(2))


@pytest.mark.parametrize("stiffness", ["paper", "mindlin"])
def test_wall_coefficients_eq15_and_eq16(stiffness):
    e, nu, r = STEEL_E, STEEL_NU, STEEL_R
    wall_n = np.array([normal_compliance(e, nu)])
    wall_s = np.array([shear_compliance(e, nu)])
    rows = wall_coefficients(*steel(1), wall_n, wall_s, np.array([0]), np.array([0]),
                             friction=0.099, wall_stiffness=stiffness, wall_damping=True,
                             **OPTIONS)[0]
    assert rows[HERTZ] == pytest.approx(2 * np.sqrt(r) * e / (3 * (1 - nu**2)), rel=1e-12)
    assert rows[HERTZ] == pytest.approx(1.4738e10, rel=1e-4)
    if stiffness == "paper":  # Eq 16 as printed
        expected = 4 * np.sqrt(2 * r) * e / ((1 + nu) * (2 - nu))
    else:  # Mindlin's sphere on a half-space of the same material
        expected = 2 * np.sqrt(r) * e / ((1 + nu) * (2 - nu))
    assert rows[MINDLIN] == pytest.approx(expected, rel=1e-12)
    assert rows[NORMAL_DAMPING] == pytest.approx(6.313e-3 * np.sqrt(STEEL_M * rows[HERTZ]))
    rigid = wall_coefficients(*steel(1), np.zeros(1), np.zeros(1), np.array([0]), np.array([0]),
                              friction=0.099, wall_stiffness=stiffness, wall_damping=False,
                              **OPTIONS)[0]
    assert rigid[HERTZ] == pytest.approx(2 * rows[HERTZ])  # only the bead deforms
    assert rigid[TANGENTIAL_DAMPING] == 0.0


def test_axial_only_has_no_tangential_coefficients():
    rows = pair_coefficients(*steel(2), np.array([0]), np.array([1]), friction=0.099,
                             damping_mass="bead", tangential=False, axial_damping=0.0,
                             rotational_damping=0.1)[0]
    assert rows[MINDLIN] == rows[TANGENTIAL_DAMPING] == rows[NORMAL_DAMPING] == 0.0
