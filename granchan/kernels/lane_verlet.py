"""Velocity Verlet's element-wise steps for B lanes (granchan.kernels.ensemble.integrate_verlet).

Each function is :mod:`granchan.kernels.verlet`'s function of the same name
lane by lane, the same arithmetic in the same order, so every lane is its
single run bit for bit: ``kick_drift`` and ``correct`` (steps 1 and 4; ``correct``
with ``kick`` is verlet.correct_kick, the next step's 1 in the same pass),
``truncation_rates`` (D_c' and W_K' at the untruncated minus the truncated
slips, for the ledger's trapezoid). Field arrays are (rows, B), the lane
index last; each is its own allocation of the batch (``jit_noalias``).
The mid-step slip update (step 2: d_t += dt v_t at mid-step) is done in the
contact loops (kernels/lane_law.py), as the scalar evaluation does it. The
truncation loops branch per lane, as the scalar kernel does.
"""

import math
import sys

from granchan.kernels import _jit, dem, lanes, law, midpoint, neighbors, plastic
from granchan.kernels._jit import jit, jit_noalias


@jit_noalias
def kick_drift(lo, hi, dt, x, y, vx, vy, angle, omega, ax, ay, alpha, hvx, hvy, homega):
    """verlet.kick_drift: v_h, w_h into hvx, hvy, homega; drift; predicted v, w."""
    half = 0.5 * dt
    first, end = lanes.unsigned(lo, hi)
    for p in range(x.shape[0]):
        for b in range(first, end):
            hvx[p, b], drift, vx[p, b] = midpoint.kick(vx[p, b], ax[p, b], half, dt)
            x[p, b] += drift
            hvy[p, b], drift, vy[p, b] = midpoint.kick(vy[p, b], ay[p, b], half, dt)
            y[p, b] += drift
            homega[p, b], turn, omega[p, b] = midpoint.kick(omega[p, b], alpha[p, b], half, dt)
            angle[p, b] += turn


@jit_noalias
def correct(lo, hi, dt, kick, x, y, vx, vy, angle, omega, dvx, dvy, domega, ax, ay, alpha, hvx,
            hvy, homega):
    """verlet.correct: v_n+1 = v_h + dt/2 a_n+1; a_n+1 kept in ax, ay, alpha. With ``kick``
    (not 0) verlet.correct_kick: the next step's kick and drift in the same pass."""
    half = 0.5 * dt
    first, end = lanes.unsigned(lo, hi)
    for p in range(vx.shape[0]):
        if kick != 0:
            for b in range(first, end):
                ax[p, b] = dvx[p, b]
                hvx[p, b], drift, vx[p, b] = midpoint.kick(hvx[p, b] + half * dvx[p, b],
                                                           dvx[p, b], half, dt)
                x[p, b] += drift
                ay[p, b] = dvy[p, b]
                hvy[p, b], drift, vy[p, b] = midpoint.kick(hvy[p, b] + half * dvy[p, b],
                                                           dvy[p, b], half, dt)
                y[p, b] += drift
                alpha[p, b] = domega[p, b]
                homega[p, b], turn, omega[p, b] = midpoint.kick(
                    homega[p, b] + half * domega[p, b], domega[p, b], half, dt)
                angle[p, b] += turn
            continue
        for b in range(first, end):
            vx[p, b] = hvx[p, b] + half * dvx[p, b]
            ax[p, b] = dvx[p, b]
            vy[p, b] = hvy[p, b] + half * dvy[p, b]
            ay[p, b] = dvy[p, b]
            omega[p, b] = homega[p, b] + half * domega[p, b]
            alpha[p, b] = domega[p, b]


@jit(inline="always")
def _truncated(slip, before, c, b):
    """Whether lane b of contact c counts in the truncation rates: the truncation changed
    its slip, to a non-zero limit (verlet.truncation_rates' rule)."""
    after = slip[c, b]
    return not (after == before[c, b] or after == 0.0)


@jit(inline="always")
def _add_rates(c, b, slip, before, dslip, k_coef, overlap, rate_n, extra_dc, extra_wk):
    """Lane b of contact c's D_c' and W_K' at its slip before minus after the truncation
    (law.pre_truncation_rates), added to the lane's sums."""
    dc, wk = law.pre_truncation_rates(before[c, b], slip[c, b], dslip[c, b], overlap, rate_n,
                                      k_coef[c, b])
    extra_dc[b] += dc
    extra_wk[b] += wk


