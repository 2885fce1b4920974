"""Contact forces, energy ledger and the RK4 time loop (MODEL.md; Yang & Sutton 2015).

The integrated state is one flat float64 vector ``y`` (see :func:`layout`):

    [ position (2N) | velocity (2N) | angle (N) | omega (N) |
      pair slip d_t (P) | wall slip d_t (Q) | ledger (4) ]

with the ledger's integrated terms D_n, D_t, D_c, W_K [J] (normal damping,
tangential damping and Coulomb sliding losses, stiffness-change work).
Integrating the ledger with the same RK4 as the motion makes each term the
integral of its own rate, so closure of
``E0 = KE + KE_rot + PE + E_s + D_n + D_t + D_c - W_K`` is a real check.

Contact rows are ``[A, K_coef, cn_coef, ct_coef, mu]`` (granchan.model.contact).

Per contact (Eqs 1-16):
  d_n = R_i + R_j - |s_j - s_i|, n = (s_j - s_i)/|.|, t = (-n_y, n_x)
  d_n' = (v_i - v_j).n,  v_t = (v_i - v_j).t + a_i w_i + a_j w_j
  f_n = max(A d^1.5 + cn_coef d^0.25 d_n', 0)             (Eq 3, 5; never pulls)
  f_el = K d_t, K = K_coef d^0.5, capped at mu |F_n|        (Eq 9-11)
  f_t = f_el + ct_coef d^0.25 v_t                           (Eq 9, 12)
  force on i: -f_n n - f_t t; on j the opposite; torque on i: -a_i f_t (Eq 18)
with arms a = R ("paper") or R - d_n/2 ("exact").

Coulomb sliding (Eq 11): d_t' = v_t while the contact lives; while
|K d_t| > mu |F_n| the elastic force is mu |F_n| sign(d_t). At the start of
every step d_t is truncated to mu |F_n| / K (the spring then holds exactly
the limit) and the spring energy removed is booked to D_c. Within a step,
D_c' = (mu |F_n| sign(d_t) - K d_t) v_t, the part of the slip work the
capped force does not pass on to the spring; the stage derivatives stay
continuous across the cap, so RK4 keeps its order while a contact slides.
A contact that has opened (d_n <= 0) has its d_t reset to 0 at the start of
the next step (its spring energy is 0 there, since K(0) = 0).
"""

import math

import numpy as np

from granchan.kernels._jit import jit

# Status codes returned by integrate().
DONE, REBUILD, NOT_FINITE, OVERLAP, LEDGER = 0, 1, 2, 3, 4

# Columns of an energy sample.
ENERGY_TERMS = ("translational_kinetic", "rotational_kinetic", "normal_elastic",
                "tangential_elastic", "normal_damping_loss", "tangential_damping_loss",
                "friction_loss", "stiffness_work")
N_ENERGY = len(ENERGY_TERMS)


@jit
def layout(n, n_pairs, n_wall):
    """Offsets of position, velocity, angle, omega, pair slip, wall slip, ledger; total length."""
    pos = 0
    vel = 2 * n
    ang = 4 * n
    om = 5 * n
    pslip = 6 * n
    wslip = pslip + n_pairs
    led = wslip + n_wall
    return pos, vel, ang, om, pslip, wslip, led, led + 4


