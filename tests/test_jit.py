"""The kernels' JIT policy, state layout and contact law (granchan.kernels)."""

import math

import numba
import pytest

from granchan.kernels import _jit, dem, law

HERTZ_ONLY = (math.inf, 0.0, 0.0, 0.0)  # Thornton columns d_y, F_y, k_p, c_r of a Hertz contact


def test_jit_passes_extra_options_on():
    def twice(values):
        total = 0.0
        for k in numba.prange(values.shape[0]):
            total += 2.0 * values[k]
        return total

    kernel = _jit.jit(parallel=True)(twice)
    assert kernel.targetoptions["parallel"] is True
    assert _jit.jit(twice, inline="always").targetoptions["inline"] == "always"
    assert kernel.targetoptions["nogil"] is True and type(kernel._cache).__name__ != "NullCache"


def test_jit_refuses_to_override_the_policy():
    with pytest.raises(TypeError, match="fastmath"):
        _jit.jit(fastmath=True)


def test_layout_names_each_block():
    at = dem.layout(3, 4, 2)
    assert (at.position, at.velocity, at.angle, at.omega) == (0, 6, 12, 15)
    assert (at.pair_slip, at.wall_slip, at.pair_history, at.wall_history) == (18, 22, 24, 28)
    assert (at.ledger, at.total) == (30, 35)


def test_pair_law_is_hertz_on_a_head_on_pair():
    # two beads on the x axis overlapping by d: f_n = A d^1.5 along x, no torque
    radius, d, hertz = 1e-3, 1e-6, 1e10
    touch, overlap, fx, fy, torque_i, torque_j, *_ = law.pair_law(
        2 * radius - d, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, radius, radius, hertz, 0.0, 0.0,
        0.0, 0.0, *HERTZ_ONLY, True, False, False, False)
    assert touch and overlap == pytest.approx(d, rel=1e-9)
    assert fx == pytest.approx(hertz * d ** 1.5, rel=1e-9)
    assert fy == 0.0 and torque_i == 0.0 and torque_j == 0.0


def test_laws_of_open_contacts_are_zero_and_finite():
    apart = law.pair_law(3e-3, 1e-3, 1.0, -2.0, 5.0, 7.0, 1e-7, 0.0, 1e-3, 1e-3, 1e10, 1e8,
                         1.0, 1.0, 0.3, *HERTZ_ONLY, True, True, True, True)
    wall = law.wall_law(0.0, 2e-3, 1.0, -2.0, 5.0, 1e-7, 0.0, 1e-3, 0.0, 0.0, 0.0, 1.0, 1e10,
                        1e8, 1.0, 1.0, 0.3, *HERTZ_ONLY, True, True, True, True)
    for result in (apart, wall):
        assert result[0] is False
        assert result[6] == 1e-7  # the slip is left as it was
        assert all(v == 0.0 and math.isfinite(v) for k, v in enumerate(result[1:]) if k != 5)


def test_coulomb_truncation_books_the_removed_spring_energy():
    # a sliding wall contact: the slip is cut to mu f_n / K, the energy removed booked
    radius, d, hertz, k_coef, mu = 1e-3, 1e-6, 1e10, 1e9, 0.1
    slip = 1e-5
    result = law.wall_law(0.0, radius - d, 0.0, 0.0, 0.0, slip, 0.0, radius, 0.0, 0.0, 0.0,
                          1.0, hertz, k_coef, 0.0, 0.0, mu, *HERTZ_ONLY, True, False, True,
                          False)
    stiffness = k_coef * math.sqrt(d)
    limit = mu * hertz * d ** 1.5 / stiffness
    assert result[6] == pytest.approx(limit, rel=1e-12)
    assert result[8] == pytest.approx(0.5 * stiffness * (slip ** 2 - limit ** 2), rel=1e-12)
