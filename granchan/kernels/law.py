"""The contact law: the one source of the pair and wall forces every kernel inlines.

Contact rows are ``[A, K_coef, cn_coef, ct_coef, mu, d_y, F_y, k_p, c_r]``
(granchan.model.contact; the last four are Thornton's elastic-plastic
constants, d_y = inf for Hertz: :mod:`granchan.kernels.plastic`).
In-plane axes are x and y; z is the spin axis (docs/model.md).

Per contact (Eqs 1-16):
  d_n = R_i + R_j - |s_j - s_i|, n = (s_j - s_i)/|.|, t = (-n_y, n_x)
  d_n' = (v_i - v_j).n,  v_t = (v_i - v_j).t + a_i w_i + a_j w_j
  f_n = max(F_e + cn_coef d_e^0.25 d_n', 0)               (Eq 3, 5; never pulls)
    with the elastic force F_e and elastic overlap d_e of plastic.normal_elastic
    (Hertz: F_e = A d^1.5, d_e = d)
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

Thornton's history (the largest overlap the contact reached, docs/plasticity.md)
is updated with the slip truncation, at the start of every step: it becomes
max(history, d); within a step the law reads max(history, d) itself.

With ``branch_free`` the law is evaluated without branches on the
contact's values (selects instead of ``if``), so that the ensemble kernel
(:mod:`granchan.kernels.ensemble`) can evaluate it for many runs at once in
vector registers; each select
gives exactly the value the branch gave, so every kernel computes the same
bits. :func:`pair_law` and :func:`wall_law` also accept contacts that do not
touch: their arguments to sqrt and division are replaced by harmless
values and every result is 0 (``touch`` False); the scalar kernels skip
such contacts before calling.

Only scalars in and out: a Numba helper taking arrays pays reference
counting on every call.
"""

import math
import sys

from granchan.kernels import _jit, plastic
from granchan.kernels._jit import jit


@jit(forceinline=True)
def normal_law(overlap, rate_n, history, hertz, cn_coef, yield_overlap, yield_force,
               plastic_slope, recovery, truncate, thornton):
    """The normal part of a touching contact's law (Eqs 3, 5), the 2D and 3D laws' own
    (kernels/law3.py): overlap d > 0 [m], rate_n = d_n' [m/s], the history and the
    coefficient row; with ``truncate`` the history is raised to d. ``thornton`` False
    (a constant at the call site) leaves out Thornton's branch.

    Returns sqrt(d), the damper's (elastic overlap)^0.25, f_n (never pulling) and the
    elastic force F_e [N], PE [J], the history [m] and the normal damping and plastic
    work rates [W].
    """
    root = math.sqrt(overlap)
    # Hertz (d_y = inf): F_e = A d^1.5, d_e = d, PE = 2/5 A d^2.5, the same bits as ever
    if thornton:
        f_elastic, elastic_overlap, elastic, plastic_factor = plastic.normal_elastic(
            overlap, history, hertz, yield_overlap, yield_force, plastic_slope, recovery)
    else:
        f_elastic, elastic_overlap, elastic, plastic_factor = plastic.hertz_elastic(overlap,
                                                                                    hertz)
    rate_pl = plastic_factor * rate_n
    if truncate:
        history = overlap if overlap > history else history
    quarter = math.sqrt(math.sqrt(elastic_overlap))  # the damper sees the elastic overlap
    f_normal = f_elastic + cn_coef * quarter * rate_n
    f_normal = 0.0 if f_normal < 0.0 else f_normal  # a contact never pulls
    rate_dn = (f_normal - f_elastic) * rate_n
    return root, quarter, f_normal, f_elastic, elastic, history, rate_dn, rate_pl