@jit(inline="always")
def _contact(overlap, nx, nz, rvx, rvz, spin, slip, hertz, k_coef, cn_coef, ct_coef, mu,
             coulomb_total, truncate):
    """One contact's law (Eqs 3, 5, 9-12) given its geometry; scalars in, scalars out.

    spin: (a_i w_i + a_j w_j), the rotational part of the slip rate [m/s];
    slip: the stored tangential displacement d_t [m]; hertz ... mu: the
    contact's coefficient row (granchan.model.contact). With ``truncate`` the
    step-start Coulomb truncation is applied to the slip first.
    Returns f_normal, f_tangent [N] (force on i is -f_n n - f_t t), the slip
    after truncation [m], its rate d_t' [m/s], the spring energy the
    truncation removed [J] (booked to D_c by the caller), the ledger rates
    (normal damping, tangential damping, sliding, W_K) [W] and the elastic
    energies PE, E_s [J]. (Scalars only: a Numba helper taking arrays pays
    reference counting on every call.)
    """
    tx = -nz
    tz = nx
    rate_n = rvx * nx + rvz * nz
    root = math.sqrt(overlap)
    quarter = math.sqrt(root)
    f_elastic = hertz * overlap * root
    f_normal = f_elastic + cn_coef * quarter * rate_n
    if f_normal < 0.0:
        f_normal = 0.0  # a contact never pulls
    rate_dn = (f_normal - f_elastic) * rate_n
    elastic = 0.4 * f_elastic * overlap  # 2/5 A d^2.5
    f_tangent = 0.0
    slip_rate = 0.0
    booked = 0.0
    rate_dt = 0.0
    rate_dc = 0.0
    rate_wk = 0.0
    spring = 0.0
    if k_coef > 0.0:
        slip_rate = rvx * tx + rvz * tz + spin
        stiffness = k_coef * root
        cap = mu * (f_normal if coulomb_total else f_elastic)
        if truncate:
            limit = cap / stiffness
            if abs(slip) > limit:
                clipped = math.copysign(limit, slip)
                booked = 0.5 * stiffness * (slip * slip - clipped * clipped)
                slip = clipped
        f_spring = stiffness * slip
        if abs(f_spring) > cap:
            # sliding: the force holds the limit; the spring's excess over
            # it is booked to D_c as it grows and truncated at step start
            f_applied = math.copysign(cap, slip)
            rate_dc = (f_applied - f_spring) * slip_rate
        else:
            f_applied = f_spring
        damper = ct_coef * quarter
        f_tangent = f_applied + damper * slip_rate
        rate_dt = damper * slip_rate * slip_rate
        # W_K' = 1/2 (dK/dt) d_t^2, dK/dt = K_coef d^-0.5 d_n' / 2
        rate_wk = 0.25 * k_coef / root * rate_n * slip * slip
        spring = 0.5 * stiffness * slip * slip
    return (f_normal, f_tangent, slip, slip_rate, booked, rate_dn, rate_dt, rate_dc, rate_wk,
            elastic, spring)


@jit(inline="always")
def _pair_geometry(dist_sq, dx, dz, reach, radius_i, radius_j, exact_arm):
    """Overlap [m], unit normal (nx, nz) from i to j and torque arms [m] of a touching pair.

    (dx, dz) = s_j - s_i [m], dist_sq its squared length (< reach^2),
    reach = R_i + R_j; arms R ("paper") or R - d_n/2 (``exact_arm``).
    """
    dist = math.sqrt(dist_sq)
    overlap = reach - dist
    inverse = 1.0 / dist
    if exact_arm:
        return overlap, dx * inverse, dz * inverse, radius_i - 0.5 * overlap, \
            radius_j - 0.5 * overlap
    return overlap, dx * inverse, dz * inverse, radius_i, radius_j


