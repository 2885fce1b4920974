"""Packings in space (``geometry.dimension = 3``; docs/geometries.md, "3D").

- ``sc``, ``fcc``, ``hcp``: ``geometry.cells = [nx, ny, nz]`` unit cells of a
  simple cubic, face-centred cubic or hexagonal close-packed lattice of beads
  of the [material] radius R, each touching its nearest neighbours exactly:

  - ``sc``: a cube of side 2R, one bead at (0, 0, 0);
  - ``fcc``: the conventional cube of side a = 2 sqrt(2) R, four beads at
    (0, 0, 0), (0, 1/2, 1/2), (1/2, 0, 1/2), (1/2, 1/2, 0) a; the closing
    faces (x, y or z = n a) are not added;
  - ``hcp``: the orthorhombic cell a x b x c = 2R x 2 sqrt(3) R x
    2 sqrt(8/3) R of four beads, close-packed layers in the x-y plane stacked
    ABAB along z: A at (0, 0, 0) and (1/2, 1/2, 0), B at (1/2, 1/6, 1/2) and
    (0, 2/3, 1/2) in units of (a, b, c).

  Cell (i, j, k) is the cell shifted by (i a, j b, k c), 0 <= i < nx, ... The
  sites are exact multiples of a step per axis (sc: 2R; fcc: a/2; hcp: a/2,
  b/6, c/2) and are numbered 1..B sorted by x, then y, then z. Particle 0,
  the striker, moves along +x on the line through the centre of the beads'
  y and z extent and starts just touching the first bead in its way.
  ``box_walls`` adds walls of the beads' material on the -y, +y, -z, +z and
  +x faces, touching the outermost beads (the -x face stays open for the
  striker); ``end = "wall"`` alone adds the +x one. Sensors ("auto"): the
  beads nearest the striker's line (perpendicular distance within 1e-9 R of
  the smallest), in order of x.
- Every planar kind with ``dimension = 3`` is its 2D packing lifted to the
  plane z = 0 (:func:`lift_to_space`).

Particle 0 is the striker; all neighbours start exactly touching (overlap 0).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from granchan.errors import ConfigError
from granchan.model.config import Config
from granchan.model.contact import normal_compliance, shear_compliance

# per kind: the step per axis in units of R, the cell in steps, the basis in steps
_LATTICES = {
    "sc": ((2.0, 2.0, 2.0), (1, 1, 1), ((0, 0, 0),)),
    "fcc": ((math.sqrt(2.0),) * 3, (2, 2, 2), ((0, 0, 0), (0, 1, 1), (1, 0, 1), (1, 1, 0))),
    "hcp": ((1.0, math.sqrt(3.0) / 3.0, math.sqrt(8.0 / 3.0)), (2, 6, 2),
            ((0, 0, 0), (1, 3, 0), (1, 1, 1), (0, 4, 1))),
}


def lattice_sites(kind: str, cells, radius: float) -> np.ndarray:
    """Bead centres (B, 3) [m] of ``cells`` = (nx, ny, nz) unit cells of a lattice of
    touching beads of ``radius``, sorted by x, then y, then z (module docstring)."""
    step, cell, basis = _LATTICES[kind]
    index = np.stack(np.meshgrid(*(np.arange(n) for n in cells), indexing="ij"), axis=-1)
    sites = (index.reshape(-1, 1, 3) * np.array(cell) + np.array(basis)).reshape(-1, 3)
    sites = sites[np.lexsort((sites[:, 2], sites[:, 1], sites[:, 0]))]
    return sites * (np.array(step) * radius)


def lattice3(config: Config):
    """kind = "fcc", "hcp", "sc": the striker and the lattice's beads, walls and sensors;
    returns what each builder of granchan.model.geometry does."""
    r = config.material.radius
    beads = lattice_sites(config.geometry.kind, config.geometry.cells, r)
    aim = striker_aim(beads)
    direction = np.array([1.0, 0.0, 0.0])
    radius = np.full(len(beads) + 1, r)
    position = np.vstack([place_striker(aim, direction, r, beads, radius[1:]), beads])
    n = len(position)
    velocity = np.zeros((n, 3))
    velocity[0, 0] = config.striker.velocity
    walls = box_walls(config, beads)
    sensors = 1 + line_beads(beads, aim, direction, r)
    return position, velocity, np.zeros((n, 3)), radius, np.full(n, config.bead_mass), \
        walls, sensors


def striker_aim(beads: np.ndarray) -> np.ndarray:
    """The point (3,) [m] the striker's line passes through: the packing's -x face
    (the smallest x) at the centre of the beads' y and z extent."""
    low, high = beads.min(axis=0), beads.max(axis=0)
    return np.array([low[0], 0.5 * (low[1] + high[1]), 0.5 * (low[2] + high[2])])