@jit_noalias(borrowing=True)
def truncation_pairs(lo, hi, half, pair_i, pair_j, radius, x, y, hvx, hvy, dvx, dvy, slip,
                     before, dslip, k_coef, extra_dc, extra_wk):
    """verlet.truncation_rates' pairs: each lane's sums (extra_dc, extra_wk (B,), set
    here) over the pairs whose slip the truncation changed to a non-zero limit, d_n' at
    the corrected velocities hvx + dt/2 dvx (:func:`correct`'s, not yet written)."""
    first, end = lanes.unsigned(lo, hi)
    for b in range(first, end):
        extra_dc[b] = 0.0
        extra_wk[b] = 0.0
    for c in range(pair_i.shape[0]):
        i = pair_i[c]
        j = pair_j[c]
        for b in range(first, end):
            if not _truncated(slip, before, c, b):
                continue
            dx = x[j, b] - x[i, b]
            dy = y[j, b] - y[i, b]
            dist = math.sqrt(dx * dx + dy * dy)
            overlap = radius[i, b] + radius[j, b] - dist
            rate_n = (((hvx[i, b] + half * dvx[i, b]) - (hvx[j, b] + half * dvx[j, b])) * dx
                      + ((hvy[i, b] + half * dvy[i, b]) - (hvy[j, b] + half * dvy[j, b]))
                      * dy) / dist
            _add_rates(c, b, slip, before, dslip, k_coef, overlap, rate_n, extra_dc, extra_wk)


@jit_noalias(borrowing=True)
def truncation_walls(lo, hi, half, wall_of, wall_particle, radius, point, normal, x, y, hvx,
                     hvy, dvx, dvy, slip, before, dslip, k_coef, extra_dc, extra_wk):
    """verlet.truncation_rates' walls, added to the pairs' sums (:func:`truncation_pairs`)."""
    first, end = lanes.unsigned(lo, hi)
    for q in range(wall_of.shape[0]):
        i = wall_particle[q]
        w = wall_of[q]
        for b in range(first, end):
            if not _truncated(slip, before, q, b):
                continue
            dist = (x[i, b] - point[w, 0]) * normal[w, 0] + (y[i, b] - point[w, 1]) * normal[w, 1]
            rate_n = -((hvx[i, b] + half * dvx[i, b]) * normal[w, 0]
                       + (hvy[i, b] + half * dvy[i, b]) * normal[w, 1])
            _add_rates(q, b, slip, before, dslip, k_coef, radius[i, b] - dist, rate_n, extra_dc,
                       extra_wk)


@jit_noalias
def keep(lo, hi, dvx, dvy, domega, dledger, ax, ay, alpha, rates):
    """verlet._keep_rates: the step-0 evaluation's accelerations and ledger rates."""
    first, end = lanes.unsigned(lo, hi)
    for p in range(dvx.shape[0]):
        for b in range(first, end):
            ax[p, b] = dvx[p, b]
            ay[p, b] = dvy[p, b]
            alpha[p, b] = domega[p, b]
    for k in range(dledger.shape[0]):
        for b in range(first, end):
            rates[k, b] = dledger[k, b]


@jit_noalias
def half_ledger(lo, hi, half, ledger, rates):
    """The trapezoid's first half, L += dt/2 r_n."""
    first, end = lanes.unsigned(lo, hi)
    for k in range(ledger.shape[0]):
        for b in range(first, end):
            ledger[k, b] += half * rates[k, b]


@jit_noalias
def close_ledger(lo, hi, half, ledger, dledger, rates, extra_dc, extra_wk):
    """The truncation's extra D_c', W_K' and the trapezoid's second half, L += dt/2
    r_n+1 (verlet.integrate's order); r_n+1 kept in rates."""
    first, end = lanes.unsigned(lo, hi)
    for b in range(first, end):
        ledger[dem.FRICTION_LOSS, b] += half * extra_dc[b]
        ledger[dem.FRICTION_LOSS + 1, b] += half * extra_wk[b]
    for k in range(ledger.shape[0]):
        for b in range(first, end):
            ledger[k, b] += half * dledger[k, b]
            rates[k, b] = dledger[k, b]


# these kernels compile in dem's and law's helpers: their cache must follow those files
_jit.stamp_with_sources(globals(), dem, lanes, law, midpoint, neighbors, plastic, _jit,
                        sys.modules[__name__])
