"""State layout, the serial force evaluation and the per-step bookkeeping (MODEL.md).

The integrated state is one flat float64 vector ``state`` (see :func:`layout`):

    [ position (2N) | velocity (2N) | angle (N) | omega (N) |
      pair slip d_t (P) | wall slip d_t (Q) | pair history (P) | wall history (Q) |
      ledger (5) ]

with positions and velocities as (x, y) per particle (z is the spin axis),
each contact's Thornton history (its largest overlap so far [m], set at step
start with the slip truncation, docs/plasticity.md; empty in a Hertz run,
whose rows have HERTZ_COLUMNS columns) and the ledger's
integrated terms D_n, D_t, D_c, W_K, W_p [J] (normal damping, tangential
damping and Coulomb sliding losses, stiffness-change work, plastic work).
Integrating the ledger with the same integrator as the motion makes each
term the integral of its own rate, so closure of
``E0 = KE + KE_rot + PE + E_s + D_n + D_t + D_c - W_K + W_p`` is a real check.

The contact law itself is :mod:`granchan.kernels.law`; the time loops are
:mod:`granchan.kernels.rk4` and :mod:`granchan.kernels.verlet`. Kernels take
their inputs as the few named tuples below (numba-compatible, ``cache=True``
safe), built by ``granchan.simulation``:

- :data:`ContactList` the candidate contacts and their coefficient rows;
- :data:`Bodies` per-particle constants and the walls;
- :data:`LawOptions` the two model switches the law reads;
- :data:`Sensing` which beads are sensors and their initial x;
- :data:`Probe` one evaluation's samples (sensor forces, energies, worst overlap);
- :data:`Schedule` the time step, step range, sampling and stability limits;
- :data:`Outputs` the preallocated sample and state arrays.

A contact that has opened (d_n <= 0) has its d_t and its history reset to 0
at the start of the next step (its spring energy is 0 there, since K(0) = 0).
"""

import math
import sys
from collections import namedtuple

import numpy as np

from granchan.kernels import _jit, law, plastic
from granchan.kernels import midpoint as midpoint_rates
from granchan.kernels._jit import jit, jit_borrowing

# Status codes returned by the time loops.
DONE, REBUILD, NOT_FINITE, OVERLAP, LEDGER = 0, 1, 2, 3, 4

# Columns of an energy sample.
ENERGY_TERMS = ("translational_kinetic", "rotational_kinetic", "normal_elastic",
                "tangential_elastic", "normal_damping_loss", "tangential_damping_loss",
                "friction_loss", "stiffness_work", "plastic_loss")
N_ENERGY = len(ENERGY_TERMS)
FRICTION_LOSS = 2  # index of D_c within the ledger block
N_LEDGER = 5  # D_n, D_t, D_c, W_K, W_p: the integrated ledger terms

# A Hertz run's coefficient rows: [A, K_coef, cn_coef, ct_coef, mu] (model.contact's first
# columns); a plastic run's have Thornton's four more (d_y, F_y, k_p, c_r) and histories.
HERTZ_COLUMNS = 5

# Where each block starts in the state vector, and its total length.
Layout = namedtuple("Layout", ["position", "velocity", "angle", "omega", "pair_slip",
                               "wall_slip", "pair_history", "wall_history", "ledger", "total"])
# pair_i, pair_j (P,) int32; pair_coef (P, 9) or (P, HERTZ_COLUMNS), pair c's row c, or
# one row for every pair (identical particles: simulation._Contacts; law.row_step);
# wall_of, wall_particle (Q,) int32; wall_coef (Q, 9) or (Q, HERTZ_COLUMNS) (rows of
# granchan.model.contact; 9 columns: a plastic run, see layout)
ContactList = namedtuple("ContactList", ["pair_i", "pair_j", "pair_coef", "wall_of",
                                         "wall_particle", "wall_coef"])
