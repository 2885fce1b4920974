"""The contact law in 3D: the 2D law's normal part, a 3-vector Mindlin spring.

The normal part (Hertz or Thornton, Tsuji's damper, never pulling) is the
2D law's own ``law.normal_law`` (:mod:`granchan.kernels.law`, :mod:`plastic`). The
tangential part is the 2D one with its scalar d_t made a 3-vector xi that
lives in the contact's tangent plane (docs/model.md, "3D"):

  u = (v_i - v_j) + (a_i w_i + a_j w_j) x n      the contact point's relative velocity
  v_t = u - (u.n) n                              the slip velocity (in the tangent plane)
  xi' = v_t - n (n'.xi)                          n' = -(I - n n)(v_i - v_j) / |s_j - s_i|

The second term turns xi with the normal: it keeps xi.n = 0 and |xi| is
changed by v_t alone (d|xi|^2/dt = 2 xi.v_t), the continuous form of
LAMMPS's "project onto the new tangent plane, keep the magnitude" (and of
the 2D law, whose scalar d_t turns with t implicitly: for planar motion the
two are the same equations). At the start of every step xi is also
projected onto the tangent plane with its magnitude kept when its normal
part exceeds 1e-12 of it (:data:`FRAME_TOLERANCE`), as LAMMPS does, so
round-off and the integrator's error cannot make it drift out of the plane; then the
Coulomb truncation |K xi| <= mu |F_n| scales it along itself, and the
removed spring energy is booked to D_c as in 2D.

Forces and torques (force on i = -F, on j = +F; torque on each bead
-a n x f_t with its own arm a):
  F = f_n n + f_t,  f_t = f_el + ct_coef d^0.25 v_t,
  f_el = K xi, or mu |F_n| xi / |xi| while |K xi| > mu |F_n| (sliding).
Ledger rates: D_t' = c_t |v_t|^2, D_c' = (f_el - K xi).v_t, W_K' = 1/2 K' |xi|^2.

Only scalars in and out (as law.py): helpers taking arrays pay reference
counting on every call.
"""

import math
import sys

from granchan.kernels import _jit, law, plastic
from granchan.kernels._jit import jit


# xi is turned into the tangent plane when its normal part exceeds this fraction (squared)
# of its length: 1e-12 of |xi|, far below any force's digits (LAMMPS turns it when
# |xi.n| K exceeds 1e-16 of the Coulomb limit, pair_granular.cpp's EPSILON)
FRAME_TOLERANCE = 1e-24


@jit(forceinline=True)
def project_slip(sx, sy, sz, nx, ny, nz):
    """xi projected onto the plane normal to n, with its magnitude kept (LAMMPS's frame
    update); xi unchanged when it is already in the plane to the last bit."""
    normal = sx * nx + sy * ny + sz * nz
    if normal == 0.0:
        return sx, sy, sz
    magnitude = math.sqrt(sx * sx + sy * sy + sz * sz)
    px = sx - normal * nx
    py = sy - normal * ny
    pz = sz - normal * nz
    projected = math.sqrt(px * px + py * py + pz * pz)
    scale = magnitude / projected if projected > 0.0 else 0.0
    return px * scale, py * scale, pz * scale


