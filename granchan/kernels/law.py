"""The contact law: the one source of the pair and wall forces every kernel inlines.

Contact rows are ``[A, K_coef, cn_coef, ct_coef, mu]`` (granchan.model.contact).
In-plane axes are x and y; z is the spin axis (docs/model.md).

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

from granchan.kernels._jit import jit


@jit(inline="always")
def contact_law(overlap, nx, ny, rvx, rvy, spin, slip, hertz, k_coef, cn_coef, ct_coef, mu,
                coulomb_total, truncate, branch_free):
    """One touching contact's law (Eqs 3, 5, 9-12) given its geometry.

    overlap > 0 [m]; (nx, ny) the unit normal from i to j; (rvx, rvy) = v_i - v_j
    [m/s]; spin: (a_i w_i + a_j w_j), the rotational part of the slip rate
    [m/s]; slip: the stored tangential displacement d_t [m]; hertz ... mu: the
    contact's coefficient row. With ``truncate`` the step-start Coulomb
    truncation is applied to the slip first. ``branch_free`` (a constant at
    each call site) computes the tangential part also without K and selects
    zeros (for the ensemble kernel's vector lanes); the results are the same.
    Returns f_normal, f_tangent [N] (force on i is -f_n n - f_t t), the slip
    after truncation [m], its rate d_t' [m/s], the spring energy the
    truncation removed [J] (booked to D_c by the caller), the ledger rates
    (normal damping, tangential damping, sliding, W_K) [W] and the elastic
    energies PE, E_s [J].
    """
    tx = -ny
    ty = nx
    rate_n = rvx * nx + rvy * ny
    root = math.sqrt(overlap)
    quarter = math.sqrt(root)
    f_elastic = hertz * overlap * root
    f_normal = f_elastic + cn_coef * quarter * rate_n
    f_normal = 0.0 if f_normal < 0.0 else f_normal  # a contact never pulls
    rate_dn = (f_normal - f_elastic) * rate_n
    elastic = 0.4 * f_elastic * overlap  # 2/5 A d^2.5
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
            elastic, spring)


@jit(inline="always")
def pair_law(dx, dy, rvx, rvy, omega_i, omega_j, slip, radius_i, radius_j, hertz, k_coef,
             cn_coef, ct_coef, mu, coulomb_total, exact_arm, truncate, branch_free):
    """A pair's geometry and law: (dx, dy) = s_j - s_i [m], (rvx, rvy) = v_i - v_j [m/s].

    Returns touch, overlap [m], the force on j (fx, fy) [N] (on i: minus it),
    the torque magnitudes a_i f_t, a_j f_t [N m] (each bead's spin derivative
    gets minus its own), then slip ... spring as :func:`contact_law`. A pair
    that does not touch returns touch False and zeros (its slip unchanged).
    """
    dist_sq = dx * dx + dy * dy
    reach = radius_i + radius_j
    touch = not dist_sq >= reach * reach  # (a NaN state stays NaN)
    dist = math.sqrt(dist_sq if touch else 0.25 * reach * reach)
    overlap = reach - dist
    inverse = 1.0 / dist
    nx = dx * inverse
    ny = dy * inverse
    arm_i = radius_i - 0.5 * overlap if exact_arm else radius_i
    arm_j = radius_j - 0.5 * overlap if exact_arm else radius_j
    f_n, f_t, slip_out, slip_rate, booked, r_dn, r_dt, r_dc, r_wk, pe, es = contact_law(
        overlap, nx, ny, rvx, rvy, arm_i * omega_i + arm_j * omega_j, slip, hertz, k_coef,
        cn_coef, ct_coef, mu, coulomb_total, truncate, branch_free)
    fx = f_n * nx - f_t * ny
    fy = f_n * ny + f_t * nx
    # one return of selects (two returns keep LLVM from vectorizing the lane loop)
    return (touch, overlap if touch else 0.0, fx if touch else 0.0, fy if touch else 0.0,
            arm_i * f_t if touch else 0.0, arm_j * f_t if touch else 0.0,
            slip_out if touch else slip, slip_rate if touch else 0.0,
            booked if touch else 0.0, r_dn if touch else 0.0, r_dt if touch else 0.0,
            r_dc if touch else 0.0, r_wk if touch else 0.0, pe if touch else 0.0,
            es if touch else 0.0)


@jit(inline="always")
def wall_law(x, y, vx, vy, omega, slip, radius, point_x, point_y, normal_x, normal_y, hertz,
             k_coef, cn_coef, ct_coef, mu, coulomb_total, exact_arm, truncate, branch_free):
    """A bead-wall contact's geometry and law: bead at (x, y) [m] with velocity (vx, vy),
    wall through (point_x, point_y) with inward unit normal (normal_x, normal_y).

    Returns touch, overlap [m], the force (fx, fy) [N] the bead pushes the
    wall with (on the bead: minus it), the torque magnitude a f_t [N m], 0.0,
    then slip ... spring as :func:`contact_law` (the layout of :func:`pair_law`).
    """
    dist = (x - point_x) * normal_x + (y - point_y) * normal_y
    overlap = radius - dist
    touch = not overlap <= 0.0
    overlap_safe = overlap if touch else radius
    nx = -normal_x  # from the centre towards the wall
    ny = -normal_y
    arm = radius - 0.5 * overlap_safe if exact_arm else radius
    f_n, f_t, slip_out, slip_rate, booked, r_dn, r_dt, r_dc, r_wk, pe, es = contact_law(
        overlap_safe, nx, ny, vx, vy, arm * omega, slip, hertz, k_coef, cn_coef, ct_coef, mu,
        coulomb_total, truncate, branch_free)
    fx = f_n * nx - f_t * ny
    fy = f_n * ny + f_t * nx
    return (touch, overlap if touch else 0.0, fx if touch else 0.0, fy if touch else 0.0,
            arm * f_t if touch else 0.0, 0.0, slip_out if touch else slip,
            slip_rate if touch else 0.0, booked if touch else 0.0, r_dn if touch else 0.0,
            r_dt if touch else 0.0, r_dc if touch else 0.0, r_wk if touch else 0.0,
            pe if touch else 0.0, es if touch else 0.0)