# radius, mass, inertia (N,); wall_point, wall_normal (W, 2), the normal pointing inwards
Bodies = namedtuple("Bodies", ["radius", "mass", "inertia", "wall_point", "wall_normal"])
# contact.coulomb_normal_force == "total", contact.torque_arm == "exact"
LawOptions = namedtuple("LawOptions", ["coulomb_total", "exact_arm"])
# sensor_slot (N,) int64 (-1 or the sensor's column); x0 (N,) initial x [m];
# sensors (S,) the sensor particles
Sensing = namedtuple("Sensing", ["sensor_slot", "x0", "sensors"])
# front, back (S,) [N]; energy (N_ENERGY,) [J]; worst (1,) largest overlap / R
Probe = namedtuple("Probe", ["front", "back", "energy", "worst"])
# dt [s]; the loop runs towards step_end of total_steps; samples every
# sensor_every steps, states every output_every; stability limits; the
# sample and state rows that outputs' first rows hold (0 when outputs hold the
# whole run; the streaming writer passes chunk-sized outputs)
Schedule = namedtuple("Schedule", ["dt", "step_end", "total_steps", "sensor_every",
                                   "output_every", "half_skin_sq", "overlap_limit",
                                   "ledger_tolerance", "sample_row0", "state_row0"])
# sensor_force (Ts, S) [N], energy (Ts, N_ENERGY) [J], position, velocity
# (T, N, 2), angle, omega (T, N) (row r holds sample/state schedule.*_row0 + r);
# initial_energy (1,) [J], set at step 0
Outputs = namedtuple("Outputs", ["sensor_force", "energy", "position", "velocity", "angle",
                                 "omega", "initial_energy"])


@jit
def layout(n, n_pairs, n_wall, plastic):
    """Offsets of the state's blocks (a :data:`Layout`) for N particles, P pairs, Q walls;
    the history blocks are empty unless ``plastic`` (the rows have Thornton's columns:
    ``pair_coef.shape[1] > HERTZ_COLUMNS``)."""
    pair_slip = 6 * n
    wall_slip = pair_slip + n_pairs
    pair_history = wall_slip + n_wall
    wall_history = pair_history + (n_pairs if plastic else 0)
    ledger = wall_history + (n_wall if plastic else 0)
    return Layout(0, 2 * n, 4 * n, 5 * n, pair_slip, wall_slip, pair_history, wall_history,
                  ledger, ledger + N_LEDGER)


@jit
def loop_start(state, contacts, bodies, outputs):
    """What a time loop sets up on entry: N, the state's :data:`Layout`, an evaluation's
    :data:`Probe` and the (N, 2) view of the positions in ``state``."""
    n = bodies.radius.shape[0]
    at = layout(n, contacts.pair_i.shape[0], contacts.wall_of.shape[0],
                contacts.pair_coef.shape[1] > HERTZ_COLUMNS)
    n_sensors = outputs.sensor_force.shape[1]
    probe = Probe(np.zeros(n_sensors), np.zeros(n_sensors), np.zeros(N_ENERGY), np.zeros(1))
    return n, at, probe, state[at.position:at.velocity].reshape(n, 2)