@jit(forceinline=True)
def contact_law3(overlap, inverse_distance, nx, ny, nz, rvx, rvy, rvz, wx, wy, wz, sx, sy, sz,
                 history, hertz, k_coef, cn_coef, ct_coef, mu, yield_overlap, yield_force,
                 plastic_slope, recovery, coulomb_total, truncate):
    """One touching contact's law in 3D (module docstring).

    overlap > 0 [m]; inverse_distance: 1 / |s_j - s_i| [1/m] (0 for a wall, whose
    normal does not turn); n from i to j (unit); rv = v_i - v_j [m/s];
    w = a_i w_i + a_j w_j [m/s]; xi = (sx, sy, sz) the stored tangential displacement
    [m]; history: Thornton's largest overlap [m]; hertz ... recovery: the
    coefficient row. ``truncate``: step start (project xi, truncate it at the
    Coulomb limit, raise the history).

    Returns the force on j (fx, fy, fz) [N], n x f_t (tx, ty, tz) [N] (bead k's
    torque is -a_k n x f_t), xi after the step-start update (3) [m], its rate (3)
    [m/s], the spring energy the truncation removed [J], the ledger rates
    (normal damping, tangential damping, sliding, W_K) [W], the elastic
    energies PE and E_s [J], the history [m] and the plastic work rate [W].
    """
    rate_n = rvx * nx + rvy * ny + rvz * nz
    root, quarter, f_normal, f_elastic, elastic, history, rate_dn, rate_pl = law.normal_law(
        overlap, rate_n, history, hertz, cn_coef, yield_overlap, yield_force, plastic_slope,
        recovery, truncate, True)
    fx = f_normal * nx
    fy = f_normal * ny
    fz = f_normal * nz
    tx = 0.0
    ty = 0.0
    tz = 0.0
    rate_x = 0.0
    rate_y = 0.0
    rate_z = 0.0
    booked = 0.0
    rate_dt = 0.0
    rate_dc = 0.0
    rate_wk = 0.0
    spring = 0.0
    if k_coef > 0.0:
        # u = rv + w x n; v_t = u - (u.n) n, and u.n = rv.n (w x n is normal to n)
        ux = rvx + wy * nz - wz * ny
        uy = rvy + wz * nx - wx * nz
        uz = rvz + wx * ny - wy * nx
        vtx = ux - rate_n * nx
        vty = uy - rate_n * ny
        vtz = uz - rate_n * nz
        stiffness = k_coef * root
        cap = mu * (f_normal if coulomb_total else f_elastic)
        squared = sx * sx + sy * sy + sz * sz
        length = 0.0
        if squared > 0.0:  # (a new contact's xi is 0: nothing to turn or truncate)
            if truncate:
                normal = sx * nx + sy * ny + sz * nz
                if normal * normal > FRAME_TOLERANCE * squared:
                    sx, sy, sz = project_slip(sx, sy, sz, nx, ny, nz)
                    squared = sx * sx + sy * sy + sz * sz
            length = math.sqrt(squared)
            if truncate and stiffness * length > cap:
                limit = cap / stiffness
                scale = limit / length
                booked = 0.5 * stiffness * (squared - limit * limit)
                sx *= scale
                sy *= scale
                sz *= scale
                squared = sx * sx + sy * sy + sz * sz
                length = math.sqrt(squared)
        f_spring = stiffness * length
        ex = stiffness * sx
        ey = stiffness * sy
        ez = stiffness * sz
        if f_spring > cap:  # sliding: the force holds the limit along xi
            scale = cap / f_spring
            ex *= scale
            ey *= scale
            ez *= scale
            rate_dc = (ex - stiffness * sx) * vtx + (ey - stiffness * sy) * vty \
                + (ez - stiffness * sz) * vtz
        damper = ct_coef * quarter
        ftx = ex + damper * vtx
        fty = ey + damper * vty
        ftz = ez + damper * vtz
        fx += ftx
        fy += fty
        fz += ftz
        tx = ny * ftz - nz * fty
        ty = nz * ftx - nx * ftz
        tz = nx * fty - ny * ftx
        # xi' = v_t - n (n'.xi), n' = -(rv - (rv.n) n) / dist; (rv - (rv.n) n).xi
        # is rv.xi - (rv.n)(n.xi)
        turn = -((rvx * sx + rvy * sy + rvz * sz)
                 - rate_n * (nx * sx + ny * sy + nz * sz)) * inverse_distance
        rate_x = vtx - nx * turn
        rate_y = vty - ny * turn
        rate_z = vtz - nz * turn
        rate_dt = damper * (vtx * vtx + vty * vty + vtz * vtz)
        # W_K' = 1/2 (dK/dt) |xi|^2, dK/dt = K_coef d^-0.5 d_n' / 2
        rate_wk = 0.25 * k_coef / root * rate_n * squared
        spring = 0.5 * stiffness * squared
    return (fx, fy, fz, tx, ty, tz, sx, sy, sz, rate_x, rate_y, rate_z, booked, rate_dn,
            rate_dt, rate_dc, rate_wk, elastic, spring, history, rate_pl)


@jit(forceinline=True)
def slip_rate3(nx, ny, nz, inverse_distance, rvx, rvy, rvz, wx, wy, wz, sx, sy, sz):
    """xi' [m/s] of a touching contact with unit normal n (from i to j), 1 / |s_j - s_i|
    (0 for a wall), relative velocity rv = v_i - v_j and w = a_i w_i + a_j w_j [m/s]
    (velocity Verlet's mid-step rate: kernels/verlet3.py)."""
    inverse = inverse_distance
    rate_n = rvx * nx + rvy * ny + rvz * nz
    vtx = rvx + wy * nz - wz * ny - rate_n * nx
    vty = rvy + wz * nx - wx * nz - rate_n * ny
    vtz = rvz + wx * ny - wy * nx - rate_n * nz
    turn = -((rvx * sx + rvy * sy + rvz * sz) - rate_n * (nx * sx + ny * sy + nz * sz)) \
        * inverse
    return vtx - nx * turn, vty - ny * turn, vtz - nz * turn


# these helpers compile in law's and plastic's: their cache must follow those files
_jit.stamp_with_sources(globals(), law, plastic, _jit, sys.modules[__name__])
