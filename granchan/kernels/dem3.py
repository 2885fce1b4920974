"""3D: the state layout and the force evaluation (rk4.integrate3; verlet.integrate3).

``geometry.dimension = 3``. The state is the 2D one (:mod:`granchan.kernels.dem`)
with its blocks made 3-vectors, and the angle made a unit quaternion:

    [ position (3N) | velocity (3N) | orientation (4N) | omega (3N) |
      pair slip xi (3P) | wall slip xi (3Q) | pair history (P) | wall history (Q) |
      ledger (5) ]

The layout is a :data:`dem.Layout` (its ``angle`` block holds the
orientations (w, x, y, z) per particle), and the kernels take the 2D
kernels' named tuples (``ContactList``, ``Bodies`` with (W, 3) walls,
``LawOptions``, ``Sensing``, ``Probe``, ``Schedule``, ``Outputs`` with
position, velocity, omega (T, N, 3) and the orientations (T, N, 4) in its
``angle`` field), and return the same status codes. The law is
:mod:`granchan.kernels.law3`; the orientation follows q' = 1/2 (0, w) q (w in
the lab frame) and is normalised at the start of every step; a sphere's
orientation does not enter its dynamics. Sensors read x-forces as in 2D.
"""

import math
import sys
from collections import namedtuple

import numpy as np

from granchan.kernels import _jit, dem, law, law3, midpoint, plastic, record3
from granchan.kernels._jit import jit, jit_borrowing
from granchan.kernels.dem import HERTZ_COLUMNS, FRICTION_LOSS, N_LEDGER


# Velocity Verlet's part of an evaluation (kernels/verlet3.py), fused into its pair and
# wall loops: on (bool); dt [s]; half_velocity (6N,) v_h, w_h; changed (P + Q + 1,) int64,
# changed[0] the count, then the contacts (pair c, wall contact P + q) whose xi the
# truncation changed; before (3 (P + Q),) their xi before it, by contact
Midstep = namedtuple("Midstep", ["on", "dt", "half_velocity", "changed", "before"])


@jit
def no_midstep():
    """The :data:`Midstep` of an RK4 evaluation (off)."""
    return Midstep(False, 0.0, np.zeros(0), np.zeros(1, np.int64), np.zeros(0))


@jit
def layout3(n, n_pairs, n_wall, plastic):
    """Offsets of the 3D state's blocks (a :data:`dem.Layout`) for N particles, P pairs,
    Q wall contacts; the history blocks are empty unless ``plastic``."""
    pair_slip = 13 * n
    wall_slip = pair_slip + 3 * n_pairs
    pair_history = wall_slip + 3 * n_wall
    wall_history = pair_history + (n_pairs if plastic else 0)
    ledger = wall_history + (n_wall if plastic else 0)
    return dem.Layout(0, 3 * n, 6 * n, 10 * n, pair_slip, wall_slip, pair_history,
                      wall_history, ledger, ledger + N_LEDGER)


@jit
def loop_start3(state, contacts, bodies, outputs):
    """N, the :data:`dem.Layout`, a :data:`dem.Probe` and the (N, 3) positions in ``state``."""
    n = bodies.radius.shape[0]
    at = layout3(n, contacts.pair_i.shape[0], contacts.wall_of.shape[0],
                 contacts.pair_coef.shape[1] > HERTZ_COLUMNS)
    n_sensors = outputs.sensor_force.shape[1]
    probe = dem.Probe(np.zeros(n_sensors), np.zeros(n_sensors), np.zeros(dem.N_ENERGY),
                      np.zeros(1))
    return n, at, probe, state[at.position:at.velocity].reshape(n, 3)


