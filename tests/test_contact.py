"""Contact coefficients reduce to the paper's; contact lists equal brute force."""

import numpy as np
import pytest

from granchan.model.contact import (FRICTION, HERTZ, MINDLIN, NORMAL_DAMPING, TANGENTIAL_DAMPING,
                              normal_compliance, pair_coefficients, shear_compliance,
                              wall_coefficients)
from granchan.kernels.neighbors import build_pairs, build_wall_contacts, carry_over

from conftest import STEEL_E, STEEL_M, STEEL_NU, STEEL_R, run_text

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


def brute_force_pairs(position, radius, skin):
    gap = np.linalg.norm(position[:, None] - position[None], axis=2) \
        - radius[:, None] - radius[None]
    i, j = np.nonzero(np.triu(gap < skin, k=1))
    return i, j


@pytest.mark.parametrize("seed", range(4))
def test_cell_grid_pairs_equal_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 400
    position = rng.uniform(0, 0.3, size=(n, 2)) * [1.0, 0.2 + seed]
    radius = rng.uniform(0.004, 0.01, size=n)
    skin = 0.002
    got = build_pairs(position, radius, skin)
    want = brute_force_pairs(position, radius, skin)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


def test_wall_contacts_and_carry_over():
    position = np.array([[0.0, 0.0095], [0.05, 0.02], [0.1, 0.0101]])
    radius = np.full(3, 0.01)
    walls, particles = build_wall_contacts(position, radius, np.zeros((1, 2)),
                                           np.array([[0.0, 1.0]]), 0.001)
    np.testing.assert_array_equal(particles, [0, 2])
    np.testing.assert_array_equal(walls, [0, 0])
    values = carry_over(np.array([0, 0, 2]), np.array([1, 3, 3]), np.array([1.0, 2.0, 3.0]),
                        np.array([0, 1, 2]), np.array([3, 2, 3]), 4)
    np.testing.assert_array_equal(values, [2.0, 0.0, 3.0])


def test_contacts_open_close_and_form_through_rebuilds():
    # Beads in a line with gaps, offset sideways so every impact is oblique:
    # each contact forms (from beyond the Verlet skin, so the lists must be
    # rebuilt), loads its tangential spring, opens again, and the next forms.
    beads = "\n".join(f"[[geometry.particle]]\nposition = [{0.03 * k}, {0.003 * k}]\n"
                      for k in range(1, 6))
    result = run_text(f"""
[geometry]
kind = "particles"
[[geometry.particle]]
position = [0.0, 0.0]
velocity = [2.0, 0.0]
{beads}
[contact]
friction = 0.3
[sensors]
beads = []
[solver]
dt = 2e-8
duration = 3e-2
output_every = 100
""")
    assert result.complete and result.rebuilds >= 5
    assert result.closure_error < 1e-6
    assert result.energy["friction_loss"][-1] + result.energy["tangential_damping_loss"][-1] > 0
    assert result.energy["rotational_kinetic"][-1] > 0
    gaps = np.linalg.norm(np.diff(result.position, axis=1), axis=2) - 2 * STEEL_R
    touched = (gaps < 0).any(axis=0)
    assert touched[:4].all()      # neighbouring pairs made contact in turn ...
    assert np.all(gaps[-1] > 0)   # ... and every contact opened again
    assert result.energy["tangential_elastic"][-1] == 0.0
