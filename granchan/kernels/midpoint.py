"""Velocity Verlet's mid-step slip update, d_t += dt v_t(t_n+1/2), per contact, and its kick.

The force evaluation (:func:`granchan.kernels.dem.evaluate` with ``midpoint``)
applies it to each contact just before the contact's law, in the same loop
(one pass over the contacts where a separate update took two): the mid-step
positions (s_n + s_n+1)/2 = s_n+1 - dt/2 v_h and the half-step velocities
v_h, w_h give the slip rate (Eq 7); 0 for a contact that does not touch at
mid-step or has no tangential stiffness. Only the positions and half-step
velocities are read, which the evaluation does not change, so each contact's
update is the one a separate pass before the evaluation made, bit for bit.

The helpers take scalars where they can: Numba helpers taking arrays pay
reference counting on every call, which costs more than the arithmetic.
"""

import math
import sys

from granchan.kernels import _jit
from granchan.kernels._jit import jit


@jit(forceinline=True)
def kick(velocity, acceleration, half, dt):
    """Velocity Verlet's step 1 for one velocity (or spin) component, ``half`` = dt/2:
    (v_h = v + dt/2 a, the drift dt v_h, the predicted v_n+1 = v_h + dt/2 a); the 2D
    and 3D loops' kick and drift and their fused corrections (verlet.py, verlet3.py,
    lane_verlet.py) all take it from here."""
    v_half = velocity + half * acceleration
    return v_half, dt * v_half, v_half + half * acceleration


@jit(inline="always")
def pair_slip_rate(dx, dy, reach, rvx, rvy, omega_i, omega_j, radius_i, radius_j, exact_arm):
    """Slip rate (Eq 7) [m/s] of a pair with centre offset (dx, dy) = s_j - s_i [m],
    relative velocity v_i - v_j [m/s] and spins [rad/s]; 0 if the beads are apart."""
    dist_sq = dx * dx + dy * dy
    if dist_sq >= reach * reach:
        return 0.0
    dist = math.sqrt(dist_sq)
    overlap = reach - dist
    nx = dx / dist
    ny = dy / dist
    arm_i = radius_i - 0.5 * overlap if exact_arm else radius_i
    arm_j = radius_j - 0.5 * overlap if exact_arm else radius_j
    return -rvx * ny + rvy * nx + arm_i * omega_i + arm_j * omega_j


@jit(inline="always")
def wall_slip_rate(dist, radius_i, vx, vy, omega_i, wall_nx, wall_ny, exact_arm):
    """Slip rate [m/s] of a bead at distance dist [m] from a wall of inward normal
    (wall_nx, wall_ny); 0 if apart."""
    overlap = radius_i - dist
    if overlap <= 0.0:
        return 0.0
    arm_i = radius_i - 0.5 * overlap if exact_arm else radius_i
    return vx * wall_ny - vy * wall_nx + arm_i * omega_i


@jit(inline="always")
def mid_pair(c, row, state, half_velocity, n, half, pos, pair_i, pair_j, pair_coef, radius,
             exact_arm):
    """Mid-step slip rate of pair contact c [m/s] (0 without tangential stiffness), its
    coefficients pair_coef[row]; pos: where the positions start in ``state``;
    half_velocity (3N,): v_h, then w_h."""
    if pair_coef[row, 1] <= 0.0:
        return 0.0
    i = pair_i[c]
    j = pair_j[c]
    dx = (state[pos + 2 * j] - half * half_velocity[2 * j]) \
        - (state[pos + 2 * i] - half * half_velocity[2 * i])
    dy = (state[pos + 2 * j + 1] - half * half_velocity[2 * j + 1]) \
        - (state[pos + 2 * i + 1] - half * half_velocity[2 * i + 1])
    return pair_slip_rate(dx, dy, radius[i] + radius[j],
                          half_velocity[2 * i] - half_velocity[2 * j],
                          half_velocity[2 * i + 1] - half_velocity[2 * j + 1],
                          half_velocity[2 * n + i], half_velocity[2 * n + j],
                          radius[i], radius[j], exact_arm)


@jit(inline="always")
def mid_wall(q, state, half_velocity, n, half, pos, wall_of, wall_particle, wall_coef, radius,
             point, normal, exact_arm):
    """Mid-step slip rate of wall contact q [m/s] (0 without tangential stiffness)."""
    if wall_coef[q, 1] <= 0.0:
        return 0.0
    i = wall_particle[q]
    w = wall_of[q]
    dist = (state[pos + 2 * i] - half * half_velocity[2 * i] - point[w, 0]) * normal[w, 0] \
        + (state[pos + 2 * i + 1] - half * half_velocity[2 * i + 1] - point[w, 1]) \
        * normal[w, 1]
    return wall_slip_rate(dist, radius[i], half_velocity[2 * i], half_velocity[2 * i + 1],
                          half_velocity[2 * n + i], normal[w, 0], normal[w, 1], exact_arm)


_jit.stamp_with_sources(globals(), _jit, sys.modules[__name__])