@jit(forceinline=True)
def contact_law(overlap, nx, ny, rvx, rvy, spin, slip, history, hertz, k_coef, cn_coef,
                ct_coef, mu, yield_overlap, yield_force, plastic_slope, recovery, coulomb_total,
                truncate, branch_free, thornton=True):
    """One touching contact's law (Eqs 3, 5, 9-12) given its geometry.

    overlap > 0 [m]; (nx, ny) the unit normal from i to j; (rvx, rvy) = v_i - v_j
    [m/s]; spin: (a_i w_i + a_j w_j), the rotational part of the slip rate
    [m/s]; slip: the stored tangential displacement d_t [m]; history: the
    largest overlap reached (Thornton) [m]; hertz ... recovery: the contact's
    coefficient row. With ``truncate`` the step-start Coulomb truncation is
    applied to the slip first and the history is raised to the overlap.
    ``branch_free`` (a constant at each call site) computes the tangential
    part also without K and selects zeros (for the ensemble kernel's vector
    lanes); the results are the same. ``thornton`` False (a constant at the
    call site: the ensemble kernel, Hertz only) leaves out Thornton's branch,
    which a branch-free lane would otherwise compute too (3 sqrt and 3
    divisions more per contact); a Hertz contact gets the same bits either way.
    Returns f_normal, f_tangent [N] (force on i is -f_n n - f_t t), the slip
    after truncation [m], its rate d_t' [m/s], the spring energy the
    truncation removed [J] (booked to D_c by the caller), the ledger rates
    (normal damping, tangential damping, sliding, W_K) [W] and the elastic
    energies PE, E_s [J], then the history after the update [m] and the
    plastic work rate W_p' [W].
    """
    tx = -ny
    ty = nx
    rate_n = rvx * nx + rvy * ny
    root, quarter, f_normal, f_elastic, elastic, history, rate_dn, rate_pl = normal_law(
        overlap, rate_n, history, hertz, cn_coef, yield_overlap, yield_force, plastic_slope,
        recovery, truncate, thornton)
    # tangential part, only with K > 0: a branch in the scalar kernels (most
    # contacts of many models have no K), a select of zeros with ``branch_free``
    tangential = k_coef > 0.0
    f_tangent = 0.0
    slip_rate = 0.0
    booked = 0.0
    rate_dt = 0.0
    rate_dc = 0.0
    rate_wk = 0.0
    spring = 0.0
    if branch_free or tangential:
        t_rate = rvx * tx + rvy * ty + spin
        stiffness = k_coef * root
        cap = mu * (f_normal if coulomb_total else f_elastic)
        t_slip = slip
        t_booked = 0.0
        if truncate:
            limit = cap / (stiffness if tangential else 1.0)
            over = abs(slip) > limit
            t_slip = math.copysign(limit, slip) if over else slip
            t_booked = 0.5 * stiffness * (slip * slip - t_slip * t_slip) if over else 0.0
        f_spring = stiffness * t_slip
        # sliding: the force holds the limit; the spring's excess over it is
        # booked to D_c as it grows and truncated at step start
        sliding = abs(f_spring) > cap
        f_applied = math.copysign(cap, t_slip) if sliding else f_spring
        t_dc = (f_applied - f_spring) * t_rate if sliding else 0.0
        damper = ct_coef * quarter
        # W_K' = 1/2 (dK/dt) d_t^2, dK/dt = K_coef d^-0.5 d_n' / 2
        t_wk = 0.25 * k_coef / root * rate_n * t_slip * t_slip
        if tangential:
            f_tangent = f_applied + damper * t_rate
            slip_rate = t_rate
            slip = t_slip
            booked = t_booked
            rate_dt = damper * t_rate * t_rate
            rate_dc = t_dc
            rate_wk = t_wk
            spring = 0.5 * stiffness * t_slip * t_slip
    return (f_normal, f_tangent, slip, slip_rate, booked, rate_dn, rate_dt, rate_dc, rate_wk,
            elastic, spring, history, rate_pl)


@jit(forceinline=True)
def pair_geometry(dx, dy, radius_i, radius_j, exact_arm):
    """touch, overlap [m], unit normal (nx, ny) from i to j, torque arms a_i, a_j [m] of a
    pair with (dx, dy) = s_j - s_i; a pair that does not touch gets harmless values."""
    dist_sq = dx * dx + dy * dy
    reach = radius_i + radius_j
    touch = not dist_sq >= reach * reach  # (a NaN state stays NaN)
    dist = math.sqrt(dist_sq if touch else 0.25 * reach * reach)
    overlap = reach - dist
    inverse = 1.0 / dist
    arm_i = radius_i - 0.5 * overlap if exact_arm else radius_i
    arm_j = radius_j - 0.5 * overlap if exact_arm else radius_j
    return touch, overlap, dx * inverse, dy * inverse, arm_i, arm_j


@jit(forceinline=True)
def pair_law(dx, dy, rvx, rvy, omega_i, omega_j, slip, history, radius_i, radius_j, hertz,
             k_coef, cn_coef, ct_coef, mu, yield_overlap, yield_force, plastic_slope, recovery,
             coulomb_total, exact_arm, truncate, branch_free, thornton=True):
    """A pair's geometry and law: (dx, dy) = s_j - s_i [m], (rvx, rvy) = v_i - v_j [m/s].

    Returns touch, overlap [m], the force on j (fx, fy) [N] (on i: minus it),
    the torque magnitudes a_i f_t, a_j f_t [N m] (each bead's spin derivative
    gets minus its own), then slip ... rate_pl as :func:`contact_law`. A pair
    that does not touch returns touch False and zeros (its slip and history
    unchanged).
    """
    touch, overlap, nx, ny, arm_i, arm_j = pair_geometry(dx, dy, radius_i, radius_j, exact_arm)
    f_n, f_t, slip_out, slip_rate, booked, r_dn, r_dt, r_dc, r_wk, pe, es, history_out, \
        r_pl = contact_law(overlap, nx, ny, rvx, rvy, arm_i * omega_i + arm_j * omega_j, slip,
                           history, hertz, k_coef, cn_coef, ct_coef, mu, yield_overlap,
                           yield_force, plastic_slope, recovery, coulomb_total, truncate,
                           branch_free, thornton)
    fx = f_n * nx - f_t * ny
    fy = f_n * ny + f_t * nx
    # one return of selects (two returns keep LLVM from vectorizing the lane loop)
    return (touch, overlap if touch else 0.0, fx if touch else 0.0, fy if touch else 0.0,
            arm_i * f_t if touch else 0.0, arm_j * f_t if touch else 0.0,
            slip_out if touch else slip, slip_rate if touch else 0.0,
            booked if touch else 0.0, r_dn if touch else 0.0, r_dt if touch else 0.0,
            r_dc if touch else 0.0, r_wk if touch else 0.0, pe if touch else 0.0,
            es if touch else 0.0, history_out if touch else history, r_pl if touch else 0.0)