@jit_borrowing
def evaluate3(state, deriv, contacts, bodies, options, truncate, sample, sensing, probe,
              midstep):
    """Derivative ``deriv`` of the 3D ``state``; optionally truncate and sample (as
    :func:`granchan.kernels.dem.evaluate`; ``truncate`` also projects each xi onto its
    tangent plane). The orientations' rates are left 0: :func:`orientation_rates`.

    ``midstep`` (:data:`Midstep`; RK4: :func:`no_midstep`): with ``on``, first
    xi += dt xi'(mid-step) for each contact touching at ``state``'s positions
    (velocity Verlet's step 2: kernels/verlet3.py; a contact apart there is reset
    to 0 whatever its mid-step rate), and list the contacts the truncation changes;
    the velocity and spin blocks of ``deriv`` are then the forces and torques
    (verlet3.correct3 divides them by the masses and inertias).
    """
    # (Compiled without reference counting, as dem.evaluate: its helpers take arrays.)
    pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef = contacts
    radius, mass, inertia, wall_point, wall_normal = bodies
    coulomb_total, exact_arm = options
    sensor_slot, x0, _ = sensing
    front, back, energy, worst = probe
    mid_on, mid_dt, half_velocity, changed, before = midstep
    mid_half = 0.5 * mid_dt
    n = radius.shape[0]
    n_pairs = pair_i.shape[0]
    plastic = pair_coef.shape[1] > HERTZ_COLUMNS
    step = law.row_step(pair_coef)
    at = layout3(n, n_pairs, wall_of.shape[0], plastic)
    pos, vel, quat, om, led = at.position, at.velocity, at.angle, at.omega, at.ledger
    if not mid_on:  # (Verlet moves the positions itself)
        for k in range(3 * n):
            deriv[pos + k] = state[vel + k]
    for k in range(3 * n):
        deriv[vel + k] = 0.0
        deriv[om + k] = 0.0
    if not mid_on:  # (the orientations' rates: orientation_rates, RK4 only)
        for k in range(4 * n):
            deriv[quat + k] = 0.0
    sums, deepest = dem.start_sums(sample, front, back)

    for c in range(pair_i.shape[0]):
        i = pair_i[c]
        j = pair_j[c]
        slot = at.pair_slip + 3 * c
        held = at.pair_history + c
        dx = state[pos + 3 * j] - state[pos + 3 * i]
        dy = state[pos + 3 * j + 1] - state[pos + 3 * i + 1]
        dz = state[pos + 3 * j + 2] - state[pos + 3 * i + 2]
        reach = radius[i] + radius[j]
        dist_sq = dx * dx + dy * dy + dz * dz
        if dist_sq >= reach * reach:
            reset_open3(state, deriv, slot, held, plastic, truncate, mid_on)
            continue
        dist = math.sqrt(dist_sq)
        overlap = reach - dist
        inverse = 1.0 / dist
        arm_i = radius[i] - 0.5 * overlap if exact_arm else radius[i]
        arm_j = radius[j] - 0.5 * overlap if exact_arm else radius[j]
        xi_x = state[slot]
        xi_y = state[slot + 1]
        xi_z = state[slot + 2]
        r = c * step  # (its coefficient row: law.row_step)
        if mid_on and pair_coef[r, 1] > 0.0:
            # mid-step positions (s_n + s_n+1)/2 = s_n+1 - dt/2 v_h, velocities v_h, w_h
            mx = dx - mid_half * (half_velocity[3 * j] - half_velocity[3 * i])
            my = dy - mid_half * (half_velocity[3 * j + 1] - half_velocity[3 * i + 1])
            mz = dz - mid_half * (half_velocity[3 * j + 2] - half_velocity[3 * i + 2])
            mid_sq = mx * mx + my * my + mz * mz
            if mid_sq < reach * reach:  # (apart at mid-step: no slip)
                mid_dist = math.sqrt(mid_sq)
                mid_inverse = 1.0 / mid_dist
                mid_overlap = reach - mid_dist
                mid_i = radius[i] - 0.5 * mid_overlap if exact_arm else radius[i]
                mid_j = radius[j] - 0.5 * mid_overlap if exact_arm else radius[j]
                w = 3 * n
                r_x, r_y, r_z = law3.slip_rate3(
                    mx * mid_inverse, my * mid_inverse, mz * mid_inverse, mid_inverse,
                    half_velocity[3 * i] - half_velocity[3 * j],
                    half_velocity[3 * i + 1] - half_velocity[3 * j + 1],
                    half_velocity[3 * i + 2] - half_velocity[3 * j + 2],
                    mid_i * half_velocity[w + 3 * i] + mid_j * half_velocity[w + 3 * j],
                    mid_i * half_velocity[w + 3 * i + 1] + mid_j * half_velocity[w + 3 * j + 1],
                    mid_i * half_velocity[w + 3 * i + 2] + mid_j * half_velocity[w + 3 * j + 2],
                    xi_x, xi_y, xi_z)
                xi_x += mid_dt * r_x
                xi_y += mid_dt * r_y
                xi_z += mid_dt * r_z
        law_out = law3.contact_law3(
            overlap, inverse, dx * inverse, dy * inverse, dz * inverse,
            state[vel + 3 * i] - state[vel + 3 * j],
            state[vel + 3 * i + 1] - state[vel + 3 * j + 1],
            state[vel + 3 * i + 2] - state[vel + 3 * j + 2],
            arm_i * state[om + 3 * i] + arm_j * state[om + 3 * j],
            arm_i * state[om + 3 * i + 1] + arm_j * state[om + 3 * j + 1],
            arm_i * state[om + 3 * i + 2] + arm_j * state[om + 3 * j + 2],
            xi_x, xi_y, xi_z, state[held] if plastic else 0.0,
            pair_coef[r, 0], pair_coef[r, 1], pair_coef[r, 2], pair_coef[r, 3],
            pair_coef[r, 4], pair_coef[r, 5] if plastic else math.inf,
            pair_coef[r, 6] if plastic else 0.0, pair_coef[r, 7] if plastic else 0.0,
            pair_coef[r, 8] if plastic else 0.0, coulomb_total, truncate)
        if mid_on and (law_out[6] != xi_x or law_out[7] != xi_y or law_out[8] != xi_z):
            _note_change(changed, before, c, xi_x, xi_y, xi_z)
        sums = keep3(state, deriv, at, slot, held, i, arm_i, plastic, truncate or mid_on,
                     law_out, sums)
        for a in range(3):
            deriv[vel + 3 * j + a] += law_out[a]
            deriv[om + 3 * j + a] -= arm_j * law_out[3 + a]
        if sample:
            ratio = overlap / min(radius[i], radius[j])
            if ratio > deepest:
                deepest = ratio
            dem._sensor_pair(i, j, law_out[0], sensor_slot, x0, front, back)

    for q in range(wall_of.shape[0]):
        i = wall_particle[q]
        w = wall_of[q]
        slot = at.wall_slip + 3 * q
        held = at.wall_history + q
        x = state[pos + 3 * i]
        y = state[pos + 3 * i + 1]
        z = state[pos + 3 * i + 2]
        dist = (x - wall_point[w, 0]) * wall_normal[w, 0] + (y - wall_point[w, 1]) \
            * wall_normal[w, 1] + (z - wall_point[w, 2]) * wall_normal[w, 2]
        overlap = radius[i] - dist
        if overlap <= 0.0:
            reset_open3(state, deriv, slot, held, plastic, truncate, mid_on)
            continue
        arm = radius[i] - 0.5 * overlap if exact_arm else radius[i]
        xi_x = state[slot]
        xi_y = state[slot + 1]
        xi_z = state[slot + 2]
        if mid_on and wall_coef[q, 1] > 0.0:
            mid_dist = dist - mid_half * (half_velocity[3 * i] * wall_normal[w, 0]
                                          + half_velocity[3 * i + 1] * wall_normal[w, 1]
                                          + half_velocity[3 * i + 2] * wall_normal[w, 2])
            mid_overlap = radius[i] - mid_dist
            if mid_overlap > 0.0:
                mid_arm = radius[i] - 0.5 * mid_overlap if exact_arm else radius[i]
                spin = 3 * n + 3 * i
                r_x, r_y, r_z = law3.slip_rate3(
                    -wall_normal[w, 0], -wall_normal[w, 1], -wall_normal[w, 2], 0.0,
                    half_velocity[3 * i], half_velocity[3 * i + 1], half_velocity[3 * i + 2],
                    mid_arm * half_velocity[spin], mid_arm * half_velocity[spin + 1],
                    mid_arm * half_velocity[spin + 2], xi_x, xi_y, xi_z)
                xi_x += mid_dt * r_x
                xi_y += mid_dt * r_y
                xi_z += mid_dt * r_z
        # n from the centre towards the wall: minus the inward normal; j is the wall
        law_out = law3.contact_law3(
            overlap, 0.0, -wall_normal[w, 0], -wall_normal[w, 1], -wall_normal[w, 2],
            state[vel + 3 * i], state[vel + 3 * i + 1], state[vel + 3 * i + 2],
            arm * state[om + 3 * i], arm * state[om + 3 * i + 1],
            arm * state[om + 3 * i + 2], xi_x, xi_y, xi_z,
            state[held] if plastic else 0.0,
            wall_coef[q, 0], wall_coef[q, 1], wall_coef[q, 2], wall_coef[q, 3],
            wall_coef[q, 4], wall_coef[q, 5] if plastic else math.inf,
            wall_coef[q, 6] if plastic else 0.0, wall_coef[q, 7] if plastic else 0.0,
            wall_coef[q, 8] if plastic else 0.0, coulomb_total, truncate)
        if mid_on and (law_out[6] != xi_x or law_out[7] != xi_y or law_out[8] != xi_z):
            _note_change(changed, before, n_pairs + q, xi_x, xi_y, xi_z)
        sums = keep3(state, deriv, at, slot, held, i, arm, plastic, truncate or mid_on,
                     law_out, sums)
        if sample:
            ratio = overlap / radius[i]
            if ratio > deepest:
                deepest = ratio

    if not mid_on:  # (Verlet divides in its velocity correction, one pass fewer)
        for p in range(n):
            for a in range(3):
                deriv[vel + 3 * p + a] /= mass[p]
                deriv[om + 3 * p + a] /= inertia[p]
    for k in range(N_LEDGER):
        deriv[led + k] = sums[k]
    if sample:
        record3.store_energy3(state, at, mass, inertia, sums[N_LEDGER], sums[N_LEDGER + 1],
                              energy)
        worst[0] = deepest


