"""3D: the state layout, the force evaluation, the bookkeeping and the RK4 loop.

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

import numpy as np

from granchan.kernels import _jit, dem, law, law3, plastic
from granchan.kernels._jit import jit
from granchan.kernels.dem import DONE, REBUILD, HERTZ_COLUMNS, FRICTION_LOSS, N_LEDGER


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


@jit
def evaluate3(state, deriv, contacts, bodies, options, truncate, sample, sensing, probe):
    """Derivative ``deriv`` of the 3D ``state``; optionally truncate and sample (as
    :func:`granchan.kernels.dem.evaluate`; ``truncate`` also normalises the orientations
    and projects each xi onto its tangent plane)."""
    # (One function past 80 lines on purpose, as dem.evaluate: helpers taking
    # arrays count references on every call.)
    pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef = contacts
    radius, mass, inertia, wall_point, wall_normal = bodies
    coulomb_total, exact_arm = options
    sensor_slot, x0, _ = sensing
    front, back, energy, worst = probe
    n = radius.shape[0]
    plastic = pair_coef.shape[1] > HERTZ_COLUMNS
    at = layout3(n, pair_i.shape[0], wall_of.shape[0], plastic)
    pos, vel, quat, om, led = at.position, at.velocity, at.angle, at.omega, at.ledger
    for k in range(3 * n):
        deriv[pos + k] = state[vel + k]
        deriv[vel + k] = 0.0
    for p in range(n):
        q = quat + 4 * p
        if truncate:
            size = math.sqrt(state[q] ** 2 + state[q + 1] ** 2 + state[q + 2] ** 2
                             + state[q + 3] ** 2)
            for a in range(4):
                state[q + a] /= size
        wx = state[om + 3 * p]
        wy = state[om + 3 * p + 1]
        wz = state[om + 3 * p + 2]
        qw, qx, qy, qz = state[q], state[q + 1], state[q + 2], state[q + 3]
        # q' = 1/2 (0, w) q = 1/2 (-w.v, qw w + w x v)
        deriv[q] = -0.5 * (wx * qx + wy * qy + wz * qz)
        deriv[q + 1] = 0.5 * (qw * wx + wy * qz - wz * qy)
        deriv[q + 2] = 0.5 * (qw * wy + wz * qx - wx * qz)
        deriv[q + 3] = 0.5 * (qw * wz + wx * qy - wy * qx)
        for a in range(3):
            deriv[om + 3 * p + a] = 0.0
    rate_dn = 0.0
    rate_dt = 0.0
    rate_dc = 0.0
    rate_wk = 0.0
    rate_pl = 0.0
    elastic = 0.0
    spring = 0.0
    deepest = 0.0
    if sample:
        for s in range(front.shape[0]):
            front[s] = 0.0
            back[s] = 0.0

    for c in range(pair_i.shape[0]):
        i = pair_i[c]
        j = pair_j[c]
        slot = at.pair_slip + 3 * c
        held = at.pair_history + c
        if plastic:
            deriv[held] = 0.0
        dx = state[pos + 3 * j] - state[pos + 3 * i]
        dy = state[pos + 3 * j + 1] - state[pos + 3 * i + 1]
        dz = state[pos + 3 * j + 2] - state[pos + 3 * i + 2]
        reach = radius[i] + radius[j]
        dist_sq = dx * dx + dy * dy + dz * dz
        if dist_sq >= reach * reach:
            if truncate:
                for a in range(3):
                    state[slot + a] = 0.0
                if plastic:
                    state[held] = 0.0
            for a in range(3):
                deriv[slot + a] = 0.0
            continue
        dist = math.sqrt(dist_sq)
        overlap = reach - dist
        inverse = 1.0 / dist
        arm_i = radius[i] - 0.5 * overlap if exact_arm else radius[i]
        arm_j = radius[j] - 0.5 * overlap if exact_arm else radius[j]
        fx, fy, fz, tx, ty, tz, sx, sy, sz, r_x, r_y, r_z, booked, r_dn, r_dt, r_dc, r_wk, \
            pe, es, history, r_pl = law3.contact_law3(
                overlap, inverse, dx * inverse, dy * inverse, dz * inverse,
                state[vel + 3 * i] - state[vel + 3 * j],
                state[vel + 3 * i + 1] - state[vel + 3 * j + 1],
                state[vel + 3 * i + 2] - state[vel + 3 * j + 2],
                arm_i * state[om + 3 * i] + arm_j * state[om + 3 * j],
                arm_i * state[om + 3 * i + 1] + arm_j * state[om + 3 * j + 1],
                arm_i * state[om + 3 * i + 2] + arm_j * state[om + 3 * j + 2],
                state[slot], state[slot + 1], state[slot + 2],
                state[held] if plastic else 0.0,
                pair_coef[c, 0], pair_coef[c, 1], pair_coef[c, 2], pair_coef[c, 3],
                pair_coef[c, 4], pair_coef[c, 5] if plastic else math.inf,
                pair_coef[c, 6] if plastic else 0.0, pair_coef[c, 7] if plastic else 0.0,
                pair_coef[c, 8] if plastic else 0.0, coulomb_total, truncate)
        if truncate:
            state[slot] = sx
            state[slot + 1] = sy
            state[slot + 2] = sz
            if plastic:
                state[held] = history
            if booked != 0.0:
                state[led + FRICTION_LOSS] += booked
        deriv[slot] = r_x
        deriv[slot + 1] = r_y
        deriv[slot + 2] = r_z
        rate_dn += r_dn
        rate_dt += r_dt
        rate_dc += r_dc
        rate_wk += r_wk
        rate_pl += r_pl
        elastic += pe
        spring += es
        deriv[vel + 3 * i] -= fx
        deriv[vel + 3 * i + 1] -= fy
        deriv[vel + 3 * i + 2] -= fz
        deriv[vel + 3 * j] += fx
        deriv[vel + 3 * j + 1] += fy
        deriv[vel + 3 * j + 2] += fz
        deriv[om + 3 * i] -= arm_i * tx
        deriv[om + 3 * i + 1] -= arm_i * ty
        deriv[om + 3 * i + 2] -= arm_i * tz
        deriv[om + 3 * j] -= arm_j * tx
        deriv[om + 3 * j + 1] -= arm_j * ty
        deriv[om + 3 * j + 2] -= arm_j * tz
        if sample:
            ratio = overlap / min(radius[i], radius[j])
            if ratio > deepest:
                deepest = ratio
            dem._sensor_pair(i, j, fx, sensor_slot, x0, front, back)

    for q in range(wall_of.shape[0]):
        i = wall_particle[q]
        w = wall_of[q]
        slot = at.wall_slip + 3 * q
        held = at.wall_history + q
        if plastic:
            deriv[held] = 0.0
        x = state[pos + 3 * i]
        y = state[pos + 3 * i + 1]
        z = state[pos + 3 * i + 2]
        dist = (x - wall_point[w, 0]) * wall_normal[w, 0] + (y - wall_point[w, 1]) \
            * wall_normal[w, 1] + (z - wall_point[w, 2]) * wall_normal[w, 2]
        overlap = radius[i] - dist
        if overlap <= 0.0:
            if truncate:
                for a in range(3):
                    state[slot + a] = 0.0
                if plastic:
                    state[held] = 0.0
            for a in range(3):
                deriv[slot + a] = 0.0
            continue
        arm = radius[i] - 0.5 * overlap if exact_arm else radius[i]
        # n from the centre towards the wall: minus the inward normal; j is the wall
        fx, fy, fz, tx, ty, tz, sx, sy, sz, r_x, r_y, r_z, booked, r_dn, r_dt, r_dc, r_wk, \
            pe, es, history, r_pl = law3.contact_law3(
                overlap, 0.0, -wall_normal[w, 0], -wall_normal[w, 1], -wall_normal[w, 2],
                state[vel + 3 * i], state[vel + 3 * i + 1], state[vel + 3 * i + 2],
                arm * state[om + 3 * i], arm * state[om + 3 * i + 1],
                arm * state[om + 3 * i + 2], state[slot], state[slot + 1], state[slot + 2],
                state[held] if plastic else 0.0,
                wall_coef[q, 0], wall_coef[q, 1], wall_coef[q, 2], wall_coef[q, 3],
                wall_coef[q, 4], wall_coef[q, 5] if plastic else math.inf,
                wall_coef[q, 6] if plastic else 0.0, wall_coef[q, 7] if plastic else 0.0,
                wall_coef[q, 8] if plastic else 0.0, coulomb_total, truncate)
        if truncate:
            state[slot] = sx
            state[slot + 1] = sy
            state[slot + 2] = sz
            if plastic:
                state[held] = history
            if booked != 0.0:
                state[led + FRICTION_LOSS] += booked
        deriv[slot] = r_x
        deriv[slot + 1] = r_y
        deriv[slot + 2] = r_z
        rate_dn += r_dn
        rate_dt += r_dt
        rate_dc += r_dc
        rate_wk += r_wk
        rate_pl += r_pl
        elastic += pe
        spring += es
        deriv[vel + 3 * i] -= fx
        deriv[vel + 3 * i + 1] -= fy
        deriv[vel + 3 * i + 2] -= fz
        deriv[om + 3 * i] -= arm * tx
        deriv[om + 3 * i + 1] -= arm * ty
        deriv[om + 3 * i + 2] -= arm * tz
        if sample:
            ratio = overlap / radius[i]
            if ratio > deepest:
                deepest = ratio

    for p in range(n):
        for a in range(3):
            deriv[vel + 3 * p + a] /= mass[p]
            deriv[om + 3 * p + a] /= inertia[p]
    deriv[led] = rate_dn
    deriv[led + 1] = rate_dt
    deriv[led + 2] = rate_dc
    deriv[led + 3] = rate_wk
    deriv[led + 4] = rate_pl
    if sample:
        store_energy3(state, at, mass, inertia, elastic, spring, energy)
        worst[0] = deepest


@jit
def store_energy3(state, at, mass, inertia, elastic, spring, energy):
    """One energy sample (N_ENERGY,) [J] of the 3D ``state``: KE = 1/2 m |v|^2,
    KE_rot = 1/2 I |w|^2, the given PE and E_s, and the integrated ledger terms."""
    kinetic = 0.0
    rotation = 0.0
    for p in range(mass.shape[0]):
        speed_sq = 0.0
        spin_sq = 0.0
        for a in range(3):
            speed_sq += state[at.velocity + 3 * p + a] ** 2
            spin_sq += state[at.omega + 3 * p + a] ** 2
        kinetic += 0.5 * mass[p] * speed_sq
        rotation += 0.5 * inertia[p] * spin_sq
    energy[0] = kinetic
    energy[1] = rotation
    energy[2] = elastic
    energy[3] = spring
    for k in range(N_LEDGER):
        energy[4 + k] = state[at.ledger + k]


@jit
def record_step3(state, step, at, schedule, probe, outputs):
    """Store step ``step``'s sample and state, as :func:`dem.record_step` does in 2D; the
    orientations are stored normalised."""
    status = dem.record_step(state, step, at, schedule, probe, _no_states(outputs))
    if status != DONE or step % schedule.output_every != 0:
        return status
    position, velocity, orientation, omega = (outputs.position, outputs.velocity,
                                              outputs.angle, outputs.omega)
    row = step // schedule.output_every - schedule.state_row0
    for p in range(position.shape[1]):
        for a in range(3):
            position[row, p, a] = state[at.position + 3 * p + a]
            velocity[row, p, a] = state[at.velocity + 3 * p + a]
            omega[row, p, a] = state[at.omega + 3 * p + a]
        q = at.angle + 4 * p
        size = math.sqrt(state[q] ** 2 + state[q + 1] ** 2 + state[q + 2] ** 2
                         + state[q + 3] ** 2)
        for a in range(4):
            orientation[row, p, a] = state[q + a] / size
    return DONE


@jit
def _no_states(outputs):
    """``outputs`` with empty state arrays, so that dem.record_step stores the sample only."""
    empty = np.zeros((0, 0, 2))
    return dem.Outputs(outputs.sensor_force, outputs.energy, empty, empty,
                       np.zeros((0, 0)), np.zeros((0, 0)), outputs.initial_energy)


@jit(inline="always")
def max_displacement_sq3(position, reference):
    """max_i |s_i - s_i(ref)|^2 [m^2] over (N, 3) positions."""
    worst = 0.0
    for p in range(position.shape[0]):
        dx = position[p, 0] - reference[p, 0]
        dy = position[p, 1] - reference[p, 1]
        dz = position[p, 2] - reference[p, 2]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 > worst:
            worst = d2
    return worst


@jit
def integrate3(state, step, contacts, bodies, options, sensing, schedule, reference, outputs):
    """Advance the 3D ``state`` by classical RK4 (as :func:`granchan.kernels.rk4.integrate`)."""
    n, at, probe, position = loop_start3(state, contacts, bodies, outputs)
    stage = np.empty(at.total)
    acc = np.empty(at.total)
    k_stage = np.empty(at.total)
    deepest = 0.0
    dt = schedule.dt
    half = 0.5 * dt
    sixth = dt / 6.0
    total = at.total
    while True:
        at_end = step >= schedule.step_end
        if at_end and step < schedule.total_steps:
            return DONE, step, deepest
        if not at_end and max_displacement_sq3(position, reference) > schedule.half_skin_sq:
            return REBUILD, step, deepest
        sample = step % schedule.sensor_every == 0
        evaluate3(state, k_stage, contacts, bodies, options, True, sample, sensing, probe)
        if sample:
            deepest = max(deepest, probe.worst[0])
        status = record_step3(state, step, at, schedule, probe, outputs)
        if status != DONE:
            return status, step, deepest
        if at_end:
            return DONE, step, deepest

        for k in range(total):
            acc[k] = k_stage[k]
            stage[k] = state[k] + half * k_stage[k]
        for coefficient in (half, dt):  # stages 2 and 3
            evaluate3(stage, k_stage, contacts, bodies, options, False, False, sensing, probe)
            for k in range(total):
                acc[k] += 2.0 * k_stage[k]
                stage[k] = state[k] + coefficient * k_stage[k]
        evaluate3(stage, k_stage, contacts, bodies, options, False, False, sensing, probe)
        for k in range(total):
            state[k] = state[k] + sixth * (acc[k] + k_stage[k])
        step += 1


# these kernels compile in the law's: their caches must follow those files
# (dem's helpers compile in law's)
_jit.stamp_with_sources(globals(), law3, dem, law, plastic, _jit, sys.modules[__name__])
