"""Per-lane bookkeeping of the ensemble kernel (granchan.kernels.ensemble).

Samples, stability checks and state outputs lane by lane, as
``dem.record_step`` does them for one run; the sensor sums; the half-skin
check over the running lanes; RK4's element-wise combination. Field arrays
are (rows, B), the lane index last.
"""

import math
import sys

import numpy as np

from granchan.kernels import _jit, dem, law, midpoint, plastic
from granchan.kernels._jit import jit, jit_noalias

RUNNING = -1  # a lane's status while it runs; else a dem status code


@jit(inline="always")
def record(lo, hi, step, state, topology, schedule, probe, outputs, lanes):
    """dem.record_step for each running lane of lo:hi; returns how many still run.

    Sample and state rows are lane b's outputs rows minus schedule.sample_row0 and
    schedule.state_row0 (0 for whole-run outputs; a streamed batch's chunk buffers).

    A lane whose sample shows it unstable gets its status and stopped step
    set, and is neither sampled nor written from then on.
    """
    status, stopped, deepest = lanes[0], lanes[1], lanes[2]
    sensor_force, energy_out = outputs.sensor_force, outputs.energy
    initial_energy = outputs.initial_energy
    ledger = state[8]
    elastic, spring, worst, front, back = probe[4], probe[5], probe[6], probe[7], probe[8]
    kinetic, rotation = probe[11], probe[12]  # (lanes.energies)
    sample = step % schedule.sensor_every == 0
    running = 0
    for b in range(lo, hi):
        if status[b] != RUNNING:
            continue
        if sample:
            deepest[b] = max(deepest[b], worst[b])
            row = step // schedule.sensor_every - schedule.sample_row0
            for s in range(front.shape[0]):
                sensor_force[b, row, s] = 0.5 * (abs(front[s, b]) + abs(back[s, b]))
            energy_out[b, row, 0] = kinetic[b]
            energy_out[b, row, 1] = rotation[b]
            energy_out[b, row, 2] = elastic[b]
            energy_out[b, row, 3] = spring[b]
            for k in range(dem.N_LEDGER):  # (W_p: 0 in a Hertz batch, as in its run)
                energy_out[b, row, 4 + k] = ledger[k, b]
            total = dem.ledger_total(energy_out[b, row])
            if step == 0:
                initial_energy[b] = total
            code = dem.DONE
            if not math.isfinite(total):
                code = dem.NOT_FINITE
            elif worst[b] > schedule.overlap_limit:
                code = dem.OVERLAP
            elif initial_energy[b] > 0.0 and abs(total - initial_energy[b]) \
                    > schedule.ledger_tolerance * initial_energy[b]:
                code = dem.LEDGER
            if code != dem.DONE:
                status[b] = code
                stopped[b] = step
                continue
        if step % schedule.output_every == 0:
            write_state(b, step // schedule.output_every - schedule.state_row0, state, outputs)
        running += 1
    return running


@jit_noalias
def energies(lo, hi, vx, vy, omega, mass, inertia, kinetic, rotation):
    """Each lane's kinetic and rotational energy, summed over particles in the scalar
    kernel's order (a sum per lane, the lanes in vectors); mass, inertia (N, B): each
    lane's own."""
    first, end = unsigned(lo, hi)
    for b in range(first, end):
        kinetic[b] = 0.0
        rotation[b] = 0.0
    for p in range(mass.shape[0]):
        for b in range(first, end):
            kinetic[b] += 0.5 * mass[p, b] * (vx[p, b] * vx[p, b] + vy[p, b] * vy[p, b])
            rotation[b] += 0.5 * inertia[p, b] * omega[p, b] * omega[p, b]


@jit(inline="always")
def write_state(b, row, state, outputs):
    """Lane b's state into its saved-state row (outputs are lane-first, so contiguous)."""
    x, y, vx, vy, angle, omega = state[0], state[1], state[2], state[3], state[4], state[5]
    position, velocity = outputs.position, outputs.velocity
    out_angle, out_omega = outputs.angle, outputs.omega
    for p in range(x.shape[0]):
        position[b, row, p, 0] = x[p, b]
        position[b, row, p, 1] = y[p, b]
        velocity[b, row, p, 0] = vx[p, b]
        velocity[b, row, p, 1] = vy[p, b]
        out_angle[b, row, p] = angle[p, b]
        out_omega[b, row, p] = omega[p, b]


@jit(inline="always")
def past_skin(lo, hi, state, reference_x, reference_y, status, half_skin_sq):
    """Whether a running lane's particle has moved more than half that lane's skin
    (half_skin_sq (B,)) since the lists were built: its largest squared displacement
    past it, the single run's test (neighbors.max_displacement_sq)."""
    x = state[0]
    y = state[1]
    for b in range(lo, hi):
        if status[b] != RUNNING:
            continue
        worst = 0.0
        for p in range(x.shape[0]):
            dx = x[p, b] - reference_x[p, b]
            dy = y[p, b] - reference_y[p, b]
            worst = max(worst, dx * dx + dy * dy)
        if worst > half_skin_sq[b]:
            return True
    return False


@jit(inline="always")
def sensors(lo, hi, topology, probe):
    """Sensor sums (dem.evaluate's front/back) from the pairs' x-forces, lanes lo:hi."""
    pair_i = topology.pair_i
    pair_j = topology.pair_j
    sensor_slot = topology.sensor_slot
    x0 = topology.x0
    front = probe[7]
    back = probe[8]
    pair_fx = probe[9]
    for s in range(front.shape[0]):
        for b in range(lo, hi):
            front[s, b] = 0.0
            back[s, b] = 0.0
    for c in range(pair_i.shape[0]):
        i = pair_i[c]
        j = pair_j[c]
        s = sensor_slot[i]
        if s >= 0 and x0[j] != x0[i]:
            side = front if x0[j] > x0[i] else back
            for b in range(lo, hi):
                side[s, b] -= pair_fx[c, b]
        s = sensor_slot[j]
        if s >= 0 and x0[i] != x0[j]:
            side = front if x0[i] > x0[j] else back
            for b in range(lo, hi):
                side[s, b] += pair_fx[c, b]


@jit(inline="always")
def combine(lo, hi, stage_index, state, k_stage, acc, stage, dt):
    """RK4's element-wise update after stage ``stage_index`` (0-3), as rk4.integrate's.

    state stays the step's start until stage 3 (as in rk4.integrate); stage 0's
    derivative was evaluated into acc (rk4's first k).
    """
    for f in range(9):
        combine_block(lo, hi, stage_index, state[f], k_stage[f], acc[f], stage[f], dt)


@jit_noalias
def combine_block(lo, hi, stage_index, y, k, total, ys, dt):
    """:func:`combine` for one field block (four separate (rows, B) arrays)."""
    half = 0.5 * dt
    sixth = dt / 6.0
    first, end = unsigned(lo, hi)
    h = half if stage_index == 1 else dt
    for r in range(y.shape[0]):
        if stage_index == 0:
            for b in range(first, end):
                ys[r, b] = y[r, b] + half * total[r, b]
        elif stage_index == 3:
            for b in range(first, end):
                y[r, b] = y[r, b] + sixth * (total[r, b] + k[r, b])
        else:
            for b in range(first, end):
                total[r, b] += 2.0 * k[r, b]
                ys[r, b] = y[r, b] + h * k[r, b]


@jit_noalias
def clear(lo, hi, dx, dy, dvx, dvy, dangle, domega, vx, vy, omega):
    """Start of an evaluation: deriv of positions/angles = velocities/spins; forces 0."""
    first, end = unsigned(lo, hi)
    for p in range(dx.shape[0]):
        for b in range(first, end):
            dx[p, b] = vx[p, b]
            dy[p, b] = vy[p, b]
            dvx[p, b] = 0.0
            dvy[p, b] = 0.0
            dangle[p, b] = omega[p, b]
            domega[p, b] = 0.0


@jit_noalias
def accelerations(lo, hi, dvx, dvy, domega, mass, inertia):
    """End of an evaluation: force and torque sums to accelerations (mass, inertia (N, B):
    each lane's own)."""
    first, end = unsigned(lo, hi)
    for p in range(dvx.shape[0]):
        for b in range(first, end):
            dvx[p, b] /= mass[p, b]
            dvy[p, b] /= mass[p, b]
            domega[p, b] /= inertia[p, b]


@jit(inline="always")
def unsigned(lo, hi):
    """lo, hi as unsigned lane indices: Numba wraps negative signed indices around, and
    that select in every address keeps LLVM from proving a lane loop's stores apart."""
    return np.uint64(lo), np.uint64(hi)


# these kernels compile in dem's: their cache must follow those files
_jit.stamp_with_sources(globals(), dem, law, plastic, midpoint, _jit, sys.modules[__name__])