@jit_borrowing
def evaluate(state, deriv, contacts, bodies, options, truncate, sample, sensing, probe,
             mid_dt, half_velocity, slip_before):
    """Derivative ``deriv`` of ``state`` (one RK4 stage); optionally truncate and sample.

    truncate: first apply the step-start Coulomb truncation / opened-contact
      reset and the history update to ``state`` in place (booking removed
      spring energy to D_c).
    sample: also fill probe.front/back (S,) [N] (x-force on each sensor bead
      from beads initially ahead / behind it) and probe.energy (N_ENERGY,) [J],
      and probe.worst[0] = largest overlap / radius.
    mid_dt > 0 (velocity Verlet's step dt): first add each contact's mid-step slip
      update, dt v_t(t_n+1/2) from half_velocity (3N,) (:mod:`kernels.midpoint`), and
      keep the slip it reaches in slip_before (P + Q,), before its law; RK4 passes 0
      and empty arrays.
    """
    # (Compiled without reference counting, _jit.jit_borrowing: its IR-inlined helpers
    # taking arrays, keep and reset_open, would otherwise cost a small run 40-75%.)
    pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef = contacts
    radius, mass, inertia, wall_point, wall_normal = bodies
    coulomb_total, exact_arm = options
    sensor_slot, x0, _ = sensing
    front, back, energy, worst = probe
    n = radius.shape[0]
    plastic = pair_coef.shape[1] > HERTZ_COLUMNS  # Thornton's columns, and histories
    at = layout(n, pair_i.shape[0], wall_of.shape[0], plastic)
    pos, vel, om, led = at.position, at.velocity, at.omega, at.ledger
    midpoint = mid_dt > 0.0
    mid_half = 0.5 * mid_dt
    n_pairs = pair_i.shape[0]
    step = law.row_step(pair_coef)
    for k in range(2 * n):
        deriv[pos + k] = state[vel + k]
        deriv[vel + k] = 0.0
    for p in range(n):
        deriv[at.angle + p] = state[om + p]
        deriv[om + p] = 0.0
    sums, deepest = start_sums(sample, front, back)

    for c in range(pair_i.shape[0]):
        i, j, row = pair_i[c], pair_j[c], c * step  # (row: its coefficient row)
        slot, held = at.pair_slip + c, at.pair_history + c
        if midpoint:
            state[slot] += mid_dt * midpoint_rates.mid_pair(
                c, row, state, half_velocity, n, mid_half, pos, pair_i, pair_j, pair_coef,
                radius, exact_arm)
            slip_before[c] = state[slot]
        dx = state[pos + 2 * j] - state[pos + 2 * i]
        dy = state[pos + 2 * j + 1] - state[pos + 2 * i + 1]
        reach = radius[i] + radius[j]
        if dx * dx + dy * dy >= reach * reach:
            reset_open(state, deriv, slot, held, plastic, truncate)
            continue
        # (a Hertz run's rows end at mu: d_y = inf, and no history)
        law_out = law.pair_law(
            dx, dy, state[vel + 2 * i] - state[vel + 2 * j],
            state[vel + 2 * i + 1] - state[vel + 2 * j + 1], state[om + i], state[om + j],
            state[slot], state[held] if plastic else 0.0, radius[i], radius[j],
            pair_coef[row, 0], pair_coef[row, 1], pair_coef[row, 2], pair_coef[row, 3],
            pair_coef[row, 4], pair_coef[row, 5] if plastic else math.inf,
            pair_coef[row, 6] if plastic else 0.0, pair_coef[row, 7] if plastic else 0.0,
            pair_coef[row, 8] if plastic else 0.0, coulomb_total, exact_arm, truncate, False)
        sums = keep(state, deriv, at, slot, held, i, plastic, truncate, law_out, sums)
        _, overlap, fx, fy, _, torque_j = law_out[:6]
        deriv[vel + 2 * j] += fx
        deriv[vel + 2 * j + 1] += fy
        deriv[om + j] -= torque_j
        if sample:
            ratio = overlap / min(radius[i], radius[j])
            if ratio > deepest:
                deepest = ratio
            _sensor_pair(i, j, fx, sensor_slot, x0, front, back)

    for q in range(wall_of.shape[0]):
        i = wall_particle[q]
        w = wall_of[q]
        slot = at.wall_slip + q
        held = at.wall_history + q
        if midpoint:
            state[slot] += mid_dt * midpoint_rates.mid_wall(
                q, state, half_velocity, n, mid_half, pos, wall_of, wall_particle, wall_coef,
                radius, wall_point, wall_normal, exact_arm)
            slip_before[n_pairs + q] = state[slot]
        x = state[pos + 2 * i]
        y = state[pos + 2 * i + 1]
        dist = (x - wall_point[w, 0]) * wall_normal[w, 0] + (y - wall_point[w, 1]) \
            * wall_normal[w, 1]
        if radius[i] - dist <= 0.0:
            reset_open(state, deriv, slot, held, plastic, truncate)
            continue
        law_out = law.wall_law(
            x, y, state[vel + 2 * i], state[vel + 2 * i + 1], state[om + i], state[slot],
            state[held] if plastic else 0.0, radius[i], wall_point[w, 0], wall_point[w, 1],
            wall_normal[w, 0], wall_normal[w, 1], wall_coef[q, 0], wall_coef[q, 1],
            wall_coef[q, 2], wall_coef[q, 3], wall_coef[q, 4],
            wall_coef[q, 5] if plastic else math.inf, wall_coef[q, 6] if plastic else 0.0,
            wall_coef[q, 7] if plastic else 0.0, wall_coef[q, 8] if plastic else 0.0,
            coulomb_total, exact_arm, truncate, False)
        sums = keep(state, deriv, at, slot, held, i, plastic, truncate, law_out, sums)
        if sample:
            ratio = law_out[1] / radius[i]
            if ratio > deepest:
                deepest = ratio

    for p in range(n):
        deriv[vel + 2 * p] /= mass[p]
        deriv[vel + 2 * p + 1] /= mass[p]
        deriv[om + p] /= inertia[p]
    for k in range(N_LEDGER):
        deriv[led + k] = sums[k]
    if sample:
        store_energy(state, at, mass, inertia, sums[N_LEDGER], sums[N_LEDGER + 1], energy)
        worst[0] = deepest