@jit
def evaluate(y, dy, n, pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef,
             wall_point, wall_normal, radius, mass, inertia, coulomb_total, exact_arm,
             truncate, sample, sensor_slot, x0, front, back, energy, worst):
    """Derivative dy of the state y (one RK4 stage); optionally truncate and sample.

    truncate: first apply the step-start Coulomb truncation / opened-contact
      reset to y in place (booking removed spring energy to D_c).
    sample: also fill front/back (S,) [N] (x-force on each sensor bead from
      beads initially ahead / behind it) and energy (N_ENERGY,) [J], and
      worst[0] = largest overlap / radius.
    """
    n_pairs = pair_i.shape[0]
    n_wall = wall_of.shape[0]
    o_pos, o_vel, o_ang, o_om, o_ps, o_ws, o_led, total = layout(n, n_pairs, n_wall)
    for k in range(2 * n):
        dy[o_pos + k] = y[o_vel + k]
        dy[o_vel + k] = 0.0
    for p in range(n):
        dy[o_ang + p] = y[o_om + p]
        dy[o_om + p] = 0.0
    rate_dn = 0.0
    rate_dt = 0.0
    rate_dc = 0.0
    rate_wk = 0.0
    elastic = 0.0
    spring = 0.0
    deepest = 0.0
    if sample:
        for s in range(front.shape[0]):
            front[s] = 0.0
            back[s] = 0.0

    for c in range(n_pairs):
        i = pair_i[c]
        j = pair_j[c]
        slot = o_ps + c
        dx = y[o_pos + 2 * j] - y[o_pos + 2 * i]
        dz = y[o_pos + 2 * j + 1] - y[o_pos + 2 * i + 1]
        reach = radius[i] + radius[j]
        dist_sq = dx * dx + dz * dz
        if dist_sq >= reach * reach:
            if truncate and y[slot] != 0.0:
                y[slot] = 0.0
            dy[slot] = 0.0
            continue
        overlap, nx, nz, arm_i, arm_j = _pair_geometry(dist_sq, dx, dz, reach, radius[i],
                                                       radius[j], exact_arm)
        spin = arm_i * y[o_om + i] + arm_j * y[o_om + j]
        f_n, f_t, slip, slip_rate, booked, r_dn, r_dt, r_dc, r_wk, pe, es = _contact(
            overlap, nx, nz,
            y[o_vel + 2 * i] - y[o_vel + 2 * j], y[o_vel + 2 * i + 1] - y[o_vel + 2 * j + 1],
            spin, y[slot], pair_coef[c, 0], pair_coef[c, 1], pair_coef[c, 2], pair_coef[c, 3],
            pair_coef[c, 4], coulomb_total, truncate)
        if truncate:
            y[slot] = slip
            if booked != 0.0:
                y[o_led + 2] += booked
        dy[slot] = slip_rate
        rate_dn += r_dn
        rate_dt += r_dt
        rate_dc += r_dc
        rate_wk += r_wk
        elastic += pe
        spring += es
        fx = f_n * nx - f_t * nz
        fz = f_n * nz + f_t * nx
        dy[o_vel + 2 * i] -= fx
        dy[o_vel + 2 * i + 1] -= fz
        dy[o_vel + 2 * j] += fx
        dy[o_vel + 2 * j + 1] += fz
        dy[o_om + i] -= arm_i * f_t
        dy[o_om + j] -= arm_j * f_t
        if sample:
            ratio = overlap / min(radius[i], radius[j])
            if ratio > deepest:
                deepest = ratio
            s = sensor_slot[i]
            if s >= 0:
                if x0[j] > x0[i]:
                    front[s] -= fx
                elif x0[j] < x0[i]:
                    back[s] -= fx
            s = sensor_slot[j]
            if s >= 0:
                if x0[i] > x0[j]:
                    front[s] += fx
                elif x0[i] < x0[j]:
                    back[s] += fx

    for q in range(n_wall):
        i = wall_particle[q]
        w = wall_of[q]
        slot = o_ws + q
        dist = (y[o_pos + 2 * i] - wall_point[w, 0]) * wall_normal[w, 0] \
            + (y[o_pos + 2 * i + 1] - wall_point[w, 1]) * wall_normal[w, 1]
        overlap = radius[i] - dist
        if overlap <= 0.0:
            if truncate and y[slot] != 0.0:
                y[slot] = 0.0
            dy[slot] = 0.0
            continue
        nx = -wall_normal[w, 0]  # from the centre towards the wall
        nz = -wall_normal[w, 1]
        arm_i = radius[i] - 0.5 * overlap if exact_arm else radius[i]
        f_n, f_t, slip, slip_rate, booked, r_dn, r_dt, r_dc, r_wk, pe, es = _contact(
            overlap, nx, nz, y[o_vel + 2 * i], y[o_vel + 2 * i + 1], arm_i * y[o_om + i],
            y[slot], wall_coef[q, 0], wall_coef[q, 1], wall_coef[q, 2], wall_coef[q, 3],
            wall_coef[q, 4], coulomb_total, truncate)
        if truncate:
            y[slot] = slip
            if booked != 0.0:
                y[o_led + 2] += booked
        dy[slot] = slip_rate
        rate_dn += r_dn
        rate_dt += r_dt
        rate_dc += r_dc
        rate_wk += r_wk
        elastic += pe
        spring += es
        dy[o_vel + 2 * i] -= f_n * nx - f_t * nz
        dy[o_vel + 2 * i + 1] -= f_n * nz + f_t * nx
        dy[o_om + i] -= arm_i * f_t
        if sample:
            ratio = overlap / radius[i]
            if ratio > deepest:
                deepest = ratio

    for p in range(n):
        dy[o_vel + 2 * p] /= mass[p]
        dy[o_vel + 2 * p + 1] /= mass[p]
        dy[o_om + p] /= inertia[p]
    dy[o_led] = rate_dn
    dy[o_led + 1] = rate_dt
    dy[o_led + 2] = rate_dc
    dy[o_led + 3] = rate_wk
    if sample:
        store_energy(y, n, o_vel, o_om, o_led, mass, inertia, elastic, spring, energy)
        worst[0] = deepest


