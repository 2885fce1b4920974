"""Velocity Verlet's steps in 3D: the 2D scheme (:mod:`granchan.kernels.verlet`, whose
one loop runs them for a 3D state) with 3-vectors:

1. kick and drift: v_h = v_n + dt/2 a_n, w_h = w_n + dt/2 alpha_n,
   s_n+1 = s_n + dt v_h; the orientation turns by the rotation of angle
   |w_h| dt about w_h (exactly, so it stays a unit quaternion);
2. xi += dt xi'(mid-step), xi' = v_t - n (n'.xi) at the mid-step positions
   with the mid-step velocities (0 for a contact not touching then, or
   without tangential stiffness; skipped for a contact apart at the step's
   end, whose xi the evaluation resets to 0 anyway);
3. one evaluation (:func:`granchan.kernels.dem3.evaluate3`, truncating) at
   the new positions with the predicted velocities v_h + dt/2 a_n; step 2 is
   done inside it, contact by contact (one pass over the contacts, not two:
   its ``midstep`` argument), and it lists the contacts it truncated;
4. v_n+1 = v_h + dt/2 a_n+1, w_n+1 = w_h + dt/2 alpha_n+1;
5. the ledger by the trapezoid rule, with the truncated contacts' D_c' and
   W_K' taken at the slip the step reached, as in 2D.

``carry`` holds a (3N), alpha (3N) and the ledger rates (5) between calls.
"""

import math
import sys

from granchan.kernels import _jit, dem, dem3, law, law3, midpoint, plastic, record3
from granchan.kernels._jit import jit, jit_borrowing


@jit_borrowing
def kick_drift3(state, carry, half_velocity, n, dt, at):
    """Step 1 and the velocity prediction, in place; half_velocity (6N,) gets v_h, w_h."""
    half = 0.5 * dt
    for p in range(n):
        for a in range(3):
            k = 3 * p + a
            half_velocity[k], drift, state[at.velocity + k] = midpoint.kick(
                state[at.velocity + k], carry[k], half, dt)
            state[at.position + k] += drift
            half_velocity[3 * n + k], _, state[at.omega + k] = midpoint.kick(
                state[at.omega + k], carry[3 * n + k], half, dt)  # (turned below)
        w = 3 * n + 3 * p
        _turn(state, at.angle + 4 * p, half_velocity[w], half_velocity[w + 1],
              half_velocity[w + 2], dt)


@jit(forceinline=True)
def _turn(state, q, wx, wy, wz, dt):
    """Orientation state[q:q + 4] turned by the rotation of angle |w| dt about w."""
    speed = math.sqrt(wx * wx + wy * wy + wz * wz)
    if speed == 0.0:
        return
    angle = 0.5 * speed * dt
    c = math.cos(angle)
    s = math.sin(angle) / speed
    rx, ry, rz = s * wx, s * wy, s * wz
    qw, qx, qy, qz = state[q], state[q + 1], state[q + 2], state[q + 3]
    # (c, r) (qw, v) = (c qw - r.v, c v + qw r + r x v)
    state[q] = c * qw - (rx * qx + ry * qy + rz * qz)
    state[q + 1] = c * qx + qw * rx + ry * qz - rz * qy
    state[q + 2] = c * qy + qw * ry + rz * qx - rx * qz
    state[q + 3] = c * qz + qw * rz + rx * qy - ry * qx


@jit_borrowing
def correct3(state, deriv, carry, half_velocity, n, dt, at, mass, inertia):
    """Step 4, in place; keeps a_n+1, alpha_n+1 in carry. ``deriv`` holds the forces and
    torques (a Verlet evaluation's: dem3.evaluate3 with its midstep on)."""
    half = 0.5 * dt
    for p in range(n):
        for a in range(3):
            k = 3 * p + a
            acceleration = deriv[at.velocity + k] / mass[p]
            state[at.velocity + k] = half_velocity[k] + half * acceleration
            carry[k] = acceleration
            alpha = deriv[at.omega + k] / inertia[p]
            state[at.omega + k] = half_velocity[3 * n + k] + half * alpha
            carry[3 * n + k] = alpha