@jit(inline="always")
def start_sums(sample, front, back):
    """An evaluation's sums at its start, 2D and 3D: (law.NO_SUMS, the largest overlap / R
    so far); on a sample step the sensor sums ``front``, ``back`` are zeroed."""
    if sample:
        front[:] = 0.0
        back[:] = 0.0
    return law.NO_SUMS, 0.0


@jit(inline="always")
def keep(state, deriv, at, slot, held, i, plastic, truncate, law_out, sums):
    """A touching contact's bookkeeping, pairs and walls alike; returns ``sums`` with its
    terms added (:func:`law.add_sums`).

    law_out is law.pair_law's (or wall_law's) result. At step start
    (``truncate``) the contact's slip and history in ``state`` (slots ``slot``,
    ``held``) become the law's, and the spring energy the truncation removed is
    booked to D_c. Its slip rate (and a history rate of 0) goes into ``deriv``, and
    the force and torque on bead i (a pair's bead j: the caller).
    """
    if truncate:
        state[slot] = law_out[6]
        if plastic:
            state[held] = law_out[15]
        if law_out[8] != 0.0:
            state[at.ledger + FRICTION_LOSS] += law_out[8]
    deriv[slot] = law_out[7]
    if plastic:  # (a history changes at step start only)
        deriv[held] = 0.0
    deriv[at.velocity + 2 * i] -= law_out[2]
    deriv[at.velocity + 2 * i + 1] -= law_out[3]
    deriv[at.omega + i] -= law_out[4]
    return law.add_sums(sums, law_out[9], law_out[10], law_out[11], law_out[12],
                        law_out[16], law_out[13], law_out[14])


@jit(inline="always")
def reset_open(state, deriv, slot, held, plastic, truncate):
    """An open contact (pairs and walls alike): its slip and history reset to 0 at step
    start (an exact 0 left as it is: a -0.0 stays), and slip and history rates of 0."""
    if truncate and state[slot] != 0.0:
        state[slot] = 0.0
    if plastic and truncate and state[held] != 0.0:
        state[held] = 0.0
    deriv[slot] = 0.0
    if plastic:
        deriv[held] = 0.0


@jit(inline="always")
def _sensor_pair(i, j, fx, sensor_slot, x0, front, back):
    """Add pair (i, j)'s x-force fx (on j; on i: -fx) to the sensor sums of i and j."""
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


