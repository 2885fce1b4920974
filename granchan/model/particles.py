"""kind = "particles": explicit beads and walls (granchan.model.geometry's builder for it),
and the check that such a packing starts without overlaps."""

from __future__ import annotations

import math

import numpy as np

from granchan.errors import ConfigError
from granchan.model.config import Config
from granchan.model.contact import normal_compliance, shear_compliance


def particles(config: Config):
    """kind = "particles": the [[geometry.particle]] beads (of the [material]) and the
    [[geometry.wall]] walls; returns what each builder of granchan.model.geometry does."""
    material = config.material
    density = config.bead_mass / (4.0 / 3.0 * math.pi * material.radius**3)
    tables = config.geometry.particle
    radius = np.array([t["radius"] or material.radius for t in tables])
    mass = np.array([t["mass"] if t["mass"] is not None
                     else density * 4.0 / 3.0 * math.pi * r**3
                     for t, r in zip(tables, radius)])
    position = np.array([t["position"] for t in tables], dtype=float)
    velocity = np.array([t["velocity"] for t in tables], dtype=float)
    omega = np.array([t["omega"] for t in tables], dtype=float)
    walls = []
    for wall in config.geometry.wall:
        if wall["rigid"]:
            compliance = (0.0, 0.0)
            yield_pressure = math.inf  # a rigid wall does not yield
        else:
            e = wall["youngs_modulus"] or material.youngs_modulus
            nu = material.poisson_ratio if wall["poisson_ratio"] is None else wall["poisson_ratio"]
            compliance = (normal_compliance(e, nu), shear_compliance(e, nu))
            yield_pressure = (wall["yield_pressure"]
                              or config.resolved["material"].get("yield_pressure") or math.inf)
        walls.append((tuple(wall["point"]), tuple(wall["normal"]), *compliance, yield_pressure))
    return position, velocity, omega, radius, mass, walls, []


def check_no_overlap(packing, config: Config) -> None:
    """Particles may touch but not overlap at t = 0 (a tolerance of 1e-9 R)."""
    if config.geometry.kind != "particles" or packing.size > 2000:
        return
    pos, r = packing.position, packing.radius
    tol = 1e-9 * r.min()
    gap = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2) - (r[:, None] + r[None, :])
    np.fill_diagonal(gap, np.inf)
    i, j = np.unravel_index(np.argmin(gap), gap.shape)
    if gap[i, j] < -tol:
        raise ConfigError(f"{config.source}: geometry.particle: particles {min(i, j)} and "
                          f"{max(i, j)} overlap by {-gap[i, j]:.3g} m at t = 0; expected "
                          "touching or separated beads")
    for k in range(len(packing.wall_normal)):
        dist = (pos - packing.wall_point[k]) @ packing.wall_normal[k] - r
        if dist.min() < -tol:
            p = int(np.argmin(dist))
            raise ConfigError(f"{config.source}: geometry.wall[{k}]: particle {p} overlaps the "
                              f"wall by {-dist.min():.3g} m at t = 0")
