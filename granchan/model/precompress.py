"""Static precompression: the packing relaxed under a load before the striker arrives.

``[precompression] force = F`` (or ``displacement = D``) loads the packing
through its end wall (``geometry.end = "wall"``): the wall is moved in until
it pushes on the last beads with a total force F along -x (or by D), while a
fixed *stop*, a wall at x = min(x_k - R_k) with its normal along +x, holds the
first beads. The striker passes through the stop (think of a collar whose
hole is wider than the striker's path; in the time loop the stop has no
contact with particle 0) and starts just touching the first bead in its way.

What is solved is the *static* equilibrium of the frictionless Hertz packing
(Eq 3 with c_n = 0): every bead's net force zero and the end wall carrying F.
It is not relaxed dynamically; there is no damping to tune and no residual
motion. The tangential springs start unloaded (d_t = 0), as if the load had
been applied without friction. Chains (all beads on y = 0) have the exact
solution: every contact carries F, so its overlap is (F / A_c)^(2/3). Other
packings are solved by Newton's method on the total potential
sum 2/5 A d^2.5 - F u (u: how far the end wall moved in) with a
Levenberg shift and a backtracking line search, to a residual force below
``TOLERANCE`` F on every bead.

A planar kind in space (``geometry.dimension = 3``: the packing lifted to
z = 0) is relaxed in its plane, as the 2D packing, and lifted back: the same
numbers as in 2D. The 3D lattices are not relaxed (a config error).

During the striker run both the stop and the end wall stay where the
relaxation left them: the kernels have no body forces, so a constant force on
the last beads is represented by the wall that carries it. Statically the two
are the same; dynamically a fixed wall reflects an arriving pulse as a
compression (a constant force reflects it like a free end), which matters
only once the pulse reaches the end.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from granchan.model.config import Config
from granchan.model.contact import HERTZ, normal_compliance, shear_compliance, pair_coefficients, \
    wall_coefficients
from granchan.errors import ConfigError, SimulationError
from granchan.model.geometry import Packing, place_striker
from granchan.model.geometry3 import lift_to_space
from granchan.kernels.neighbors import build_pairs

TOLERANCE = 1e-9   # residual force on any bead, as a fraction of the load
MAX_ITERATIONS = 200


def precompress(packing: Packing, config: Config) -> Packing:
    """The packing relaxed under ``[precompression]``; unchanged when there is none.

    A packing already relaxed (``static_load > 0``) is returned as it is.
    """
    pre = config.resolved.get("precompression", {})
    force, displacement = pre.get("force") or 0.0, pre.get("displacement") or 0.0
    if packing.static_load > 0.0 or (force == 0.0 and displacement == 0.0):
        return packing
    if packing.dimension == 3:  # a planar kind in space: relaxed in its plane
        return lift_to_space(precompress(_flattened(packing, config), config))
    end = _end_wall(packing, config)
    stop_x = float(np.min(packing.position[1:, 0] - packing.radius[1:]))
    m = config.material
    wall_point = np.vstack([packing.wall_point, [[stop_x, 0.0]]])
    wall_normal = np.vstack([packing.wall_normal, [[1.0, 0.0]]])
    wall_nc = np.append(packing.wall_normal_compliance,
                        normal_compliance(m.youngs_modulus, m.poisson_ratio))
    wall_sc = np.append(packing.wall_shear_compliance,
                        shear_compliance(m.youngs_modulus, m.poisson_ratio))
    # the stop is of the beads' material (as its compliance above)
    wall_yield = np.append(packing.wall_yield_pressure,
                           config.resolved["material"].get("yield_pressure") or np.inf)
    passes = np.append(packing.wall_passes_striker
                       if packing.wall_passes_striker is not None
                       else np.zeros(len(packing.wall_point), bool), True)
    staged = dataclasses.replace(packing, wall_point=wall_point, wall_normal=wall_normal,
                                 wall_normal_compliance=wall_nc, wall_shear_compliance=wall_sc,
                                 wall_passes_striker=passes, wall_yield_pressure=wall_yield)
    on_axis = np.all(packing.position[1:, 1] == 0.0)
    solve = solve_chain if on_axis else solve_packing
    beads, shift, load = solve(staged, end, force=force, displacement=displacement,
                               source=config.source)
    position = packing.position.copy()
    position[1:] = beads
    wall_point = wall_point.copy()
    wall_point[end] += shift * wall_normal[end]
    speed = np.linalg.norm(packing.velocity[0])
    direction = packing.velocity[0] / speed if speed > 0.0 else np.array([1.0, 0.0])
    position[0] = place_striker(position[0], direction, packing.radius[0], beads,
                                packing.radius[1:])
    return dataclasses.replace(staged, position=position, wall_point=wall_point,
                               static_load=float(load))


def _flattened(packing: Packing, config: Config) -> Packing:
    """A 3D packing lying in the plane z = 0 (a planar kind lifted by geometry3) as the
    2D packing it was; a ConfigError for one that does not lie in that plane."""
    spin = np.asarray(packing.omega)
    if (np.any(packing.position[:, 2] != 0.0) or np.any(packing.velocity[:, 2] != 0.0)
            or np.any(spin[:, :2] != 0.0) or np.any(packing.wall_normal[:, 2] != 0.0)):
        raise ConfigError(f"{config.source}: [precompression]: the 3D packing does not lie in "
                          "the plane z = 0; expected a planar kind (chain, hex-channel, "
                          "hex-packing, square)")
    flat = lambda v: np.ascontiguousarray(np.asarray(v)[:, :2])  # noqa: E731
    return dataclasses.replace(packing, position=flat(packing.position),
                               velocity=flat(packing.velocity),
                               omega=np.ascontiguousarray(spin[:, 2]),
                               wall_point=flat(packing.wall_point),
                               wall_normal=flat(packing.wall_normal))


def _end_wall(packing: Packing, config: Config) -> int:
    """Index of the end wall: normal along -x, the furthest along x."""
    candidates = [k for k in range(len(packing.wall_normal))
                  if np.allclose(packing.wall_normal[k], (-1.0, 0.0))]
    if not candidates:
        raise ConfigError(f"{config.source}: precompression: the packing has no end wall; "
                          'expected geometry.end = "wall"')
    return max(candidates, key=lambda k: packing.wall_point[k, 0])


def _hertz(packing: Packing, i, j):
    return pair_coefficients(packing.radius, packing.mass, packing.youngs_modulus,
                             packing.poisson_ratio, np.asarray(i), np.asarray(j),
                             tangential=False, friction=0.0, axial_damping=0.0,
                             rotational_damping=0.0, damping_mass="bead")[:, HERTZ]


def _wall_hertz(packing: Packing, particle, wall):
    return wall_coefficients(packing.radius, packing.mass, packing.youngs_modulus,
                             packing.poisson_ratio, packing.wall_normal_compliance,
                             packing.wall_shear_compliance, np.asarray(particle),
                             np.asarray(wall), tangential=False, friction=0.0,
                             axial_damping=0.0, rotational_damping=0.0, wall_stiffness="paper",
                             wall_damping=False)[:, HERTZ]


def solve_chain(packing: Packing, end: int, *, force: float, displacement: float,
                source: str = "<config>"):
    """Exact equilibrium of beads 1..N on y = 0 between the stop (the last wall) and ``end``.

    Every contact, the stop's and the end wall's included, carries the same
    force F with overlap (F / A_c)^(2/3). Given a displacement D instead, F
    follows from sum_c (F / A_c)^(2/3) = D - (total gap).
    Returns bead centres (N, 2) [m], the end wall's shift along its normal [m]
    and F [N].
    """
    n = packing.size
    r = packing.radius
    stop = len(packing.wall_point) - 1
    beads = np.arange(1, n)
    a_pairs = _hertz(packing, beads[:-1], beads[1:])
    a_stop = _wall_hertz(packing, [1], [stop])[0]
    a_end = _wall_hertz(packing, [n - 1], [end])[0]
    stop_x = packing.wall_point[stop, 0]
    end_x = packing.wall_point[end, 0]
    if force == 0.0:
        gaps = np.sum(np.diff(packing.position[1:, 0]) - (r[1:-1] + r[2:]))
        compliance = np.sum(a_pairs ** (-2.0 / 3.0)) + a_stop ** (-2.0 / 3.0) \
            + a_end ** (-2.0 / 3.0)
        closing = displacement - gaps
        if closing <= 0.0:
            raise ConfigError(f"{source}: precompression.displacement: {displacement:g} m "
                              f"does not close the chain's gaps ({gaps:g} m in all); "
                              "expected more")
        force = (closing / compliance) ** 1.5
    overlap = lambda a: (force / a) ** (2.0 / 3.0)  # noqa: E731
    x = np.empty(n - 1)
    x[0] = stop_x + r[1] - overlap(a_stop)
    x[1:] = x[0] + np.cumsum(r[1:-1] + r[2:] - overlap(a_pairs))
    wall_x = x[-1] + r[-1] - overlap(a_end)
    shift = end_x - wall_x  # the end wall's normal is -x: moving in is +shift
    return np.column_stack([x, np.zeros(n - 1)]), shift, force


def solve_packing(packing: Packing, end: int, *, force: float, displacement: float,
                  source: str = "<config>"):
    """Static equilibrium of beads 1..N (2D) between the walls, the end wall loaded.

    Minimises Pi(s, u) = sum_contacts 2/5 A d^2.5 - F u over the bead centres
    s and the end wall's shift u along its normal (u = D fixed for a
    displacement). Returns bead centres (N, 2) [m], u [m], and the end wall's
    force [N].
    """
    problem = _Potential(packing, end, force if force > 0.0 else None)
    n_beads = packing.size - 1
    z = _initial_guess(problem, force, displacement)
    if force == 0.0:
        problem.fixed_shift = displacement
    lam = 0.0
    converged = False
    for _ in range(MAX_ITERATIONS):
        energy, grad, hess = problem.evaluate(z)
        scale = max(force, problem.end_force(z), 1e-300)
        if np.max(np.abs(grad)) <= TOLERANCE * scale:
            converged = True
            break
        step, lam = _levenberg_step(hess, grad, lam)
        t = 1.0
        # Near the solution the energy changes by less than its round-off:
        # there a step is judged by the residual force instead.
        round_off = abs(grad @ step) < 1e-12 * max(abs(energy), 1e-300)
        while t > 1e-12:
            trial = z + t * step
            if round_off:
                if np.max(np.abs(problem.evaluate(trial)[1])) < np.max(np.abs(grad)):
                    break
            elif problem.evaluate(trial, energy_only=True) <= energy + 1e-4 * t * (grad @ step):
                break
            t *= 0.5
        z = z + t * step
        lam = lam * 0.3 if t == 1.0 else max(lam * 4.0, 1e-12 * np.max(np.abs(np.diag(hess))))
    if not converged:
        raise SimulationError(f"{source}: precompression: the static equilibrium did not "
                              f"converge in {MAX_ITERATIONS} Newton steps (largest residual "
                              f"force {np.max(np.abs(grad)):.3g} N)")
    beads = z[:2 * n_beads].reshape(n_beads, 2)
    return beads, problem.shift(z), problem.end_force(z)


def _levenberg_step(hess, grad, lam):
    """Solve (H + lam I) dz = -g, raising lam until H + lam I is positive definite."""
    diag_scale = max(np.max(np.abs(np.diag(hess))), 1e-300)
    lam = max(lam, 1e-12 * diag_scale)
    identity = np.eye(len(grad))
    while True:
        try:
            factor = np.linalg.cholesky(hess + lam * identity)
            step = -np.linalg.solve(factor.T, np.linalg.solve(factor, grad))
            return step, lam
        except np.linalg.LinAlgError:
            lam *= 10.0


def _initial_guess(problem: "_Potential", force: float, displacement: float) -> np.ndarray:
    """Affine compression along x towards the stop, sized to carry the load."""
    from scipy.optimize import brentq

    p = problem.packing
    beads = p.position[1:].copy()
    stop_x = p.wall_point[problem.stop, 0]
    length = p.wall_point[problem.end, 0] - stop_x

    def state(strain):
        squeezed = beads.copy()
        squeezed[:, 0] = stop_x + (beads[:, 0] - stop_x) * (1.0 - strain)
        return np.append(squeezed.ravel(), strain * length)

    if force > 0.0:
        strain = brentq(lambda e: problem.end_force(state(e)) - force, 0.0, 0.05,
                        xtol=1e-14)
    else:
        strain = displacement / length
    return state(strain)


class _Potential:
    """Pi = sum 2/5 A d^2.5 - F u with its gradient and Hessian (dense).

    Unknowns z = [s_1x, s_1y, ..., s_Nx, s_Ny, u]; the striker is left out.
    Pairs are the bead pairs closer than a tenth of the smallest radius.
    """

    def __init__(self, packing: Packing, end: int, force: float | None):
        self.packing = packing
        self.end = end
        self.stop = len(packing.wall_point) - 1
        self.force = force or 0.0
        self.fixed_shift = None
        beads = packing.position[1:]
        radius = packing.radius[1:]
        i, j = build_pairs(np.ascontiguousarray(beads), radius, 0.1 * float(radius.min()))
        self.i, self.j = i, j
        self.a_pair = _hertz(packing, i + 1, j + 1)
        self.reach = radius[i] + radius[j]
        n = len(radius)
        walls = np.arange(len(packing.wall_point))
        self.wall_bead = np.repeat(np.arange(n), len(walls))
        self.wall = np.tile(walls, n)
        self.a_wall = _wall_hertz(packing, self.wall_bead + 1, self.wall)
        self.radius = radius
        self.n = n

    def shift(self, z):
        return z[-1] if self.fixed_shift is None else self.fixed_shift

    def _wall_overlap(self, z):
        p = self.packing
        s = z[:2 * self.n].reshape(self.n, 2)
        point = p.wall_point[self.wall].copy()
        normal = p.wall_normal[self.wall]
        moving = self.wall == self.end
        point[moving] += self.shift(z) * normal[moving]
        dist = np.einsum("ij,ij->i", s[self.wall_bead] - point, normal)
        return self.radius[self.wall_bead] - dist, normal, moving

    def end_force(self, z) -> float:
        d, _, moving = self._wall_overlap(z)
        d = np.maximum(d[moving], 0.0)
        return float(np.sum(self.a_wall[moving] * d**1.5))

    def evaluate(self, z, energy_only=False):
        n = self.n
        s = z[:2 * n].reshape(n, 2)
        delta = s[self.j] - s[self.i]
        dist = np.linalg.norm(delta, axis=1)
        d = np.maximum(self.reach - dist, 0.0)
        dw, normal, moving = self._wall_overlap(z)
        dw = np.maximum(dw, 0.0)
        energy = 0.4 * np.sum(self.a_pair * d**2.5) + 0.4 * np.sum(self.a_wall * dw**2.5) \
            - self.force * self.shift(z)
        if energy_only:
            return energy
        size = 2 * n + 1
        grad = np.zeros(size)
        hess = np.zeros((size, size))
        unit = delta / dist[:, None]
        f, k = self.a_pair * d**1.5, 1.5 * self.a_pair * np.sqrt(d)
        outer = unit[:, :, None] * unit[:, None, :]
        block = k[:, None, None] * outer - (f / dist)[:, None, None] * (np.eye(2) - outer)
        for c in np.flatnonzero(d > 0.0):
            a, b = 2 * self.i[c], 2 * self.j[c]
            grad[a:a + 2] += f[c] * unit[c]
            grad[b:b + 2] -= f[c] * unit[c]
            hess[a:a + 2, a:a + 2] += block[c]
            hess[b:b + 2, b:b + 2] += block[c]
            hess[a:a + 2, b:b + 2] -= block[c]
            hess[b:b + 2, a:a + 2] -= block[c]
        fw, kw = self.a_wall * dw**1.5, 1.5 * self.a_wall * np.sqrt(dw)
        for c in np.flatnonzero(dw > 0.0):
            a = 2 * self.wall_bead[c]
            grad[a:a + 2] -= fw[c] * normal[c]
            hess[a:a + 2, a:a + 2] += kw[c] * np.outer(normal[c], normal[c])
            if moving[c]:
                grad[-1] += fw[c]
                hess[a:a + 2, -1] -= kw[c] * normal[c]
                hess[-1, a:a + 2] -= kw[c] * normal[c]
                hess[-1, -1] += kw[c]
        grad[-1] -= self.force
        if self.fixed_shift is not None:  # u is not an unknown: freeze it
            grad[-1] = 0.0
            hess[-1, :] = 0.0
            hess[:, -1] = 0.0
            hess[-1, -1] = 1.0
        return energy, grad, hess


def linear_sound_speed(force: float, hertz: float, radius: float, mass: float) -> float:
    """c0 = 2R sqrt(k_lin/m) [m/s] of a chain of identical beads under a static force F.

    k_lin = dF/dd = 3/2 A d0^0.5 with d0 = (F/A)^(2/3) (Nesterenko, Dynamics of
    Heterogeneous Materials, 2001, Sec. 1.1): the long-wave speed of the
    linearised chain of spacing 2R (the spacing's change, d0, is left out).
    """
    overlap = (force / hertz) ** (2.0 / 3.0)
    return 2.0 * radius * math.sqrt(1.5 * hertz * math.sqrt(overlap) / mass)