@jit_borrowing
def store_energy(state, at, mass, inertia, elastic, spring, energy):
    """Fill one energy sample (N_ENERGY,) [J]: KE and KE_rot of ``state`` (layout ``at``),
    the given PE and E_s, and the integrated ledger terms carried in ``state``."""
    kinetic = 0.0
    rotation = 0.0
    for p in range(mass.shape[0]):
        vx = state[at.velocity + 2 * p]
        vy = state[at.velocity + 2 * p + 1]
        kinetic += 0.5 * mass[p] * (vx * vx + vy * vy)
        rotation += 0.5 * inertia[p] * state[at.omega + p] * state[at.omega + p]
    fill_energy(state, at, kinetic, rotation, elastic, spring, energy)


@jit_borrowing
def fill_energy(state, at, kinetic, rotation, elastic, spring, energy):
    """energy (N_ENERGY,) [J] <- KE, KE_rot, PE, E_s and the ledger terms carried in
    ``state`` (the 2D and 3D samples' common part: kernels/record3.py)."""
    energy[0] = kinetic
    energy[1] = rotation
    energy[2] = elastic
    energy[3] = spring
    for k in range(N_LEDGER):
        energy[4 + k] = state[at.ledger + k]


@jit_borrowing
def record_step(state, step, at, schedule, probe, outputs):
    """Store step ``step``'s sample (if a sample step) and state (if an output step).

    probe holds the step's evaluation (see evaluate). A sample step also
    checks stability; if the run has gone unstable the step's state is not
    stored and the reason (NOT_FINITE, OVERLAP, LEDGER) is returned, else
    DONE. outputs.initial_energy[0] is set at step 0.
    """
    status = record_sample(step, schedule, probe, outputs)
    if status != DONE:
        return status
    # (arrays taken out of the tuples once, before the loop)
    _, _, position, velocity, angle, omega, _ = outputs
    if step % schedule.output_every == 0:
        row = step // schedule.output_every - schedule.state_row0
        pos, vel = at.position, at.velocity
        for p in range(angle.shape[1]):
            position[row, p, 0] = state[pos + 2 * p]
            position[row, p, 1] = state[pos + 2 * p + 1]
            velocity[row, p, 0] = state[vel + 2 * p]
            velocity[row, p, 1] = state[vel + 2 * p + 1]
            angle[row, p] = state[at.angle + p]
            omega[row, p] = state[at.omega + p]
    return DONE


@jit_borrowing
def record_sample(step, schedule, probe, outputs):
    """Store step ``step``'s sensor forces and energy sample if it is a sample step, and
    check stability there: NOT_FINITE, OVERLAP, LEDGER or DONE (the 2D and 3D loops'
    common part: :func:`record_step`, kernels/record3.py)."""
    front, back, energy, worst = probe
    sensor_force, energy_out, _, _, _, _, initial_energy = outputs
    if step % schedule.sensor_every == 0:
        row = step // schedule.sensor_every - schedule.sample_row0
        for s in range(front.shape[0]):
            sensor_force[row, s] = 0.5 * (abs(front[s]) + abs(back[s]))
        for k in range(N_ENERGY):
            energy_out[row, k] = energy[k]
        total_energy = ledger_total(energy)
        if step == 0:
            initial_energy[0] = total_energy
        if not math.isfinite(total_energy):
            return NOT_FINITE
        if worst[0] > schedule.overlap_limit:
            return OVERLAP
        if initial_energy[0] > 0.0 and abs(total_energy - initial_energy[0]) \
                > schedule.ledger_tolerance * initial_energy[0]:
            return LEDGER
    return DONE


@jit_borrowing
def ledger_total(energy):
    """KE + KE_rot + PE + E_s + D_n + D_t + D_c - W_K + W_p [J] for one energy sample
    (W_p last: 0 for Hertz, so the sum is the Hertz ledger's bit for bit)."""
    return energy[0] + energy[1] + energy[2] + energy[3] + energy[4] + energy[5] \
        + energy[6] - energy[7] + energy[8]


# evaluate compiles in the law: its cache must follow the law's files
_jit.stamp_with_sources(globals(), law, plastic, midpoint_rates, _jit, sys.modules[__name__])
