"""Config -> Packing: the arrays a simulation starts from.

A :class:`Packing` holds per-particle arrays (particle 0 is the striker) and
the walls. Geometries (MODEL.md, "Geometries"):

- ``chain``: the striker at x = -2R, beads 1..N at x = 2R (k - 1), y = 0;
  sensors at beads 1, 4, 7, ... (the (3n-2)th). ``end = "wall"`` adds a wall
  touching the last bead.
- ``hex-channel``: units of one neck bead at (x, 0) and a pair at
  (x + sqrt(3) R, +-R), the next neck at x + 2 sqrt(3) R; side walls at
  y = +-2R; bead numbering neck, upper, lower, neck, ...; sensors at the neck
  beads. The striker sits at (-2R, 0), touching the first neck bead.
- ``particles``: explicit ``[[geometry.particle]]`` and ``[[geometry.wall]]``.
- ``hex-packing``: the 1-2-1 channel widened, a rectangular hexagonal packing
  of ``columns`` close-packed columns along x (pitch sqrt(3) R), narrow
  (``rows - 1`` beads) and wide (``rows`` beads) alternating, starting with a
  narrow one; in a column of c beads they sit at y = (c - 1 - 2m) R,
  m = 0..c-1, numbered column by column, top to bottom. Side walls at
  y = +-rows R touch the wide columns. The striker sits on the centre line
  y = 0 touching the first column: at (-2R, 0) when rows is even (head-on on
  the centre bead), at (-sqrt(3) R, 0) when rows is odd (on the lattice
  site, touching the two centre beads). Sensors: the beads on the centre
  line, in order along x. ``rows = 2`` is the ``hex-channel`` bead for bead.
- ``hex-channel`` with ``pattern = "p-q-p"`` (q = p +- 1, e.g. "2-3-2"):
  columns of p and q beads alternating at x = k sqrt(3) R, y = (c - 1 - 2m) R
  in a column of c beads (top to bottom), side walls at y = +-max(p, q) R
  touching the widest columns; sensors: the beads on the centre line y = 0.
- ``square``: ``rows`` x ``columns`` beads at (2R c, (rows - 1 - 2m) R),
  numbered column by column, top to bottom; side walls at y = +-rows R;
  sensors: the centre row (rows odd) or the row at y = +R (rows even).

Beyond the paper (docs/geometries.md): per-bead materials
(``geometry.bead_materials``, ``[[geometry.defect]]``), chain radii
(``bead_radii``, ``taper``, ``radius_spread``) and gaps (``max_gap``) drawn
from ``numpy.random.default_rng(geometry.seed)`` (radii first, then gaps),
and a striker of another material, radius, mass or direction: it moves along
(cos a, sin a) on the line through the origin (the centre of the first
column) and starts just touching the first bead in its way.

With ``geometry.dimension = 3`` (granchan.model.geometry3): the 3D lattices
``fcc``, ``hcp`` and ``sc``, ``particles`` with 3-vectors, and every other
kind lifted to the plane z = 0.

All neighbours start exactly touching (overlap 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from granchan.model.config import Config
from granchan.model.schema import hex_pattern_columns
from granchan.model.contact import normal_compliance, shear_compliance
from granchan.model.geometry3 import lattice3, lift_to_space, place_striker, striker_aim
from granchan.model.particles import check_no_overlap, particles
from granchan.errors import ConfigError


@dataclass(frozen=True)
class Packing:
    """Initial state of a simulation. Particle 0 is the striker.

    position, velocity: (N, D) [m, m/s], D = :attr:`dimension` (2 or 3); omega: (N,)
    [rad/s] about z in 2D, (N, 3) in 3D; radius, mass, inertia: (N,) [m, kg, kg m^2];
    youngs_modulus, poisson_ratio: (N,) [Pa, -]; wall_point, wall_normal: (W, D)
    [m, unit, pointing into the domain]; wall_normal_compliance = (1-nu^2)/E and
    wall_shear_compliance = (2-nu)/G: (W,) [1/Pa], 0 for rigid walls;
    sensors: (S,) particle indices; material_index: (N,) index into
    material_names (granchan.model.materials); wall_passes_striker: (W,) bool, True
    for a wall the striker does not touch (the precompression stop);
    static_load: [N] the static load the packing was relaxed under
    (granchan.model.precompress), 0 for a barely-touching packing.
    yield_pressure: (N,) and wall_yield_pressure: (W,) [Pa], Thornton's p_y
    (inf: does not yield, e.g. a rigid wall; None given: all inf).
    """

    position: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    youngs_modulus: np.ndarray
    poisson_ratio: np.ndarray
    wall_point: np.ndarray
    wall_normal: np.ndarray
    wall_normal_compliance: np.ndarray
    wall_shear_compliance: np.ndarray
    sensors: np.ndarray
    material_index: np.ndarray | None = None
    material_names: tuple = ("default",)
    wall_passes_striker: np.ndarray | None = None
    static_load: float = 0.0
    yield_pressure: np.ndarray | None = None
    wall_yield_pressure: np.ndarray | None = None

    def __post_init__(self):
        if self.yield_pressure is None:  # a packing made without plasticity: no yield
            object.__setattr__(self, "yield_pressure", np.full(len(self.radius), np.inf))
        if self.wall_yield_pressure is None:
            object.__setattr__(self, "wall_yield_pressure",
                               np.full(len(self.wall_point), np.inf))

    @property
    def size(self) -> int:
        return len(self.radius)

    @property
    def dimension(self) -> int:
        """2 (the plane) or 3 (space): the length of a position."""
        return self.position.shape[1]


def build_packing(config: Config) -> Packing:
    """The packing a config describes (see the module docstring)."""
    kind, dimension = config.geometry.kind, config.geometry.dimension
    builders = {"chain": _chain, "hex-channel": _hex_channel, "particles": particles,
                "hex-packing": _hex_packing, "square": _square,
                "fcc": lattice3, "hcp": lattice3, "sc": lattice3}
    position, velocity, omega, radius, mass, walls, auto_sensors = builders[kind](config)
    space = position.shape[1]  # 3 for the 3D builders; the planar ones are lifted below
    material = config.material
    n = len(radius)
    youngs = np.full(n, material.youngs_modulus)
    poisson = np.full(n, material.poisson_ratio)
    material_index, material_names = np.zeros(n, np.int64), ("default",)
    default_yield = config.resolved["material"].get("yield_pressure") or math.inf
    yield_pressure = np.full(n, default_yield)
    if kind != "particles":
        position, velocity, radius, mass, youngs, poisson, material_index, material_names, \
            yield_pressure = _assign_materials(config, position, velocity, radius, mass, walls)
    wall_point = np.array([w[0] for w in walls], dtype=float).reshape(-1, space)
    wall_normal = np.array([w[1] for w in walls], dtype=float).reshape(-1, space)
    if len(wall_normal):
        wall_normal /= np.linalg.norm(wall_normal, axis=1)[:, None]
    wall_nc = np.array([w[2] for w in walls], dtype=float)
    wall_sc = np.array([w[3] for w in walls], dtype=float)
    # a wall of the beads' material yields as it does; [[geometry.wall]] may say otherwise
    wall_yield = np.array([w[4] if len(w) > 4 else default_yield for w in walls], dtype=float)
    beads = config.sensors.beads
    sensors = np.array(auto_sensors if beads == "auto" else beads, dtype=np.int64)
    packing = Packing(
        position=np.ascontiguousarray(position, dtype=float),
        velocity=np.ascontiguousarray(velocity, dtype=float),
        omega=np.ascontiguousarray(omega, dtype=float),
        radius=radius, mass=mass, inertia=0.4 * mass * radius**2,
        youngs_modulus=youngs, poisson_ratio=poisson,
        wall_point=wall_point, wall_normal=wall_normal,
        wall_normal_compliance=wall_nc, wall_shear_compliance=wall_sc,
        sensors=sensors, material_index=material_index, material_names=material_names,
        wall_passes_striker=np.zeros(len(walls), dtype=bool),
        yield_pressure=yield_pressure, wall_yield_pressure=wall_yield,
    )
    check_no_overlap(packing, config)
    return lift_to_space(packing) if dimension == 3 and space == 2 else packing


def _material_wall(config: Config):
    """Compliances of a wall of the beads' material (the paper's assumption)."""
    e, nu = config.material.youngs_modulus, config.material.poisson_ratio
    return normal_compliance(e, nu), shear_compliance(e, nu)


def _chain(config: Config):
    r = config.material.radius
    n = config.geometry.beads + 1
    radius, gaps = chain_radii_and_gaps(config)
    if np.all(radius == r) and not gaps.any():
        x = 2.0 * r * (np.arange(n) - 1.0)  # the paper's chain, bit for bit
    else:
        x = np.zeros(n)
        x[2:] = np.cumsum(radius[1:-1] + radius[2:] + gaps)
        x[0] = -(r + radius[1])  # the default striker touching bead 1
    position = np.column_stack([x, np.zeros(n)])
    velocity = np.zeros((n, 2))
    velocity[0, 0] = config.striker.velocity
    walls = []
    if config.geometry.end == "wall":
        walls.append(((x[-1] + radius[-1], 0.0), (-1.0, 0.0), *_material_wall(config)))
    sensors = list(range(1, n, 3))
    return position, velocity, np.zeros(n), radius, np.full(n, config.bead_mass), \
        walls, sensors


def chain_radii_and_gaps(config: Config) -> tuple[np.ndarray, np.ndarray]:
    """Radii (N+1,) [m] (index 0: the default striker) and gaps (N-1,) [m] of a chain.

    Bead k (1..N): the base radius (``bead_radii`` repeated, else the bead's
    material's) times ``taper**(k-1)`` times ``1 + U(-s, s)``
    (s = ``radius_spread``); a ``[[geometry.defect]]`` radius replaces all
    that. Gaps between beads k and k+1 are U(0, ``max_gap``). Random numbers
    come from ``numpy.random.default_rng(geometry.seed)``: radii first, then gaps.
    """
    from granchan.model.materials import bead_materials, resolve_materials

    geometry = config.geometry
    beads = geometry.beads
    materials = resolve_materials(config.resolved["material"], config.resolved["materials"],
                                  config.source)
    if geometry.bead_radii:
        base = np.array([geometry.bead_radii[k % len(geometry.bead_radii)]
                         for k in range(beads)])
    else:
        base = np.array([materials[name].radius for name in bead_materials(geometry, beads)])
    radius = base.copy()
    if geometry.taper is not None and geometry.taper != 1.0:
        radius = radius * geometry.taper ** np.arange(beads)
    rng = np.random.default_rng(geometry.seed)
    if geometry.radius_spread:
        radius = radius * (1.0 + rng.uniform(-geometry.radius_spread, geometry.radius_spread,
                                             beads))
    gaps = np.zeros(max(beads - 1, 0))
    if geometry.max_gap:
        gaps = rng.uniform(0.0, geometry.max_gap, beads - 1)
    for defect in geometry.defect:
        if defect["radius"] is not None:
            radius[defect["bead"] - 1] = defect["radius"]
    return np.concatenate([[config.material.radius], radius]), gaps


def _hex_channel(config: Config):
    if config.geometry.pattern != "1-2-1":
        return _hex_pattern(config)
    r = config.material.radius
    units = config.geometry.beads // 3
    pitch = 2.0 * math.sqrt(3.0) * r
    points = [(-2.0 * r, 0.0)]
    for k in range(units):
        x = k * pitch
        points += [(x, 0.0), (x + math.sqrt(3.0) * r, r), (x + math.sqrt(3.0) * r, -r)]
    position = np.array(points)
    n = len(points)
    velocity = np.zeros((n, 2))
    velocity[0, 0] = config.striker.velocity
    compliance = _material_wall(config)
    walls = [((0.0, 2.0 * r), (0.0, -1.0), *compliance),
             ((0.0, -2.0 * r), (0.0, 1.0), *compliance)]
    if config.geometry.end == "wall":
        walls.append(((position[-1, 0] + r, 0.0), (-1.0, 0.0), *compliance))
    sensors = list(range(1, n, 3))
    return position, velocity, np.zeros(n), np.full(n, r), np.full(n, config.bead_mass), \
        walls, sensors


def _hex_packing(config: Config):
    """rows x columns hexagonal packing between side walls (module docstring); vectorised."""
    r = config.material.radius
    rows, columns = config.geometry.rows, config.geometry.columns
    column = np.arange(columns)
    per_column = np.where(column % 2 == 0, rows - 1, rows)
    first = np.concatenate([[0], np.cumsum(per_column)])
    bead_column = np.repeat(column, per_column)
    slot = np.arange(first[-1]) - first[bead_column]
    # x as in _hex_channel (unit * pitch + offset), so rows = 2 reproduces it exactly
    pitch = 2.0 * math.sqrt(3.0) * r
    x = (bead_column // 2) * pitch + np.where(bead_column % 2 == 1, math.sqrt(3.0) * r, 0.0)
    y = (per_column[bead_column] - 1 - 2 * slot) * r
    striker_x = -2.0 * r if rows % 2 == 0 else -math.sqrt(3.0) * r
    position = np.vstack([[striker_x, 0.0], np.column_stack([x, y])])
    n = len(position)
    velocity = np.zeros((n, 2))
    velocity[0, 0] = config.striker.velocity
    compliance = _material_wall(config)
    walls = [((0.0, rows * r), (0.0, -1.0), *compliance),
             ((0.0, -rows * r), (0.0, 1.0), *compliance)]
    if config.geometry.end == "wall":
        walls.append(((position[-1, 0] + r, 0.0), (-1.0, 0.0), *compliance))
    sensors = 1 + np.flatnonzero(y == 0.0)
    return position, velocity, np.zeros(n), np.full(n, r), np.full(n, config.bead_mass), \
        walls, sensors


def _hex_pattern(config: Config):
    """A hex channel of columns p, q, p, q, ... beads (module docstring)."""
    r = config.material.radius
    p, q = hex_pattern_columns(config.geometry.pattern)
    units = config.geometry.beads // (p + q)
    pitch = 2.0 * math.sqrt(3.0) * r
    points = []
    for k in range(units):
        for x, count in ((k * pitch, p), (k * pitch + math.sqrt(3.0) * r, q)):
            points += [(x, (count - 1 - 2 * m) * r) for m in range(count)]
    beads = np.array(points)
    widest = max(p, q)
    compliance = _material_wall(config)
    walls = [((0.0, widest * r), (0.0, -1.0), *compliance),
             ((0.0, -widest * r), (0.0, 1.0), *compliance)]
    return _lattice(config, beads, walls, sensor_rows=(0.0,))


def _square(config: Config):
    """rows x columns beads on a square lattice between side walls (module docstring)."""
    r = config.material.radius
    rows, columns = config.geometry.rows, config.geometry.columns
    beads = np.array([(2.0 * r * c, (rows - 1 - 2 * m) * r)
                      for c in range(columns) for m in range(rows)])
    compliance = _material_wall(config)
    walls = [((0.0, rows * r), (0.0, -1.0), *compliance),
             ((0.0, -rows * r), (0.0, 1.0), *compliance)]
    return _lattice(config, beads, walls, sensor_rows=(0.0 if rows % 2 else r,))


def _lattice(config: Config, beads: np.ndarray, walls: list, sensor_rows):
    """Striker, end wall and sensors around lattice bead centres (B, 2) [m] of radius R."""
    r = config.material.radius
    radius = np.full(len(beads) + 1, r)
    striker = place_striker(np.zeros(2), np.array([1.0, 0.0]), r, beads, radius[1:])
    position = np.vstack([striker, beads])
    n = len(position)
    velocity = np.zeros((n, 2))
    velocity[0, 0] = config.striker.velocity
    if config.geometry.end == "wall":
        walls.append(((beads[:, 0].max() + r, 0.0), (-1.0, 0.0), *_material_wall(config)))
    sensors = [1 + int(k) for k in np.flatnonzero(np.isin(beads[:, 1], sensor_rows))]
    return position, velocity, np.zeros(n), radius, np.full(n, config.bead_mass), \
        walls, sensors


def _assign_materials(config: Config, position, velocity, radius, mass, walls):
    """Per-particle materials: bead species, striker material/radius/mass/direction.

    Returns position, velocity, radius, mass, youngs_modulus, poisson_ratio,
    material_index, material_names, yield_pressure. With the defaults it returns the builder's
    arrays unchanged (the paper's packings bit for bit).
    """
    from granchan.model.materials import DEFAULT, bead_materials, check_name, resolve_materials

    source = config.source
    materials = resolve_materials(config.resolved["material"], config.resolved["materials"],
                                  source)
    n = len(radius)
    names = [config.striker.material or DEFAULT] + bead_materials(config.geometry, n - 1)
    check_name(names[0], materials, f"{source}: striker.material")
    species = [materials[name] for name in names]  # bead names were checked with the config
    material_names = tuple(dict.fromkeys(names))
    material_index = np.array([material_names.index(name) for name in names], dtype=np.int64)
    radius = np.array(radius, dtype=float)
    striker = config.resolved["striker"]
    if striker["radius"] is not None or striker["material"] is not None:
        radius[0] = striker["radius"] or species[0].radius
    mass = np.array([m.bead_mass(r) for m, r in zip(species, radius)])
    if striker["mass"] is not None:
        mass[0] = striker["mass"]
    youngs = np.array([m.youngs_modulus for m in species])
    poisson = np.array([m.poisson_ratio for m in species])
    yield_pressure = np.array([m.yield_pressure for m in species])
    position = np.array(position, dtype=float)
    velocity = np.array(velocity, dtype=float)
    angle = math.radians(striker["angle_degrees"] or 0.0)
    if radius[0] != config.material.radius or angle != 0.0:
        space = position.shape[1]  # a 3D lattice: aimed at its -x face's centre
        direction = np.array([math.cos(angle), math.sin(angle), 0.0][:space])
        aim = np.zeros(2) if space == 2 else striker_aim(position[1:])
        position[0] = place_striker(aim, direction, radius[0], position[1:], radius[1:])
        velocity[0] = config.striker.velocity * direction
        for point, normal, *_ in walls:
            gap = (position[0] - np.asarray(point)) @ np.asarray(normal) \
                / math.hypot(*normal) - radius[0]
            if gap < -1e-9 * radius[0]:
                raise ConfigError(f"{source}: striker.angle_degrees: the striker, placed "
                                  f"touching the first bead in its way at angle "
                                  f"{striker['angle_degrees'] or 0.0:g}, overlaps a side wall by "
                                  f"{-gap:.3g} m; expected a smaller angle or radius")
    return (position, velocity, radius, mass, youngs, poisson, material_index, material_names,
            yield_pressure)


def x0_ranks(packing: Packing) -> np.ndarray:
    """Each particle's initial x as its rank among them (equal x, equal rank; float64):
    what the sensors compare (front: ahead at the start, dem.evaluate), the same
    comparisons as of the x themselves, shared by members whose x differ (other radii)."""
    return np.unique(packing.position[:, 0], return_inverse=True)[1].reshape(-1).astype(float)