@jit(inline="always")
def keep3(state, deriv, at, slot, held, i, arm, plastic, store, law_out, sums):
    """A touching contact's bookkeeping, pairs and walls alike (dem.keep in 3D); returns
    ``sums`` with its terms added. law_out is law3.contact_law3's result; with ``store``
    (step start, or Verlet's mid-step update) the contact's xi and history in ``state``
    become the law's, and the spring energy the truncation removed is booked to D_c.
    Its xi' (and a history rate of 0) goes into ``deriv``, with the force and torque on
    bead i (torque arm ``arm``; a pair's bead j: the caller)."""
    if store:
        for a in range(3):
            state[slot + a] = law_out[6 + a]
        if plastic:
            state[held] = law_out[19]
        if law_out[12] != 0.0:
            state[at.ledger + FRICTION_LOSS] += law_out[12]
    if plastic:  # (a history changes at step start only)
        deriv[held] = 0.0
    for a in range(3):
        deriv[slot + a] = law_out[9 + a]
        deriv[at.velocity + 3 * i + a] -= law_out[a]
        deriv[at.omega + 3 * i + a] -= arm * law_out[3 + a]
    return law.add_sums(sums, law_out[13], law_out[14], law_out[15], law_out[16],
                        law_out[20], law_out[17], law_out[18])