@jit
def store_energy(y, n, o_vel, o_om, o_led, mass, inertia, elastic, spring, energy):
    """Fill one energy sample (N_ENERGY,) [J]: KE and KE_rot of y, the given PE and
    E_s, and the integrated ledger terms carried in y."""
    kinetic = 0.0
    rotation = 0.0
    for p in range(n):
        vx = y[o_vel + 2 * p]
        vz = y[o_vel + 2 * p + 1]
        kinetic += 0.5 * mass[p] * (vx * vx + vz * vz)
        rotation += 0.5 * inertia[p] * y[o_om + p] * y[o_om + p]
    energy[0] = kinetic
    energy[1] = rotation
    energy[2] = elastic
    energy[3] = spring
    for k in range(4):
        energy[4 + k] = y[o_led + k]


@jit
def record_step(y, step, n, o_pos, o_vel, o_ang, o_om, sensor_every, output_every, front, back,
                energy, worst, sensor_force, energy_out, state_pos, state_vel, state_ang,
                state_om, initial_energy, overlap_limit, ledger_tolerance):
    """Store step ``step``'s sample (if a sample step) and state (if an output step).

    front, back, energy and worst hold the step's evaluation (see evaluate).
    A sample step also checks stability; if the run has gone unstable the
    step's state is not stored and the reason (NOT_FINITE, OVERLAP, LEDGER)
    is returned, else DONE. initial_energy[0] is set at step 0.
    """
    if step % sensor_every == 0:
        row = step // sensor_every
        for s in range(front.shape[0]):
            sensor_force[row, s] = 0.5 * (abs(front[s]) + abs(back[s]))
        for k in range(N_ENERGY):
            energy_out[row, k] = energy[k]
        total_energy = ledger_total(energy)
        if step == 0:
            initial_energy[0] = total_energy
        if not math.isfinite(total_energy):
            return NOT_FINITE
        if worst[0] > overlap_limit:
            return OVERLAP
        if initial_energy[0] > 0.0 and \
                abs(total_energy - initial_energy[0]) > ledger_tolerance * initial_energy[0]:
            return LEDGER
    if step % output_every == 0:
        row = step // output_every
        for p in range(n):
            state_pos[row, p, 0] = y[o_pos + 2 * p]
            state_pos[row, p, 1] = y[o_pos + 2 * p + 1]
            state_vel[row, p, 0] = y[o_vel + 2 * p]
            state_vel[row, p, 1] = y[o_vel + 2 * p + 1]
            state_ang[row, p] = y[o_ang + p]
            state_om[row, p] = y[o_om + p]
    return DONE


@jit
def ledger_total(energy):
    """KE + KE_rot + PE + E_s + D_n + D_t + D_c - W_K [J] for one energy sample."""
    return energy[0] + energy[1] + energy[2] + energy[3] + energy[4] + energy[5] \
        + energy[6] - energy[7]


@jit(inline="always")
def max_displacement_sq(position, reference):
    """max_i |s_i - s_i(ref)|^2 [m^2]: how far the particles moved since the lists were built."""
    worst = 0.0
    for p in range(position.shape[0]):
        dx = position[p, 0] - reference[p, 0]
        dz = position[p, 1] - reference[p, 1]
        d2 = dx * dx + dz * dz
        if d2 > worst:
            worst = d2
    return worst