@jit_borrowing
def correct_kick3(state, deriv, carry, half_velocity, n, dt, at, mass, inertia):
    """Step 4 of this step and step 1 of the next in one pass (:func:`correct3` then
    :func:`kick_drift3`, the same operations in the same order: the same numbers), for a
    step whose corrected velocities nothing reads (not sampled, not saved, no rebuild
    next)."""
    half = 0.5 * dt
    for p in range(n):
        for a in range(3):
            k = 3 * p + a
            acceleration = deriv[at.velocity + k] / mass[p]
            carry[k] = acceleration
            half_velocity[k], drift, state[at.velocity + k] = midpoint.kick(
                half_velocity[k] + half * acceleration, acceleration, half, dt)
            state[at.position + k] += drift
            w = 3 * n + k
            alpha = deriv[at.omega + k] / inertia[p]
            carry[w] = alpha
            half_velocity[w], _, state[at.omega + k] = midpoint.kick(
                half_velocity[w] + half * alpha, alpha, half, dt)
        w = 3 * n + 3 * p
        _turn(state, at.angle + 4 * p, half_velocity[w], half_velocity[w + 1],
              half_velocity[w + 2], dt)


@jit_borrowing
def truncation_rates3(state, deriv, half_velocity, dt, changed, before, at, contacts,
                      bodies):
    """(D_c', W_K') summed at untruncated minus truncated slips [W] (verlet.truncation_rates
    in 3D) over the contacts the evaluation listed in ``changed`` (:data:`dem3.Midstep`)
    with a non-zero xi after it: D_c' = K (xi_after - xi_before).xi', W_K' = 1/4 K_coef
    d^-0.5 d_n' (|xi_before|^2 - |xi_after|^2), d_n' at the corrected velocities
    v_h + dt/2 F/m (computed here, as correct3 computes them: the same numbers, before
    the correction has been written)."""
    pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef = contacts
    radius, mass, _, wall_point, wall_normal = bodies
    pos, vel = at.position, at.velocity
    half = 0.5 * dt
    n_pairs = pair_i.shape[0]
    step = law.row_step(pair_coef)
    extra_dc = 0.0
    extra_wk = 0.0
    for k in range(1, changed[0] + 1):
        c = changed[k]
        slot = at.pair_slip + 3 * c  # (the wall block follows the pair block)
        after_sq = 0.0
        before_sq = 0.0
        for a in range(3):
            after_sq += state[slot + a] ** 2
            before_sq += before[3 * c + a] ** 2
        if after_sq == 0.0 or after_sq == before_sq:
            continue
        if c < n_pairs:
            i = pair_i[c]
            j = pair_j[c]
            k_coef = pair_coef[c * step, 1]
            dist_sq = 0.0
            approach = 0.0
            for a in range(3):
                d = state[pos + 3 * j + a] - state[pos + 3 * i + a]
                dist_sq += d * d
                v_i = half_velocity[3 * i + a] + half * (deriv[vel + 3 * i + a] / mass[i])
                v_j = half_velocity[3 * j + a] + half * (deriv[vel + 3 * j + a] / mass[j])
                approach += (v_i - v_j) * d
            dist = math.sqrt(dist_sq)
            overlap = radius[i] + radius[j] - dist
            rate_n = approach / dist
        else:
            q = c - n_pairs
            i = wall_particle[q]
            w = wall_of[q]
            k_coef = wall_coef[q, 1]
            dist = 0.0
            rate_n = 0.0
            for a in range(3):
                dist += (state[pos + 3 * i + a] - wall_point[w, a]) * wall_normal[w, a]
                v_i = half_velocity[3 * i + a] + half * (deriv[vel + 3 * i + a] / mass[i])
                rate_n -= v_i * wall_normal[w, a]
            overlap = radius[i] - dist
        root = math.sqrt(overlap)
        stiffness = k_coef * root
        for a in range(3):
            extra_dc += stiffness * (state[slot + a] - before[3 * c + a]) * deriv[slot + a]
        extra_wk += 0.25 * k_coef / root * rate_n * (before_sq - after_sq)
    return extra_dc, extra_wk


@jit_borrowing
def record_corrected3(state, step, at, bodies, schedule, probe, outputs):
    """Samples and outputs of step ``step`` after its evaluation (KE and KE_rot from the
    corrected velocities, PE and E_s from the evaluation)."""
    energy = probe.energy
    if step % schedule.sensor_every == 0:
        record3.store_energy3(state, at, bodies.mass, bodies.inertia, energy[2], energy[3],
                           energy)
    return record3.record_step3(state, step, at, schedule, probe, outputs)


@jit_borrowing
def keep_rates3(carry, deriv, n, at):
    """carry <- the evaluation's accelerations, angular accelerations and ledger rates."""
    for k in range(3 * n):
        carry[k] = deriv[at.velocity + k]
        carry[3 * n + k] = deriv[at.omega + k]
    for k in range(dem.N_LEDGER):
        carry[6 * n + k] = deriv[at.ledger + k]


# these kernels compile in dem3's and the law's: their caches must follow those files
_jit.stamp_with_sources(globals(), dem3, record3, law3, dem, law, plastic, midpoint, _jit,
                        sys.modules[__name__])
