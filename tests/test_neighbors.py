"""granchan.kernels.neighbors: contact lists equal brute force and follow contacts through
rebuilds."""

import numpy as np
import pytest

from conftest import STEEL_R, hex_packing, pair_gaps, run_text

from granchan.kernels.neighbors import build_pairs, build_wall_contacts, carry_over

R = STEEL_R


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


def test_cell_list_contacts_equal_brute_force_contacts():
    pk = hex_packing(7, 30)
    skin = 0.1 * R
    pair_i, pair_j = build_pairs(pk.position, pk.radius, skin)
    i, j, gap = pair_gaps(pk)
    near = gap < skin
    assert set(zip(pair_i.tolist(), pair_j.tolist())) == set(zip(i[near].tolist(),
                                                                 j[near].tolist()))