def line_beads(beads: np.ndarray, aim: np.ndarray, direction: np.ndarray,
               radius: float) -> np.ndarray:
    """Indices into ``beads`` (B, 3) of the beads nearest the line through ``aim`` along
    the unit ``direction``: perpendicular distance within 1e-9 ``radius`` of the
    smallest, in order along the line (ties in index order)."""
    offset = beads - aim
    along = offset @ direction
    distance = np.linalg.norm(offset - along[:, None] * direction, axis=1)
    nearest = np.flatnonzero(distance <= distance.min() + 1e-9 * radius)
    return nearest[np.argsort(along[nearest], kind="stable")]


def box_walls(config: Config, beads: np.ndarray) -> list:
    """Walls of the beads' material touching the outermost beads: on the -y, +y, -z, +z
    and +x faces with ``box_walls``, the +x face alone with ``end = "wall"``."""
    r = config.material.radius
    e, nu = config.material.youngs_modulus, config.material.poisson_ratio
    compliance = (normal_compliance(e, nu), shear_compliance(e, nu))
    low, high = beads.min(axis=0) - r, beads.max(axis=0) + r
    centre = 0.5 * (low + high)
    faces = []
    if config.geometry.box_walls:
        faces += [(axis, side) for axis in (1, 2) for side in (-1, 1)]
    if config.geometry.box_walls or config.geometry.end == "wall":
        faces.append((0, 1))
    walls = []
    for axis, side in faces:
        point, normal = centre.copy(), np.zeros(3)
        point[axis] = high[axis] if side > 0 else low[axis]
        normal[axis] = -float(side)  # into the packing
        walls.append((tuple(point), tuple(normal), *compliance))
    return walls


def place_striker(aim: np.ndarray, direction: np.ndarray, striker_radius: float,
                  centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Centre [m] of a striker moving along ``direction`` on the line through ``aim``,
    placed back along that line until it just touches the first bead in its way.

    centres: (B, D) [m], radii: (B,) [m] of the beads, D = 2 or 3. The centre is
    aim - s d with s the largest root of |aim - s d - c_j| = R_s + R_j over the
    beads the line passes within reach of.
    """
    offset = aim[None, :] - centres                       # (B, D)
    along = offset @ direction
    reach = striker_radius + radii
    disc = along**2 - np.einsum("ij,ij->i", offset, offset) + reach**2
    hit = disc >= 0.0
    if not hit.any():
        raise ConfigError("striker: its line of motion misses every bead")
    s = np.max(along[hit] + np.sqrt(disc[hit]))
    return aim - s * direction


def lift_to_space(packing):
    """A planar Packing as the same packing in space, in the plane z = 0: positions,
    velocities, wall points and normals get z = 0, a spin w about z becomes (0, 0, w);
    every other field is the planar packing's, bit for bit."""
    def lift(vectors):
        return np.ascontiguousarray(np.column_stack([vectors, np.zeros(len(vectors))]))

    omega = np.zeros((packing.size, 3))
    omega[:, 2] = packing.omega
    return replace(packing, position=lift(packing.position), velocity=lift(packing.velocity),
                   omega=omega, wall_point=lift(packing.wall_point),
                   wall_normal=lift(packing.wall_normal))