@jit(inline="always")
def reset_open3(state, deriv, slot, held, plastic, truncate, midstep):
    """An open contact (pairs and walls alike; dem.reset_open in 3D): its xi and history
    reset to 0 at step start, a history rate of 0, and (RK4 only: Verlet reads the xi'
    of truncated contacts alone) an xi' of 0."""
    if truncate and (state[slot] != 0.0 or state[slot + 1] != 0.0 or state[slot + 2] != 0.0):
        for a in range(3):
            state[slot + a] = 0.0
    if plastic and truncate and state[held] != 0.0:
        state[held] = 0.0
    if plastic:
        deriv[held] = 0.0
    if not midstep:
        for a in range(3):
            deriv[slot + a] = 0.0


@jit(inline="always")
def _note_change(changed, before, contact, xi_x, xi_y, xi_z):
    """List ``contact`` as one whose xi the truncation changed from (xi_x, xi_y, xi_z)."""
    count = changed[0] + 1
    changed[count] = contact
    changed[0] = count
    before[3 * contact] = xi_x
    before[3 * contact + 1] = xi_y
    before[3 * contact + 2] = xi_z


# these kernels compile in the law's: their caches must follow those files
# (dem's helpers compile in law's)
_jit.stamp_with_sources(globals(), law3, record3, dem, law, plastic, midpoint, _jit,
                        sys.modules[__name__])
