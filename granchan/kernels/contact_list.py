"""The contact list of one state: every touching bead-bead pair with its forces.

What ``output.contacts`` saves at each saved state (docs/runfile.md,
/contacts). The law is :func:`granchan.kernels.dem._contact` itself, with
the same pair geometry and the step-start Coulomb truncation the time loop
applies, so for RK4 the forces are those of the stage-1 evaluation of that
step, bit for bit; ``y`` is not changed.
"""

import numpy as np

from granchan.kernels import dem
from granchan.kernels._jit import jit


@jit
def contact_list(y, n, pair_i, pair_j, pair_coef, radius, coulomb_total, exact_arm):
    """Touching pairs of the candidate list (pair_i, pair_j) at the state ``y``.

    y: the integrated state vector (layout of :func:`granchan.kernels.dem.layout`,
    with the pair slips of this candidate list); pair_coef (P, 5) its rows.
    Returns (index (C,) int64 into the candidate list, normal force (C,) [N]
    (>= 0, pushes the beads apart), tangential force (C,) [N] (along
    t = (-n_y, n_x), n from i to j; the force on i is -f_n n - f_t t),
    overlap (C,) [m]).
    """
    n_pairs = pair_i.shape[0]
    o_pos, o_vel, o_ang, o_om, o_ps, o_ws, o_led, total = dem.layout(n, n_pairs, 0)
    index = np.empty(n_pairs, np.int64)
    normal = np.empty(n_pairs)
    tangential = np.empty(n_pairs)
    overlaps = np.empty(n_pairs)
    count = 0
    for c in range(n_pairs):
        i = pair_i[c]
        j = pair_j[c]
        dx = y[o_pos + 2 * j] - y[o_pos + 2 * i]
        dz = y[o_pos + 2 * j + 1] - y[o_pos + 2 * i + 1]
        reach = radius[i] + radius[j]
        dist_sq = dx * dx + dz * dz
        if dist_sq >= reach * reach:
            continue
        overlap, nx, nz, arm_i, arm_j = dem._pair_geometry(dist_sq, dx, dz, reach, radius[i],
                                                           radius[j], exact_arm)
        spin = arm_i * y[o_om + i] + arm_j * y[o_om + j]
        result = dem._contact(
            overlap, nx, nz,
            y[o_vel + 2 * i] - y[o_vel + 2 * j], y[o_vel + 2 * i + 1] - y[o_vel + 2 * j + 1],
            spin, y[o_ps + c], pair_coef[c, 0], pair_coef[c, 1], pair_coef[c, 2],
            pair_coef[c, 3], pair_coef[c, 4], coulomb_total, True)
        index[count] = c
        normal[count] = result[0]
        tangential[count] = result[1]
        overlaps[count] = overlap
        count += 1
    return index[:count], normal[:count], tangential[:count], overlaps[:count]
