"""The ensemble kernel's contact loops: the law for every candidate contact and lane.

Each loop is its own (non-parallel) kernel whose arguments are the single
field, coefficient and sum arrays, (rows, B) with the lane index last, and
which Numba compiles with its ``noalias`` flag (:func:`_jit.jit_noalias`):
every array it writes is a separate allocation of the batch
(granchan.ensemble), so LLVM may vectorize the lane loop (packed sqrt,
divide, FMA, min/max) without overlap checks. Nothing in a loop body aliases:
the per-contact scalars (indices, radii, wall geometry) are hoisted out of
the counted loop over lanes, and the law is called per lane with scalars.

Each lane does exactly what the scalar kernel does for its contact (the
same law with ``branch_free``, the same order of sums, the same history update), so the numbers are
the single run's bit for bit. A contact open in every lane is skipped (as
the scalar kernel skips an open contact); otherwise every lane runs the law,
which gives exact zeros for a lane where the contact is open.
"""

import math
import sys

from granchan.kernels import _jit, dem, lanes, law, midpoint, plastic
from granchan.kernels._jit import jit, jit_noalias


@jit(forceinline=True)
def _pair(dx, dy, rvx, rvy, omega_i, omega_j, slip, history, radius_i, radius_j, hertz, k_coef,
          cn_coef, ct_coef, mu, yield_overlap, yield_force, plastic_slope, recovery,
          coulomb_total, exact_arm, truncate, thornton):
    """law.pair_law for one lane, branch-free; touch as 1.0/0.0, truncate an int;
    ``thornton`` a constant at each call site (False: Hertz lanes compile without
    Thornton's branch, which a branch-free lane would otherwise compute too)."""
    r = law.pair_law(dx, dy, rvx, rvy, omega_i, omega_j, slip, history, radius_i, radius_j,
                     hertz, k_coef, cn_coef, ct_coef, mu, yield_overlap, yield_force,
                     plastic_slope, recovery, coulomb_total, exact_arm, truncate != 0, True,
                     thornton)
    return (1.0 if r[0] else 0.0, r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10],
            r[11], r[12], r[13], r[14], r[15], r[16])


@jit(forceinline=True)
def _wall(x, y, vx, vy, omega, slip, history, radius, point_x, point_y, normal_x, normal_y,
          hertz, k_coef, cn_coef, ct_coef, mu, yield_overlap, yield_force, plastic_slope,
          recovery, coulomb_total, exact_arm, truncate, thornton):
    """law.wall_law for one lane, as :func:`_pair`."""
    r = law.wall_law(x, y, vx, vy, omega, slip, history, radius, point_x, point_y, normal_x,
                     normal_y, hertz, k_coef, cn_coef, ct_coef, mu, yield_overlap, yield_force,
                     plastic_slope, recovery, coulomb_total, exact_arm, truncate != 0, True,
                     thornton)
    return (1.0 if r[0] else 0.0, r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10],
            r[11], r[12], r[13], r[14], r[15], r[16])


@jit(inline="always")
def _keep(c, b, r, old, truncate, slip, history, ledger, dslip, rate_dn, rate_dt, rate_dc,
          rate_wk, rate_pl, elastic, spring):
    """Lane b of contact c (pairs and walls alike): its law's results ``r`` (:func:`_pair`'s
    layout; ``old`` its slip before) into its slip, history, ledger, slip rate and the
    lane's sums, as the scalar kernel's bookkeeping does.

    Stores without branches, for the vectorizer: an opened contact's slip is reset at
    step start, a -0.0 kept as the scalar kernel keeps it; the history is raised to the
    overlap at step start, or reset; booked is 0 unless truncating, and adding 0
    changes no sum.
    """
    reset = 0.0 if old != 0.0 else old
    truncated = r[6] if r[0] != 0.0 else reset
    slip[c, b] = truncated if truncate != 0 else old
    if history is not None:  # (pruned by type: Hertz)
        held = history[c, b]
        kept = 0.0 if held != 0.0 else held
        raised = r[15] if r[0] != 0.0 else kept
        history[c, b] = raised if truncate != 0 else held
        rate_pl[b] += r[16]
    ledger[dem.FRICTION_LOSS, b] += r[8]
    dslip[c, b] = r[7]
    rate_dn[b] += r[9]
    rate_dt[b] += r[10]
    rate_dc[b] += r[11]
    rate_wk[b] += r[12]
    elastic[b] += r[13]
    spring[b] += r[14]


@jit(inline="always")
def _skip(lo, hi, c, slip, dslip, truncate):
    """Contact c is open in every lane: what the law gives an open contact, without it."""
    first, end = lanes.unsigned(lo, hi)
    for b in range(first, end):
        old = slip[c, b]
        reset = 0.0 if old != 0.0 else old
        slip[c, b] = reset if truncate != 0 else old
        dslip[c, b] = 0.0


