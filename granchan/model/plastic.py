"""Elastic-perfectly-plastic contacts (Thornton 1997): coefficients and closed forms.

The law itself is :func:`granchan.kernels.plastic.normal_elastic`
(docs/plasticity.md). Here: the per-contact constants the kernel needs, and
Thornton's closed forms the tests check the kernel against.

A contact's limiting pressure p_y combines its two bodies' values as the
softer one's, p_y = min(p_y_i, p_y_j): the contact pressure is capped where
the weaker surface flows. Thornton (1997) treats identical spheres and a
sphere on a rigid wall, where this is his p_y; for two materials it is our
choice (docs/plasticity.md). A rigid wall (or ``yield_pressure = inf``) does
not yield, so a bead on it yields at the bead's p_y.
"""

from __future__ import annotations

import math

import numpy as np

YIELD_VELOCITY_FACTOR = math.sqrt(math.pi**5 / 30.0)  # 3.194 (Thornton 1997, Eq 27)


def yield_point(effective_modulus, effective_radius, yield_pressure):
    """(d_y [m], F_y [N]) at which the Hertz contact pressure reaches p_y."""
    overlap = (math.pi * yield_pressure / (2.0 * effective_modulus)) ** 2 * effective_radius
    force = 4.0 / 3.0 * effective_modulus * math.sqrt(effective_radius) * overlap**1.5
    return overlap, force


def plastic_columns(effective_modulus, effective_radius, yield_pressure):
    """(d_y, F_y, k_p, c_r) of a contact, arrays or scalars (kernels.plastic).

    yield_pressure = inf gives d_y = inf: the contact stays Hertzian.
    """
    e_star = np.asarray(effective_modulus, dtype=float)
    r_star = np.asarray(effective_radius, dtype=float)
    p_y = np.asarray(yield_pressure, dtype=float)
    finite = np.isfinite(p_y)
    p = np.where(finite, p_y, 1.0)
    overlap = np.where(finite, (np.pi * p / (2.0 * e_star)) ** 2 * r_star, np.inf)
    force = np.where(finite, 4.0 / 3.0 * e_star * np.sqrt(r_star) * np.where(
        finite, overlap, 0.0) ** 1.5, 0.0)
    slope = np.where(finite, np.pi * p * r_star, 0.0)
    recovery = np.where(finite, 0.75 * np.sqrt(2.0 * np.pi * p) / e_star, 0.0)
    return overlap, force, slope, recovery


def yield_velocity(yield_pressure, effective_radius, effective_modulus, effective_mass):
    """Thornton's v_y = 3.194 (p_y^5 R*^3 / (E*^4 m*))^0.5 [m/s]: the impact speed that
    just reaches yield (1/2 m* v_y^2 = 2/5 F_y d_y)."""
    return YIELD_VELOCITY_FACTOR * math.sqrt(
        yield_pressure**5 * effective_radius**3 / (effective_modulus**4 * effective_mass))


def restitution(impact_speed, yield_speed):
    """Thornton's coefficient of restitution for v >= v_y (1 below it):

    e = (6 sqrt(3)/5)^0.5 (1 - r^2/6)^0.5 (r / (r + 2 (6/5 - r^2/5)^0.5))^0.25, r = v_y / v.
    """
    if impact_speed <= yield_speed:
        return 1.0
    r = yield_speed / impact_speed
    return (math.sqrt(6.0 * math.sqrt(3.0) / 5.0) * math.sqrt(1.0 - r * r / 6.0)
            * (r / (r + 2.0 * math.sqrt(6.0 / 5.0 - r * r / 5.0))) ** 0.25)


def unloading_radius(effective_modulus, yield_pressure, peak_force, yield_force):
    """Thornton's R_p = 4 E*/(3 F_max) ((2 F_max + F_y) / (2 pi p_y))^1.5 [m]."""
    return (4.0 * effective_modulus / (3.0 * peak_force)
            * ((2.0 * peak_force + yield_force) / (2.0 * math.pi * yield_pressure)) ** 1.5)
