"""Velocity Verlet: one force evaluation per step (as LAMMPS), beside the paper's RK4.

The state vector and the force evaluation are those of
:mod:`granchan.kernels.dem` (``dem.evaluate``), as in the RK4 loop. One loop serves
2D and 3D states (:data:`integrate`, :data:`integrate3`: built as
rk4._time_loop builds RK4's; the 3D steps, with 3-vectors and orientation
quaternions, are :mod:`granchan.kernels.verlet3`'s).
One step from t_n to t_n+1 = t_n + dt, given the accelerations a_n, alpha_n
and ledger rates r_n of the evaluation at t_n:

1. kick and drift: v_h = v_n + dt/2 a_n, w_h = w_n + dt/2 alpha_n;
   s_n+1 = s_n + dt v_h, theta_n+1 = theta_n + dt w_h;
2. tangential displacements by the midpoint rule: d_t += dt v_t(t_n+1/2),
   the slip rate (Eq 7) evaluated at the mid-step positions
   (s_n + s_n+1)/2 with the mid-step velocities v_h, w_h (0 for a contact
   not touching at mid-step or without tangential stiffness), so d_t is
   second-order accurate like the positions;
3. one force evaluation at (s_n+1, v_p, theta_n+1, w_p, d_t) with the
   predicted velocities v_p = v_h + dt/2 a_n (what the damping forces see;
   v_h alone would make the dashpots lag half a step, a first-order error).
   It first applies the Coulomb truncation and opened-contact reset, booking
   the removed spring energy to D_c, exactly as RK4's first stage does;
4. velocity update v_n+1 = v_h + dt/2 a_n+1, w_n+1 = w_h + dt/2 alpha_n+1;
5. ledger terms (D_n, D_t, D_c, W_K, W_p) by the trapezoid rule on their rates:
   L_n+1 = L_n + dt/2 (r_n + r_n+1).

Sensor forces are those of the evaluation in step 3; the energy sample at
t_n+1 takes KE and KE_rot from the corrected velocities of step 4, PE and E_s
from the evaluation, the ledger from step 5. The scheme is second order:
forces, peaks and the ledger's closure error converge as dt^2 (RK4: dt^4),
see docs/integrators.md for measured errors against RK4.

Between calls (chunks, contact-list rebuilds) the accelerations and ledger
rates of the last evaluation are kept in ``carry`` (3N + 5 values), so a
rebuild does not change the trajectory.
"""

import math
import sys

import numpy as np
from granchan.kernels import (_jit, dem, dem3, law, law3, midpoint, neighbors, plastic,
                              record3, verlet3)
from granchan.kernels._jit import jit, jit_borrowing


def carry_size(n, dimension=2):
    """Length of the carry vector: a (2N) | alpha (N) | ledger rates (dem.N_LEDGER) in 2D,
    a (3N) | alpha (3N) | ledger rates in 3D."""
    return (3 if dimension == 2 else 6) * n + dem.N_LEDGER


# --------------------------------------------------------------------------
# Element-wise updates
# --------------------------------------------------------------------------
@jit(forceinline=True)
def _slots(p, a, n, at):
    """Bead p's component a (0, 1: x, y; 2: the spin) as (its index in half_velocity and
    carry, its velocity's in the state, its position's or angle's in the state)."""
    if a < 2:
        return 2 * p + a, at.velocity + 2 * p + a, at.position + 2 * p + a
    return 2 * n + p, at.omega + p, at.angle + p


@jit_borrowing
def kick_drift(state, carry, half_velocity, n, dt, at):
    """Step 1 and the velocity prediction, in place; half_velocity (3N,) gets v_h, w_h."""
    half = 0.5 * dt
    for p in range(n):
        for a in range(3):
            h, v, s = _slots(p, a, n, at)
            half_velocity[h], drift, state[v] = midpoint.kick(state[v], carry[h], half, dt)
            state[s] += drift


@jit_borrowing
def correct(state, deriv, carry, half_velocity, n, dt, at):
    """Step 4, in place; keeps a_n+1, alpha_n+1 in carry."""
    half = 0.5 * dt
    for p in range(n):
        for a in range(3):
            h, v, _ = _slots(p, a, n, at)
            acceleration = deriv[v]
            state[v] = half_velocity[h] + half * acceleration
            carry[h] = acceleration


@jit_borrowing
def correct_kick(state, deriv, carry, half_velocity, n, dt, at):
    """:func:`correct` and the next step's :func:`kick_drift` fused into one pass over the
    beads (their operations, in their order), where nothing reads the corrected
    velocities: no sample, output or list rebuild at the end of the step."""
    half = 0.5 * dt
    for p in range(n):
        for a in range(3):
            h, v, s = _slots(p, a, n, at)
            acceleration = deriv[v]
            carry[h] = acceleration
            half_velocity[h], drift, state[v] = midpoint.kick(
                half_velocity[h] + half * acceleration, acceleration, half, dt)
            state[s] += drift