@jit(inline="always")
def _skip_history(lo, hi, c, history):
    """Contact c is open in every lane at step start: its Thornton histories reset."""
    first, end = lanes.unsigned(lo, hi)
    for b in range(first, end):
        held = history[c, b]
        history[c, b] = 0.0 if held != 0.0 else held


# The loops below are compiled without reference counting (``borrowing``,
# _jit.jit_borrowing), so their helpers taking arrays (_keep, _skip) cost no
# atomic reference counts per contact.
# Thornton's arrays (history, yield_overlap, yield_force, plastic_slope,
# recovery) are None in a Hertz batch: Numba prunes every ``history is None``
# branch by the argument's type, so a Hertz batch compiles (and runs) the
# Hertz-only law as before, and a Thornton batch the elastic-plastic one,
# each loop body straight-line for the vectorizer.
@jit_noalias(borrowing=True)
def pairs(lo, hi, pair_i, pair_j, radius, coulomb_total, exact_arm, truncate, x, y, vx, vy,
          omega, slip, ledger, dvx, dvy, domega, dslip, hertz, k_coef, cn_coef, ct_coef, mu,
          history, yield_overlap, yield_force, plastic_slope, recovery, rate_dn, rate_dt,
          rate_dc, rate_wk, rate_pl, elastic, spring, worst, overlap, pair_fx, mid_dt, hvx,
          hvy, homega, before):
    """Every pair contact's law for lanes lo:hi, added to the derivatives and sums.

    x ... omega (N, B), slip, dslip (P, B), ledger (N_LEDGER, B): the source state and
    its derivative; hertz ... mu (P, B): the coefficient rows; history (P, B):
    each contact's Thornton history (the largest overlap so far; updated in place
    at step start, when truncating; None for Hertz, and so Thornton's columns
    yield_overlap ... recovery (P, B)); rate_dn ... worst (B,): the evaluation's
    sums (rate_pl only with Thornton; worst only at step start, when truncating: the
    samples read it then); overlap (B,): scratch; pair_fx (P, B): each pair's x-force.
    Velocity Verlet's mid-step slip update (verlet.integrate's step 2) is done here, on
    each contact just before its law, as dem.evaluate does: slip += mid_dt v_t(mid-step)
    from the half-step velocities hvx, hvy, homega (N, B), and the slip reached is
    kept in before (P, B). RK4 passes None for the four arrays (pruned by type);
    Verlet's step 0, which has no mid-step, passes its arrays with mid_dt 0 (one
    compiled loop for the whole Verlet batch).
    """
    first, end = lanes.unsigned(lo, hi)
    half = 0.5 * mid_dt
    for c in range(pair_i.shape[0]):
        i = pair_i[c]
        j = pair_j[c]
        if hvx is not None and mid_dt > 0.0:  # (the first test pruned by type: RK4)
            for b in range(first, end):
                rate = 0.0
                if k_coef[c, b] > 0.0:
                    radius_i = radius[i, b]
                    radius_j = radius[j, b]
                    xi = x[i, b] - half * hvx[i, b]
                    yi = y[i, b] - half * hvy[i, b]
                    rate = midpoint.pair_slip_rate(
                        (x[j, b] - half * hvx[j, b]) - xi, (y[j, b] - half * hvy[j, b]) - yi,
                        radius_i + radius_j, hvx[i, b] - hvx[j, b], hvy[i, b] - hvy[j, b],
                        homega[i, b], homega[j, b], radius_i, radius_j, exact_arm)
                slip[c, b] += mid_dt * rate
                before[c, b] = slip[c, b]
        touching = 0  # in any lane (the scalar kernel's test; NaN counts as touching)
        for b in range(first, end):
            dx = x[j, b] - x[i, b]
            dy = y[j, b] - y[i, b]
            reach = radius[i, b] + radius[j, b]
            touching |= 0 if dx * dx + dy * dy >= reach * reach else 1
        if touching == 0:
            _skip(lo, hi, c, slip, dslip, truncate)
            if history is not None:
                if truncate != 0:
                    _skip_history(lo, hi, c, history)
            for b in range(first, end):
                pair_fx[c, b] = 0.0
            continue
        for b in range(first, end):
            old = slip[c, b]
            if history is None:  # (pruned by type: Hertz)
                r = _pair(x[j, b] - x[i, b], y[j, b] - y[i, b], vx[i, b] - vx[j, b],
                          vy[i, b] - vy[j, b], omega[i, b], omega[j, b], old, 0.0,
                          radius[i, b], radius[j, b], hertz[c, b], k_coef[c, b], cn_coef[c, b],
                          ct_coef[c, b], mu[c, b], math.inf, 0.0, 0.0, 0.0, coulomb_total,
                          exact_arm, truncate, False)
            else:  # Thornton
                r = _pair(x[j, b] - x[i, b], y[j, b] - y[i, b], vx[i, b] - vx[j, b],
                          vy[i, b] - vy[j, b], omega[i, b], omega[j, b], old, history[c, b],
                          radius[i, b], radius[j, b], hertz[c, b], k_coef[c, b], cn_coef[c, b],
                          ct_coef[c, b], mu[c, b], yield_overlap[c, b], yield_force[c, b],
                          plastic_slope[c, b], recovery[c, b], coulomb_total, exact_arm,
                          truncate, True)
            _keep(c, b, r, old, truncate, slip, history, ledger, dslip, rate_dn, rate_dt,
                  rate_dc, rate_wk, rate_pl, elastic, spring)
            dvx[i, b] -= r[2]
            dvy[i, b] -= r[3]
            dvx[j, b] += r[2]
            dvy[j, b] += r[3]
            domega[i, b] -= r[4]
            domega[j, b] -= r[5]
            overlap[b] = r[1]
            pair_fx[c, b] = r[2]
        if truncate != 0:
            for b in range(first, end):
                ratio = overlap[b] / min(radius[i, b], radius[j, b])
                worst[b] = ratio if ratio > worst[b] else worst[b]


