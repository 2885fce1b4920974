"""3D bookkeeping: orientations, energy samples, stored states.

The 3D counterparts of :mod:`granchan.kernels.dem`'s ``store_energy`` and
``record_step``, and the orientation quaternions' normalisation and rates
(:mod:`granchan.kernels.dem3` has the layout; the skin check is
``neighbors.max_displacement_sq``, 2D and 3D).
"""

import math
import sys

from granchan.kernels import _jit, dem, law, midpoint, plastic
from granchan.kernels._jit import jit_borrowing
from granchan.kernels.dem import DONE


@jit_borrowing
def normalise_orientations(state, n, at):
    """Each orientation quaternion of ``state`` scaled to unit length, in place."""
    for p in range(n):
        q = at.angle + 4 * p
        size = math.sqrt(state[q] ** 2 + state[q + 1] ** 2 + state[q + 2] ** 2
                         + state[q + 3] ** 2)
        for a in range(4):
            state[q + a] /= size


@jit_borrowing
def orientation_rates(state, deriv, n, at):
    """deriv's orientation block: q' = 1/2 (0, w) q = 1/2 (-w.v, q_w w + w x v), w in the
    lab frame (RK4 integrates it; Verlet turns q by the exact rotation instead)."""
    for p in range(n):
        q = at.angle + 4 * p
        wx = state[at.omega + 3 * p]
        wy = state[at.omega + 3 * p + 1]
        wz = state[at.omega + 3 * p + 2]
        qw, qx, qy, qz = state[q], state[q + 1], state[q + 2], state[q + 3]
        deriv[q] = -0.5 * (wx * qx + wy * qy + wz * qz)
        deriv[q + 1] = 0.5 * (qw * wx + wy * qz - wz * qy)
        deriv[q + 2] = 0.5 * (qw * wy + wz * qx - wx * qz)
        deriv[q + 3] = 0.5 * (qw * wz + wx * qy - wy * qx)


@jit_borrowing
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
    dem.fill_energy(state, at, kinetic, rotation, elastic, spring, energy)


@jit_borrowing
def record_step3(state, step, at, schedule, probe, outputs):
    """Store step ``step``'s sample and state, as :func:`dem.record_step` does in 2D; the
    orientations are stored normalised."""
    status = dem.record_sample(step, schedule, probe, outputs)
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


# (dem's helpers compile in law's)
_jit.stamp_with_sources(globals(), dem, law, plastic, midpoint, _jit, sys.modules[__name__])
