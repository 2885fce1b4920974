"""Contact laws: material pair -> contact coefficients (Yang & Sutton 2015, Eqs 4-16).

All coefficients are per pair, from effective radius and moduli, so that
heterogeneous beads work; for identical beads they reduce to the paper's:

- Hertz (Johnson 1985, Eq 4/15):  F = A d^1.5,  A = 4/3 E* sqrt(R*),
  1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j,  R* = R_i R_j/(R_i + R_j).
  Identical spheres: A = sqrt(2R) E/(3(1-nu^2)); sphere-wall (wall of the same
  material, R* = R): A_w = 2 sqrt(R) E/(3(1-nu^2)).
- Mindlin tangential stiffness (Eq 10): K = 8 G* a = 8 G* sqrt(R* d_n),
  1/G* = (2-nu_i)/G_i + (2-nu_j)/G_j,  G = E/(2(1+nu)).
  Identical spheres: K = sqrt(2R) E/((1+nu)(2-nu)) d_n^0.5.
  Walls: "mindlin" is the same law with R* = R; "paper" is Eq 16 as printed,
  4 sqrt(2R) E/((1+nu)(2-nu)) d_n^0.5, i.e. 2 sqrt(2) times Mindlin's value.
- Tsuji damping (Tsuji, Tanaka & Ishida 1992, Eqs 5/12):
  c_n = a_n sqrt(m_d A) d_n^0.25,  c_t = a_t sqrt(m_d A) d_n^0.25,
  with the damping mass m_d = 2 m_i m_j/(m_i+m_j) ("bead": the paper's m for
  identical beads) or m_i m_j/(m_i+m_j) ("effective"); a wall contact uses the
  particle's mass in both cases (the wall's mass is infinite).

A rigid wall has 1/E = 0 and 1/G = 0: only the bead's compliance counts.

- Thornton (1997) elastic-plastic normal law (contact.normal = "thornton",
  docs/plasticity.md): d_y, F_y, k_p, c_r from E*, R* and the contact's
  limiting pressure p_y = min(p_y_i, p_y_j) (a wall: min(bead, wall), a rigid
  wall counts as inf); granchan.model.plastic. With "hertz" (or p_y = inf)
  d_y = inf and the law is Hertz's.

Coefficients are returned as rows ``[A, K_coef, cn_coef, ct_coef, mu, d_y, F_y,
k_p, c_r]`` for contact.normal = "thornton", and as their first HERTZ_COLUMNS
``[A, K_coef, cn_coef, ct_coef, mu]`` for Hertz (the kernels then keep no
per-contact history: granchan.kernels.dem.layout), with ``K = K_coef sqrt(d_n)``, ``c_n = cn_coef d_e^0.25``
(d_e the elastic overlap, d_n for Hertz), ``c_t = ct_coef d_n^0.25``.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from granchan.model.plastic import plastic_columns

# Columns of a contact-coefficient row.
HERTZ, MINDLIN, NORMAL_DAMPING, TANGENTIAL_DAMPING, FRICTION = range(5)
YIELD_OVERLAP, YIELD_FORCE, PLASTIC_SLOPE, RECOVERY = range(5, 9)  # Thornton's d_y, F_y, k_p, c_r
N_COEFFICIENTS = 9
HERTZ_COLUMNS = FRICTION + 1  # a Hertz row (granchan.kernels.dem.HERTZ_COLUMNS)

PAPER_WALL_FACTOR = 2.0 * math.sqrt(2.0)  # Eq 16 as printed / Mindlin's sphere-plane value


def normal_compliance(youngs_modulus, poisson_ratio):
    """(1 - nu^2)/E [1/Pa]; 0 for a rigid body (E = inf)."""
    return (1.0 - poisson_ratio**2) / youngs_modulus


def shear_compliance(youngs_modulus, poisson_ratio):
    """(2 - nu)/G with G = E/(2(1+nu)) [1/Pa]; 0 for a rigid body."""
    return (2.0 - poisson_ratio) * 2.0 * (1.0 + poisson_ratio) / youngs_modulus


def hertz_coefficient(radius_eff, normal_compliance_sum):
    """A = 4/3 E* sqrt(R*) [N/m^1.5] (Eq 4, Eq 15); scalars or arrays."""
    return 4.0 / 3.0 * np.sqrt(radius_eff) / normal_compliance_sum


def _plastic(rows, e_comp, r_eff, yield_pressure):
    """Fill the Thornton columns of ``rows`` from 1/E* = e_comp and R* (d_y = inf where
    p_y is inf; a Hertz run's rows, yield_pressure None, have no such columns)."""
    if yield_pressure is None:
        return
    e_star = 1.0 / e_comp
    (rows[:, YIELD_OVERLAP], rows[:, YIELD_FORCE], rows[:, PLASTIC_SLOPE],
     rows[:, RECOVERY]) = plastic_columns(e_star, r_eff, yield_pressure)


def pair_coefficients(radius, mass, youngs_modulus, poisson_ratio, i, j, *, tangential,
                      friction, axial_damping, rotational_damping, damping_mass,
                      yield_pressure=None):
    """Coefficient rows for bead-bead contacts (i[k], j[k]).

    radius, mass, youngs_modulus, poisson_ratio: (N,) per particle [m, kg, Pa, -].
    i, j: (P,) integer particle indices. yield_pressure: (N,) [Pa] (inf: does
    not yield) for contact.normal = "thornton", None for Hertz.
    Returns (P, N_COEFFICIENTS) float64, (P, HERTZ_COLUMNS) for Hertz.
    """
    ri, rj = radius[i], radius[j]
    mi, mj = mass[i], mass[j]
    r_eff = ri * rj / (ri + rj)
    e_comp = (normal_compliance(youngs_modulus[i], poisson_ratio[i])
              + normal_compliance(youngs_modulus[j], poisson_ratio[j]))
    g_comp = (shear_compliance(youngs_modulus[i], poisson_ratio[i])
              + shear_compliance(youngs_modulus[j], poisson_ratio[j]))
    hertz = 4.0 / 3.0 * np.sqrt(r_eff) / e_comp
    reduced = mi * mj / (mi + mj)
    m_damp = 2.0 * reduced if damping_mass == "bead" else reduced
    rows = np.zeros((len(i), HERTZ_COLUMNS if yield_pressure is None else N_COEFFICIENTS))
    rows[:, HERTZ] = hertz
    rows[:, NORMAL_DAMPING] = axial_damping * np.sqrt(m_damp * hertz)
    if tangential:
        rows[:, MINDLIN] = 8.0 * np.sqrt(r_eff) / g_comp
        rows[:, TANGENTIAL_DAMPING] = rotational_damping * np.sqrt(m_damp * hertz)
        rows[:, FRICTION] = friction
    _plastic(rows, e_comp, r_eff, None if yield_pressure is None
             else np.minimum(yield_pressure[i], yield_pressure[j]))
    return rows


def identical_particles(packing, plastic: bool) -> bool:
    """Whether every particle's inputs to the pair coefficients (radius, mass, E, nu and,
    for Thornton, the yield pressure) are the same bytes: then every pair's coefficient
    row is the same numbers, and one row serves all (granchan.kernels.dem.ContactList;
    40 bytes a Hertz pair, 72 a Thornton pair, less)."""
    columns = [packing.radius, packing.mass, packing.youngs_modulus, packing.poisson_ratio]
    if plastic:
        columns.append(packing.yield_pressure)
    table = np.ascontiguousarray(np.stack(columns, axis=1), dtype=np.float64)
    keys = table.view(np.dtype((np.void, table.itemsize * table.shape[1]))).ravel()
    return bool(len(keys) > 0 and (keys == keys[0]).all())


def wall_coefficients(radius, mass, youngs_modulus, poisson_ratio, wall_normal_compliance,
                      wall_shear_compliance, particle, wall, *, tangential, friction,
                      axial_damping, rotational_damping, wall_stiffness, wall_damping,
                      yield_pressure=None, wall_yield_pressure=None):
    """Coefficient rows for bead-wall contacts (particle[k], wall[k]).

    wall_normal_compliance, wall_shear_compliance: (W,) [1/Pa], 0 for a rigid wall.
    wall_stiffness: "paper" (Eq 16 as printed) or "mindlin".
    wall_damping: False drops the walls' tangential dashpot.
    yield_pressure (N,), wall_yield_pressure (W,) [Pa] (inf for a rigid wall):
    for contact.normal = "thornton", None for Hertz (rows as pair_coefficients').
    """
    r = radius[particle]
    e_comp = normal_compliance(youngs_modulus[particle], poisson_ratio[particle]) \
        + wall_normal_compliance[wall]
    g_comp = shear_compliance(youngs_modulus[particle], poisson_ratio[particle]) \
        + wall_shear_compliance[wall]
    hertz = 4.0 / 3.0 * np.sqrt(r) / e_comp
    m_damp = mass[particle]
    rows = np.zeros((len(particle), HERTZ_COLUMNS if yield_pressure is None
                     else N_COEFFICIENTS))
    rows[:, HERTZ] = hertz
    rows[:, NORMAL_DAMPING] = axial_damping * np.sqrt(m_damp * hertz)
    if tangential:
        factor = PAPER_WALL_FACTOR if wall_stiffness == "paper" else 1.0
        rows[:, MINDLIN] = factor * 8.0 * np.sqrt(r) / g_comp
        if wall_damping:
            rows[:, TANGENTIAL_DAMPING] = rotational_damping * np.sqrt(m_damp * hertz)
        rows[:, FRICTION] = friction
    _plastic(rows, e_comp, r, None if yield_pressure is None
             else np.minimum(yield_pressure[particle], wall_yield_pressure[wall]))
    return rows


# --------------------------------------------------------------------------
# Tsuji restitution <-> a_n
# --------------------------------------------------------------------------
def damping_mass_factor(damping_mass: str) -> float:
    """sqrt(m_d / m_red) for two identical beads: the a_n -> beta scale.

    The relative overlap of a collision obeys m_red d'' = -(A d^1.5 + a_n
    sqrt(m_d A) d^0.25 d'); in units of the maximum overlap and Hertz time it
    becomes x'' = -x^1.5 - beta x^0.25 x' with beta = a_n sqrt(m_d/m_red), so
    the restitution depends on beta alone, not on the impact speed.
    """
    return math.sqrt(2.0) if damping_mass == "bead" else 1.0


@lru_cache(maxsize=256)
def restitution_from_beta(beta: float) -> float:
    """Restitution of the scaled Tsuji contact x'' = -x^1.5 - beta x^0.25 x'.

    Starts at x = 0 with x' = 1 and integrates until the (non-pulling) force
    first vanishes on the way out; the particles then separate with the
    speed they have at that instant, and e is that speed.
    """
    if beta == 0.0:
        return 1.0

    def rhs(_, y):
        x, v = y
        x = max(x, 0.0)
        return [v, -(x**1.5) - beta * x**0.25 * v]

    def force_zero(_, y):
        x, v = y
        x = max(x, 0.0)
        return x**1.5 + beta * x**0.25 * v if v < 0 else 1.0

    force_zero.terminal = True
    force_zero.direction = -1
    from scipy.integrate import solve_ivp  # (SciPy when a restitution is asked for)

    solution = solve_ivp(rhs, (0.0, 50.0), [0.0, 1.0], events=force_zero,
                         rtol=1e-11, atol=1e-13, max_step=0.01)
    if solution.t_events[0].size == 0:
        return 0.0  # over-damped: the beads never separate (within the horizon)
    return float(-solution.y_events[0][0][1])


def restitution_from_damping(axial_damping: float, damping_mass: str = "bead") -> float:
    """Bead-bead restitution coefficient e of a Tsuji contact with constant a_n."""
    return restitution_from_beta(float(axial_damping) * damping_mass_factor(damping_mass))


def damping_from_restitution(restitution: float, damping_mass: str = "bead") -> float:
    """Inverse of :func:`restitution_from_damping`: the a_n giving bead-bead restitution e."""
    if restitution >= 1.0:
        return 0.0
    low, high = 0.0, 0.05
    while restitution_from_beta(high) > restitution:
        high *= 2.0
        if high > 50.0:
            raise ValueError(f"restitution {restitution} is too small for a Tsuji contact")
    from scipy.optimize import brentq

    beta = brentq(lambda b: restitution_from_beta(b) - restitution, low, high, xtol=1e-12)
    return beta / damping_mass_factor(damping_mass)