@jit_noalias(borrowing=True)
def walls(lo, hi, wall_of, wall_particle, radius, point, normal, coulomb_total, exact_arm,
          truncate, x, y, vx, vy, omega, slip, ledger, dvx, dvy, domega, dslip, hertz, k_coef,
          cn_coef, ct_coef, mu, history, yield_overlap, yield_force, plastic_slope, recovery,
          rate_dn, rate_dt, rate_dc, rate_wk, rate_pl, elastic, spring, worst, overlap, mid_dt,
          hvx, hvy, homega, before):
    """Every wall contact's law for lanes lo:hi, as :func:`pairs` (slip, dslip, before,
    history ... recovery (Q, B))."""
    first, end = lanes.unsigned(lo, hi)
    half = 0.5 * mid_dt
    for q in range(wall_of.shape[0]):
        i = wall_particle[q]
        w = wall_of[q]
        point_x = point[w, 0]
        point_y = point[w, 1]
        normal_x = normal[w, 0]
        normal_y = normal[w, 1]
        if hvx is not None and mid_dt > 0.0:  # (the first test pruned by type: RK4)
            for b in range(first, end):
                rate = 0.0
                if k_coef[q, b] > 0.0:
                    xi = x[i, b] - half * hvx[i, b]
                    yi = y[i, b] - half * hvy[i, b]
                    dist = (xi - point_x) * normal_x + (yi - point_y) * normal_y
                    rate = midpoint.wall_slip_rate(dist, radius[i, b], hvx[i, b], hvy[i, b],
                                                  homega[i, b], normal_x, normal_y, exact_arm)
                slip[q, b] += mid_dt * rate
                before[q, b] = slip[q, b]
        touching = 0
        for b in range(first, end):
            dist = (x[i, b] - point_x) * normal_x + (y[i, b] - point_y) * normal_y
            touching |= 0 if radius[i, b] - dist <= 0.0 else 1
        if touching == 0:
            _skip(lo, hi, q, slip, dslip, truncate)
            if history is not None:
                if truncate != 0:
                    _skip_history(lo, hi, q, history)
            continue
        for b in range(first, end):
            old = slip[q, b]
            if history is None:  # (pruned by type: Hertz)
                r = _wall(x[i, b], y[i, b], vx[i, b], vy[i, b], omega[i, b], old, 0.0,
                          radius[i, b], point_x, point_y, normal_x, normal_y, hertz[q, b],
                          k_coef[q, b], cn_coef[q, b], ct_coef[q, b], mu[q, b], math.inf, 0.0,
                          0.0, 0.0, coulomb_total, exact_arm, truncate, False)
            else:  # Thornton
                r = _wall(x[i, b], y[i, b], vx[i, b], vy[i, b], omega[i, b], old,
                          history[q, b], radius[i, b], point_x, point_y, normal_x, normal_y,
                          hertz[q, b], k_coef[q, b], cn_coef[q, b], ct_coef[q, b], mu[q, b],
                          yield_overlap[q, b], yield_force[q, b], plastic_slope[q, b],
                          recovery[q, b], coulomb_total, exact_arm, truncate, True)
            _keep(q, b, r, old, truncate, slip, history, ledger, dslip, rate_dn, rate_dt,
                  rate_dc, rate_wk, rate_pl, elastic, spring)
            dvx[i, b] -= r[2]
            dvy[i, b] -= r[3]
            domega[i, b] -= r[4]
            overlap[b] = r[1]
        if truncate != 0:
            for b in range(first, end):
                ratio = overlap[b] / radius[i, b]
                worst[b] = ratio if ratio > worst[b] else worst[b]


# these kernels compile in dem's, lanes' and law's: their cache must follow those files
_jit.stamp_with_sources(globals(), dem, lanes, law, plastic, midpoint, _jit,
                        sys.modules[__name__])
