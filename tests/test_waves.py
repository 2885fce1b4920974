"""Wave physics through the time loop: Nesterenko's solitary wave, sensor reading, symmetry."""

import numpy as np
import pytest

from conftest import STEEL_DENSITY, STEEL_E, STEEL_NU, STEEL_R, hertz_coefficient, run_text

DENSITY = STEEL_DENSITY


def nesterenko_speed(max_contact_force):
    """Long-wave solitary-wave speed [m/s] for a maximum contact force [N] (MODEL.md)."""
    diameter = 2 * STEEL_R
    return 0.6802 * (2 * STEEL_E / (diameter * DENSITY**1.5 * (1 - STEEL_NU**2))) ** (1 / 3) \
        * max_contact_force ** (1 / 6)


@pytest.mark.parametrize("speed", [0.55, 5.0])
def test_chain_solitary_wave_speed_matches_nesterenko(speed):
    result = run_text(f"""
[geometry]
kind = "chain"
beads = 40
[striker]
velocity = {speed}
[contact]
tangential = false
axial_damping = 0.0
[solver]
dt = 5e-8
duration = {1.3e-3 * (0.55 / speed) ** (1 / 5)}
output_every = 2
""")
    x = result.position[..., 0]
    overlap = np.clip(2 * STEEL_R - np.diff(x, axis=1), 0, None)   # contact k: beads k, k+1
    force = hertz_coefficient() * overlap**1.5                     # (T, contacts)
    first, last = 12, 32                                           # away from the striker and the end
    peak_time = result.time[np.argmax(force, axis=0)]
    measured = 2 * STEEL_R * (last - first) / (peak_time[last] - peak_time[first])
    peak_force = force.max(axis=0)[first:last + 1]
    assert np.ptp(peak_force) < 0.01 * peak_force.mean()  # a steady solitary wave
    theory = nesterenko_speed(peak_force.mean())
    assert measured == pytest.approx(theory, rel=0.02)
    assert measured > theory  # the discrete chain runs slightly faster


def test_sensor_reads_below_max_contact_force_and_half_at_free_end():
    result = run_text("""
[geometry]
kind = "chain"
beads = 20
[contact]
tangential = false
axial_damping = 0.0
[sensors]
beads = [10, 20]
[solver]
dt = 5e-8
duration = 6e-4
output_every = 1
""")
    x = result.position[..., 0]
    contact = hertz_coefficient() * np.clip(2 * STEEL_R - np.diff(x, axis=1), 0, None) ** 1.5
    sensor = result.sensor_force
    assert sensor.shape[0] == contact.shape[0]  # both sampled every step
    # bead 10 sits between contacts 9 and 10; the sensor is their mean
    np.testing.assert_allclose(sensor[:, 0], 0.5 * (contact[:, 9] + contact[:, 10]),
                               rtol=1e-9, atol=1e-9)
    assert sensor[:, 0].max() < 0.9 * contact[:, 9:11].max()
    # the free-end bead has one contact: it reads half of that contact's force
    np.testing.assert_allclose(sensor[:, 1], 0.5 * contact[:, 19], rtol=1e-9, atol=1e-9)


CHANNEL = """
[geometry]
kind = "hex-channel"
[solver]
dt = 5e-8
duration = 1e-3
"""


def test_channel_is_mirror_symmetric():
    result = run_text(CHANNEL)
    pos, omega = result.position, result.omega
    neck = np.arange(1, 37, 3)
    upper, lower = neck + 1, neck + 2
    spin_scale = np.abs(omega).max()
    assert spin_scale > 10.0  # the pairs do roll
    assert np.abs(pos[:, neck, 1]).max() < 1e-12 * STEEL_R
    assert np.abs(pos[:, 0, 1]).max() < 1e-12 * STEEL_R   # the striker too
    assert np.abs(omega[:, neck]).max() < 1e-9 * spin_scale
    np.testing.assert_allclose(pos[:, upper, 0], pos[:, lower, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pos[:, upper, 1], -pos[:, lower, 1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(omega[:, upper], -omega[:, lower], rtol=0, atol=1e-9 * spin_scale)
