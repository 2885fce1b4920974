"""granchan.kernels.law, the contact law: two-body collisions against analytic results
(Hertz, Tsuji, Coulomb sliding), and the law evaluated directly."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from granchan.kernels import law
from granchan.model.contact import damping_from_restitution, restitution_from_damping

from conftest import STEEL_M, STEEL_R, hertz_coefficient, run_text

TWO_BEADS = """
[geometry]
kind = "particles"
[[geometry.particle]]
position = [0.0, 0.0]
velocity = [{v}, 0.0]
[[geometry.particle]]
position = [0.01905, 0.0]
velocity = [{mv}, 0.0]
[contact]
axial_damping = {an}
rotational_damping = 0.0
damping_mass = "{mass}"
[solver]
dt = {dt}
duration = {duration}
output_every = 1
"""


def collide(v, an=0.0, dt=1e-8, duration=None, mass="bead"):
    """Two identical beads approaching at +-v [m/s]."""
    # Hertz contact time scales as v^-1/5; 65 us at 0.55 m/s relative... leave margin.
    duration = duration or 2.0e-4 * (1.0 / max(v, 0.1)) ** 0.2
    return run_text(TWO_BEADS.format(v=v, mv=-v, an=an, dt=dt, duration=duration, mass=mass))


def hertz_prediction(relative_speed, reduced_mass, hertz):
    """Maximum overlap, peak force and contact time of an elastic Hertz impact."""
    overlap = (5 * reduced_mass * relative_speed**2 / (4 * hertz)) ** 0.4
    shape, _ = quad(lambda x: 1.0 / np.sqrt(1.0 - x**2.5), 0.0, 1.0)
    return overlap, hertz * overlap**1.5, 2.0 * shape * overlap / relative_speed


def overlap_history(result):
    gap = np.linalg.norm(result.position[:, 1] - result.position[:, 0], axis=1)
    return 2 * STEEL_R - gap


@pytest.mark.parametrize("speed", [0.1, 1.0])
def test_hertz_head_on_collision(speed):
    result = collide(speed)
    overlap = overlap_history(result)
    _, peak, contact_time = hertz_prediction(2 * speed, STEEL_M / 2, hertz_coefficient())
    force = hertz_coefficient() * np.clip(overlap, 0, None) ** 1.5
    touching = result.time[overlap > 0]
    measured_time = touching[-1] - touching[0] + result.dt  # samples are dt apart
    assert force.max() == pytest.approx(peak, rel=5e-3)
    assert measured_time == pytest.approx(contact_time, rel=5e-3)
    # Undamped: the beads rebound with their impact speeds.
    assert result.velocity[-1, 0, 0] == pytest.approx(-speed, rel=1e-6)
    assert result.velocity[-1, 1, 0] == pytest.approx(speed, rel=1e-6)
    assert np.abs(result.omega[-1]).max() == 0.0


def restitution(result, speed):
    return (result.velocity[-1, 1, 0] - result.velocity[-1, 0, 0]) / (2 * speed)


def test_tsuji_restitution_is_independent_of_speed():
    an = 0.02
    values = [restitution(collide(v, an=an), v) for v in (0.1, 1.0, 10.0)]
    assert max(values) - min(values) < 5e-3 * np.mean(values)
    # ... and it is the restitution the Tsuji mapping predicts.
    assert np.mean(values) == pytest.approx(restitution_from_damping(an), rel=5e-3)
    assert np.mean(values) < 0.99


def test_restitution_falls_as_axial_damping_grows():
    values = [restitution(collide(1.0, an=an), 1.0) for an in (0.0, 0.01, 0.05, 0.2)]
    assert values[0] == pytest.approx(1.0, abs=1e-6)
    assert all(a > b for a, b in zip(values, values[1:]))


def test_restitution_config_key_is_converted_through_tsuji():
    a_n = damping_from_restitution(0.9)
    assert restitution_from_damping(a_n) == pytest.approx(0.9, abs=1e-9)
    text = TWO_BEADS.format(v=1.0, mv=-1.0, an=0.0, dt=1e-8, duration=2e-4, mass="bead")
    text = text.replace("axial_damping = 0.0", "restitution = 0.9")
    result = run_text(text)
    assert restitution(result, 1.0) == pytest.approx(0.9, rel=5e-3)
    # the "effective" damping mass needs a larger a_n for the same restitution
    assert damping_from_restitution(0.9, "effective") == pytest.approx(np.sqrt(2) * a_n, rel=1e-9)


OBLIQUE_WALL = """
[geometry]
kind = "particles"
[[geometry.particle]]
position = [0.0, {y0}]
velocity = [{vt}, {vn}]
omega = {omega}
[[geometry.wall]]
point = [0.0, 0.0]
normal = [0.0, 1.0]
{wall}
[contact]
friction = {mu}
wall_friction = {mu}
axial_damping = {an}
rotational_damping = 0.0
[solver]
dt = 1e-8
duration = 1.5e-4
output_every = 10
"""


@pytest.mark.parametrize("wall", ["rigid = true", ""])
@pytest.mark.parametrize("an", [0.0, 0.05])
def test_gross_sliding_impulse_is_friction_times_normal_impulse(wall, an):
    mu, vt, vn = 0.2, 3.0, -0.5
    result = run_text(OBLIQUE_WALL.format(y0=STEEL_R, vt=vt, vn=vn, omega=0.0, wall=wall,
                                          mu=mu, an=an))
    momentum = STEEL_M * result.velocity[-1, 0] - STEEL_M * np.array([vt, vn])
    normal_impulse, tangential_impulse = momentum[1], -momentum[0]
    assert normal_impulse > 0  # the wall pushed the bead back
    assert tangential_impulse == pytest.approx(mu * normal_impulse, rel=2e-3)
    # sliding friction spins the bead up: I dw = R J_t (torque opposes slip)
    inertia = 0.4 * STEEL_M * STEEL_R**2
    assert result.omega[-1, 0] == pytest.approx(-STEEL_R * tangential_impulse / inertia,
                                                rel=1e-6)
    # every joule is booked: sliding loss dominates the ledger
    assert result.closure_error < 1e-6
    assert result.energy["friction_loss"][-1] > 0


HERTZ_ONLY = (math.inf, 0.0, 0.0, 0.0)  # Thornton columns d_y, F_y, k_p, c_r of a Hertz contact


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