@jit_borrowing
def truncation_rates(state, deriv, half_velocity, dt, slip_before, at, contacts, bodies):
    """(D_c', W_K') summed at untruncated minus truncated slips [W].

    slip_before: (P + Q,) the slips before the evaluation truncated them; only
    contacts whose slip the truncation changed to a non-zero limit count (an
    opened contact, reset to 0, has no spring and no rates). d_n' at the corrected
    velocities v_h + dt/2 a (computed here, as :func:`correct` computes them: the same
    numbers, before the correction has been written).
    """
    pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef = contacts
    radius, _, _, wall_point, wall_normal = bodies
    pos, vel = at.position, at.velocity
    half = 0.5 * dt
    n_pairs = pair_i.shape[0]
    step = law.row_step(pair_coef)
    extra_dc = 0.0
    extra_wk = 0.0
    for c in range(n_pairs):
        after = state[at.pair_slip + c]
        before = slip_before[c]
        if after == before or after == 0.0:
            continue
        i = pair_i[c]
        j = pair_j[c]
        dx = state[pos + 2 * j] - state[pos + 2 * i]
        dy = state[pos + 2 * j + 1] - state[pos + 2 * i + 1]
        dist = math.sqrt(dx * dx + dy * dy)
        overlap = radius[i] + radius[j] - dist
        rate_n = ((_corrected(half_velocity, deriv, vel, 2 * i, half)
                   - _corrected(half_velocity, deriv, vel, 2 * j, half)) * dx
                  + (_corrected(half_velocity, deriv, vel, 2 * i + 1, half)
                     - _corrected(half_velocity, deriv, vel, 2 * j + 1, half)) * dy) / dist
        dc, wk = law.pre_truncation_rates(before, after, deriv[at.pair_slip + c], overlap,
                                          rate_n, pair_coef[c * step, 1])
        extra_dc += dc
        extra_wk += wk
    for q in range(wall_of.shape[0]):
        after = state[at.wall_slip + q]
        before = slip_before[n_pairs + q]
        if after == before or after == 0.0:
            continue
        i = wall_particle[q]
        w = wall_of[q]
        dist = (state[pos + 2 * i] - wall_point[w, 0]) * wall_normal[w, 0] \
            + (state[pos + 2 * i + 1] - wall_point[w, 1]) * wall_normal[w, 1]
        rate_n = -(_corrected(half_velocity, deriv, vel, 2 * i, half) * wall_normal[w, 0]
                   + _corrected(half_velocity, deriv, vel, 2 * i + 1, half) * wall_normal[w, 1])
        dc, wk = law.pre_truncation_rates(before, after, deriv[at.wall_slip + q],
                                          radius[i] - dist, rate_n, wall_coef[q, 1])
        extra_dc += dc
        extra_wk += wk
    return extra_dc, extra_wk


@jit(inline="always")
def _corrected(half_velocity, deriv, vel, k, half):
    """Velocity component k after step 4: v_h + dt/2 a (:func:`correct`'s value)."""
    return half_velocity[k] + half * deriv[vel + k]


# --------------------------------------------------------------------------
# The time loop
# --------------------------------------------------------------------------
@jit_borrowing
def _record(state, step, at, bodies, schedule, probe, outputs):
    """Samples and outputs of step ``step`` (after its evaluation); returns a dem status.

    The kinetic energies and ledger terms are taken from the state after the
    velocity correction; PE and E_s (energy[2:4]) from the step's evaluation.
    """
    energy = probe.energy
    if step % schedule.sensor_every == 0:
        dem.store_energy(state, at, bodies.mass, bodies.inertia, energy[2], energy[3], energy)
    return dem.record_step(state, step, at, schedule, probe, outputs)


@jit_borrowing
def _keep_rates(carry, deriv, n, at):
    """carry <- the evaluation's accelerations, angular accelerations and ledger rates."""
    for k in range(2 * n):
        carry[k] = deriv[at.velocity + k]
    for p in range(n):
        carry[2 * n + p] = deriv[at.omega + p]
    for k in range(dem.N_LEDGER):
        carry[3 * n + k] = deriv[at.ledger + k]