@jit(forceinline=True)
def wall_law(x, y, vx, vy, omega, slip, history, radius, point_x, point_y, normal_x, normal_y,
             hertz, k_coef, cn_coef, ct_coef, mu, yield_overlap, yield_force, plastic_slope,
             recovery, coulomb_total, exact_arm, truncate, branch_free, thornton=True):
    """A bead-wall contact's geometry and law: bead at (x, y) [m] with velocity (vx, vy),
    wall through (point_x, point_y) with inward unit normal (normal_x, normal_y).

    Returns touch, overlap [m], the force (fx, fy) [N] the bead pushes the
    wall with (on the bead: minus it), the torque magnitude a f_t [N m], 0.0,
    then slip ... rate_pl as :func:`contact_law` (the layout of :func:`pair_law`).
    """
    dist = (x - point_x) * normal_x + (y - point_y) * normal_y
    overlap = radius - dist
    touch = not overlap <= 0.0
    overlap_safe = overlap if touch else radius
    nx = -normal_x  # from the centre towards the wall
    ny = -normal_y
    arm = radius - 0.5 * overlap_safe if exact_arm else radius
    f_n, f_t, slip_out, slip_rate, booked, r_dn, r_dt, r_dc, r_wk, pe, es, history_out, \
        r_pl = contact_law(overlap_safe, nx, ny, vx, vy, arm * omega, slip, history, hertz,
                           k_coef, cn_coef, ct_coef, mu, yield_overlap, yield_force,
                           plastic_slope, recovery, coulomb_total, truncate, branch_free,
                           thornton)
    fx = f_n * nx - f_t * ny
    fy = f_n * ny + f_t * nx
    return (touch, overlap if touch else 0.0, fx if touch else 0.0, fy if touch else 0.0,
            arm * f_t if touch else 0.0, 0.0, slip_out if touch else slip,
            slip_rate if touch else 0.0, booked if touch else 0.0, r_dn if touch else 0.0,
            r_dt if touch else 0.0, r_dc if touch else 0.0, r_wk if touch else 0.0,
            pe if touch else 0.0, es if touch else 0.0, history_out if touch else history,
            r_pl if touch else 0.0)


@jit(inline="always")
def pre_truncation_rates(slip_before, slip_after, slip_rate, overlap, rate_n, k_coef):
    """D_c' and W_K' of one contact at its untruncated slip minus those at its truncated one
    (velocity Verlet's ledger: granchan.kernels.verlet.truncation_rates).

    The evaluation truncates d_t first and then takes the rates at the limit
    (where a sliding contact's D_c' is 0); the trapezoid over the step ending
    there needs them at the slip the step reached, d_t', as RK4's stages see
    them: D_c' = (f_applied - K d_t') v_t with f_applied = K d_t (the limit),
    W_K' = 1/4 K_coef d_n^-0.5 d_n' d_t'^2.
    """
    root = math.sqrt(overlap)
    stiffness = k_coef * root
    extra_dc = stiffness * (slip_after - slip_before) * slip_rate
    extra_wk = 0.25 * k_coef / root * rate_n * (slip_before * slip_before
                                                - slip_after * slip_after)
    return extra_dc, extra_wk


# An evaluation's sums, in this order: the ledger rates D_n', D_t', D_c', W_K', W_p' [W]
# (dem.N_LEDGER of them, the ledger's order) and the elastic energies PE, E_s [J]
NO_SUMS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@jit(forceinline=True)
def add_sums(sums, r_dn, r_dt, r_dc, r_wk, r_pl, pe, es):
    """``sums`` (:data:`NO_SUMS`' layout) with one contact's terms added, each to its own."""
    return (sums[0] + r_dn, sums[1] + r_dt, sums[2] + r_dc, sums[3] + r_wk, sums[4] + r_pl,
            sums[5] + pe, sums[6] + es)


@jit(forceinline=True)
def row_step(pair_coef):
    """Pair c's coefficient row is c * row_step: 1, or 0 where one row serves every pair
    (identical particles: granchan.kernels.dem.ContactList)."""
    return 0 if pair_coef.shape[0] == 1 else 1


# these helpers compile in plastic's: their cache must follow its file
_jit.stamp_with_sources(globals(), plastic, _jit, sys.modules[__name__])