@jit
def integrate(y, n, pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef,
              wall_point, wall_normal, radius, mass, inertia, coulomb_total, exact_arm,
              dt, step, step_end, total_steps, sensor_every, output_every,
              reference, half_skin_sq, sensor_slot, x0,
              sensor_force, energy_out, state_pos, state_vel, state_ang, state_om,
              initial_energy, overlap_limit, ledger_tolerance):
    """Advance y by classical RK4 from ``step`` towards ``step_end`` (fixed dt [s]).

    Order within a step: (1) if any particle moved more than half the skin
    since the contact lists were built, return REBUILD; (2) stage-1
    evaluation at y_n, which first truncates Coulomb springs and resets
    opened contacts, then, on sample steps, records sensor forces and the
    energy ledger (and checks stability) and, on output steps, the state;
    (3) stages 2-4 and the RK4 update. After the last step of the run
    (step == total_steps) the final state is sampled the same way.

    sensor_force (Ts, S) [N], energy_out (Ts, 8) [J], state_* (T, N[, 2]):
    preallocated outputs indexed by step // sensor_every and
    step // output_every. initial_energy: (1,), set at step 0.
    Returns (status, step reached, largest overlap / R over the samples).
    """
    n_pairs = pair_i.shape[0]
    n_wall = wall_of.shape[0]
    o_pos, o_vel, o_ang, o_om, o_ps, o_ws, o_led, total = layout(n, n_pairs, n_wall)
    n_sensors = sensor_force.shape[1]
    y0 = np.empty(total)
    ys = np.empty(total)
    acc = np.empty(total)
    k_stage = np.empty(total)
    front = np.zeros(n_sensors)
    back = np.zeros(n_sensors)
    energy = np.zeros(N_ENERGY)
    worst = np.zeros(1)
    deepest = 0.0
    position = y[o_pos:o_vel].reshape(n, 2)
    half = 0.5 * dt
    sixth = dt / 6.0
    while True:
        at_end = step >= step_end
        if at_end and step < total_steps:
            return DONE, step, deepest
        if not at_end and max_displacement_sq(position, reference) > half_skin_sq:
            return REBUILD, step, deepest
        sample = step % sensor_every == 0
        evaluate(y, k_stage, n, pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef,
                 wall_point, wall_normal, radius, mass, inertia, coulomb_total, exact_arm,
                 True, sample, sensor_slot, x0, front, back, energy, worst)
        if sample:
            deepest = max(deepest, worst[0])
        status = record_step(y, step, n, o_pos, o_vel, o_ang, o_om, sensor_every, output_every,
                             front, back, energy, worst, sensor_force, energy_out, state_pos,
                             state_vel, state_ang, state_om, initial_energy, overlap_limit,
                             ledger_tolerance)
        if status != DONE:
            return status, step, deepest
        if at_end:
            return DONE, step, deepest

        for k in range(total):
            y0[k] = y[k]
            acc[k] = k_stage[k]
            ys[k] = y0[k] + half * k_stage[k]
        evaluate(ys, k_stage, n, pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef,
                 wall_point, wall_normal, radius, mass, inertia, coulomb_total, exact_arm,
                 False, False, sensor_slot, x0, front, back, energy, worst)
        for k in range(total):
            acc[k] += 2.0 * k_stage[k]
            ys[k] = y0[k] + half * k_stage[k]
        evaluate(ys, k_stage, n, pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef,
                 wall_point, wall_normal, radius, mass, inertia, coulomb_total, exact_arm,
                 False, False, sensor_slot, x0, front, back, energy, worst)
        for k in range(total):
            acc[k] += 2.0 * k_stage[k]
            ys[k] = y0[k] + dt * k_stage[k]
        evaluate(ys, k_stage, n, pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef,
                 wall_point, wall_normal, radius, mass, inertia, coulomb_total, exact_arm,
                 False, False, sensor_slot, x0, front, back, energy, worst)
        for k in range(total):
            y[k] = y0[k] + sixth * (acc[k] + k_stage[k])
        step += 1