def _time_loop(space):
    """The velocity-Verlet loop of a ``space``-dimensional state (2 or 3), a dispatcher of
    its own (as rk4._time_loop: ``space`` is a closure constant, so each dimension compiles
    only its own branches)."""

    def integrate(state, carry, step, contacts, bodies, options, sensing, schedule, reference,
                  outputs):
        """Advance ``state`` by velocity Verlet from ``step`` towards schedule.step_end.

        Arguments and outputs as :func:`granchan.kernels.rk4.integrate`, plus carry
        (:func:`carry_size`): the last evaluation's accelerations and ledger rates (filled
        at step 0, kept between calls).

        Order: at step 0, one evaluation at the initial state (truncating, and
        sampling/outputting step 0). Then per step: (1) if a particle moved more
        than half the skin since the lists were built, return REBUILD; (2) kick,
        drift and velocity prediction; (3) first half of the ledger trapezoid;
        (4) evaluation, each contact's mid-step slip update just before its law
        (truncating; sampling on sample steps); (5) second ledger half, with the
        truncated contacts' rates at the corrected velocities; velocity correction
        (fused with the next step's (1)-(2) where nothing reads the corrected state:
        not a sample or output step, not the chunk's end, no rebuild); (6) samples,
        stability checks and outputs of the new step.
        Returns (status, step reached, largest overlap / R over the samples).
        """
        n_contacts = contacts.pair_i.shape[0] + contacts.wall_of.shape[0]
        if space == 2:
            n, at, probe, position = dem.loop_start(state, contacts, bodies, outputs)
            half_velocity = np.zeros(3 * n)
            slip_before = np.zeros(n_contacts)
            changed = np.zeros(1, np.int64)  # (3D's list of the truncated contacts)
        else:
            n, at, probe, position = dem3.loop_start3(state, contacts, bodies, outputs)
            half_velocity = np.zeros(6 * n)
            slip_before = np.zeros(3 * n_contacts)
            changed = np.zeros(n_contacts + 1, np.int64)
            midstep = dem3.Midstep(True, schedule.dt, half_velocity, changed, slip_before)
        deriv = np.zeros(at.total)
        rates = carry.shape[0] - dem.N_LEDGER  # (the carried ledger rates' offset)
        deepest = 0.0
        dt = schedule.dt
        half = 0.5 * dt
        yes = np.bool_(True)  # (a run-time bool: one signature of the evaluation, rk4's)
        if step == 0:
            if space == 2:
                dem.evaluate(state, deriv, contacts, bodies, options, yes, yes, sensing,
                             probe, 0.0, half_velocity, slip_before)
                _keep_rates(carry, deriv, n, at)
                status = _record(state, step, at, bodies, schedule, probe, outputs)
            else:
                dem3.evaluate3(state, deriv, contacts, bodies, options, yes, yes, sensing,
                               probe, dem3.no_midstep())
                verlet3.keep_rates3(carry, deriv, n, at)
                status = verlet3.record_corrected3(state, step, at, bodies, schedule, probe,
                                                   outputs)
            deepest = probe.worst[0]
            if status != dem.DONE:
                return status, 0, deepest
        kicked = False  # steps (1)-(2) already done by the last step's fused correction
        while step < schedule.step_end:
            if not kicked:
                if neighbors.max_displacement_sq(position, reference) > schedule.half_skin_sq:
                    return dem.REBUILD, step, deepest
                if space == 2:
                    kick_drift(state, carry, half_velocity, n, dt, at)
                else:
                    verlet3.kick_drift3(state, carry, half_velocity, n, dt, at)
            for k in range(dem.N_LEDGER):
                state[at.ledger + k] += half * carry[rates + k]
            changed[0] = 0
            sample = (step + 1) % schedule.sensor_every == 0
            # (the mid-step slip update of each contact, then its law: one pass)
            if space == 2:
                dem.evaluate(state, deriv, contacts, bodies, options, yes, sample, sensing,
                             probe, dt, half_velocity, slip_before)
                extra_dc, extra_wk = truncation_rates(state, deriv, half_velocity, dt,
                                                      slip_before, at, contacts, bodies)
            else:
                dem3.evaluate3(state, deriv, contacts, bodies, options, yes, sample, sensing,
                               probe, midstep)
                extra_dc, extra_wk = verlet3.truncation_rates3(
                    state, deriv, half_velocity, dt, changed, slip_before, at, contacts, bodies)
            state[at.ledger + 2] += half * extra_dc
            state[at.ledger + 3] += half * extra_wk
            for k in range(dem.N_LEDGER):
                state[at.ledger + k] += half * deriv[at.ledger + k]
                carry[rates + k] = deriv[at.ledger + k]
            step += 1
            kicked = (step < schedule.step_end and step % schedule.sensor_every != 0
                      and step % schedule.output_every != 0
                      and not neighbors.max_displacement_sq(position, reference)
                      > schedule.half_skin_sq)
            if space == 2:
                if kicked:
                    correct_kick(state, deriv, carry, half_velocity, n, dt, at)
                    continue
                correct(state, deriv, carry, half_velocity, n, dt, at)
            else:
                if kicked:
                    verlet3.correct_kick3(state, deriv, carry, half_velocity, n, dt, at,
                                          bodies.mass, bodies.inertia)
                    continue
                verlet3.correct3(state, deriv, carry, half_velocity, n, dt, at, bodies.mass,
                                 bodies.inertia)
            if sample:
                deepest = max(deepest, probe.worst[0])
            if space == 2:
                status = _record(state, step, at, bodies, schedule, probe, outputs)
            else:
                status = verlet3.record_corrected3(state, step, at, bodies, schedule, probe,
                                                   outputs)
            if status != dem.DONE:
                return status, step, deepest
        return dem.DONE, step, deepest

    integrate.__qualname__ = "integrate" if space == 2 else "integrate3"  # (its cache's name)
    return jit(integrate)


integrate = _time_loop(2)
integrate3 = _time_loop(3)


# these kernels compile in dem's, dem3's and the laws': their caches must follow those files
_jit.stamp_with_sources(globals(), neighbors, dem, dem3, record3, verlet3, law, law3, midpoint,
                        plastic, _jit, sys.modules[__name__])
