"""The contact list of one state: every touching bead-bead pair with its forces.

What ``output.contacts`` saves at each saved state (docs/runfile.md,
/contacts). The law is :func:`granchan.kernels.law.contact_law` itself, with
the same pair geometry (:func:`granchan.kernels.law.pair_geometry`) and the
step-start Coulomb truncation the time loop applies, so for RK4 the forces are those of the stage-1 evaluation of that
step, bit for bit; ``y`` is not changed.
"""

import math
import sys

import numpy as np

from granchan.kernels import _jit, dem, law, midpoint, plastic
from granchan.kernels.law import contact_law, pair_geometry
from granchan.kernels._jit import jit


@jit
def contact_list(y, n, n_wall, pair_i, pair_j, pair_coef, radius, coulomb_total, exact_arm):
    """Touching pairs of the candidate list (pair_i, pair_j) at the state ``y``.

    y: the integrated state vector (layout of :func:`granchan.kernels.dem.layout`,
    with the pair slips (and, for a plastic run, histories) of this candidate list
    and n_wall wall contacts); pair_coef (P, 9) or (P, dem.HERTZ_COLUMNS) its rows, or
    one row for all (law.row_step).
    Returns (index (C,) int64 into the candidate list, normal force (C,) [N]
    (>= 0, pushes the beads apart), tangential force (C,) [N] (along
    t = (-n_y, n_x), n from i to j; the force on i is -f_n n - f_t t),
    overlap (C,) [m]).
    """
    n_pairs = pair_i.shape[0]
    plastic = pair_coef.shape[1] > dem.HERTZ_COLUMNS  # Thornton's columns, and histories
    at = dem.layout(n, n_pairs, n_wall, plastic)
    index = np.empty(n_pairs, np.int64)
    normal = np.empty(n_pairs)
    tangential = np.empty(n_pairs)
    overlaps = np.empty(n_pairs)
    count = 0
    step = law.row_step(pair_coef)
    for c in range(n_pairs):
        i = pair_i[c]
        j = pair_j[c]
        touch, overlap, nx, ny, arm_i, arm_j = pair_geometry(
            y[at.position + 2 * j] - y[at.position + 2 * i],
            y[at.position + 2 * j + 1] - y[at.position + 2 * i + 1], radius[i], radius[j],
            exact_arm)
        if not touch:
            continue
        r = c * step
        result = contact_law(
            overlap, nx, ny, y[at.velocity + 2 * i] - y[at.velocity + 2 * j],
            y[at.velocity + 2 * i + 1] - y[at.velocity + 2 * j + 1],
            arm_i * y[at.omega + i] + arm_j * y[at.omega + j], y[at.pair_slip + c],
            y[at.pair_history + c] if plastic else 0.0, pair_coef[r, 0], pair_coef[r, 1],
            pair_coef[r, 2], pair_coef[r, 3], pair_coef[r, 4],
            pair_coef[r, 5] if plastic else math.inf, pair_coef[r, 6] if plastic else 0.0,
            pair_coef[r, 7] if plastic else 0.0, pair_coef[r, 8] if plastic else 0.0,
            coulomb_total, True, False)
        index[count] = c
        normal[count] = result[0]
        tangential[count] = result[1]
        overlaps[count] = overlap
        count += 1
    return index[:count], normal[:count], tangential[:count], overlaps[:count]


# this kernel compiles in the law: its cache must follow its files
_jit.stamp_with_sources(globals(), dem, law, plastic, midpoint, _jit, sys.modules[__name__])
