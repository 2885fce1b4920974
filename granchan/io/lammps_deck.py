"""granchan's contact model as LAMMPS ``pair_style granular`` / ``fix wall/gran`` coefficients,
and the input deck (``in.granchan`` + ``data.granchan``) that runs an experiment in LAMMPS.

Derived from LAMMPS's src/GRANULAR/pair_granular.cpp and fix_wall_gran.cpp
(the releases around stable 29 Sep 2021, Debian's ``lammps`` 20220106) and
checked against that installed binary (tests/test_lammps.py). Per contact,
with ``delta`` the overlap, ``a = sqrt(R* delta)`` and ``meff = m_i m_j/(m_i+m_j)``
(the particle's mass at a wall):

- ``hertz kn``: F_ne = kn a delta = kn sqrt(R*) delta^1.5, so kn = A/sqrt(R*) = 4/3 E*
  (Eqs 4, 15). The bead-wall contact gets its own kn, 4/3 E* of the bead's and
  the wall's compliances: ``hertz/material`` would mix the moduli its own way.
- ``damping tsuji e``: F_damp = -d(e) sqrt(meff kn a) v_n with
  d(e) = 1.2728 - 4.2783 e + 11.087 e^2 - 22.348 e^3 + 27.467 e^4 - 18.022 e^5
  + 4.8218 e^6; granchan's c_n = a_n sqrt(m_d A) d^0.25 needs
  d = a_n sqrt(m_d/meff): sqrt(2) a_n for bead pairs with damping_mass "bead",
  a_n otherwise. The deck gives the e that makes the polynomial return that d
  (:func:`tsuji_restitution`), not the physical restitution (Tsuji's fit is
  not granchan's scaled collision).
- ``limit_damping``: the normal force never pulls (granchan's max(., 0)).
- ``tangential mindlin kt xgammat mu``: k_t = kt a, so kt = 8 G* (Eq 10; the
  wall's value times 2 sqrt(2) for ``wall_tangential_stiffness = "paper"``);
  the dashpot is xgammat times the normal one, so xgammat = a_t/a_n (Eq 12);
  ``mindlin``, not ``mindlin_rescale`` (which shrinks d_t as a contact unloads).
  The Coulomb cap uses the total normal force (granchan's default).

Where LAMMPS cannot give granchan's model, :func:`model_differences` says so
(the deck's header repeats it; docs/lammps.md gives the measured sizes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from granchan.errors import ConfigError
from granchan.io.atomic import write_text
from granchan.model.config import Config
from granchan.model.contact import (PAPER_WALL_FACTOR, normal_compliance, shear_compliance)
from granchan.model.geometry import Packing

TSUJI_POLYNOMIAL = (1.2728, -4.2783, 11.087, -22.348, 27.467, -18.022, 4.8218)
TSUJI_RANGE = (0.0, 1.1)  # the polynomial falls monotonically over this range of e
# a_t without a_n: LAMMPS's tangential dashpot is a multiple of the normal one, so the
# normal one gets this fraction of a_t (a model difference, said in the deck's header)
NORMAL_DAMPING_FLOOR = 1e-6
SPLIT = 0.5  # share of the normal force carried by the spring's instance (ContactModel.parts)
UNREACHED_FRICTION = 1e12  # the dashpot instance's Coulomb coefficient: never reached
DECK, DATA = "in.granchan", "data.granchan"
SENSOR_DUMP, STATE_DUMP, ENERGY_FILE = "sensors.dump", "state.dump", "energy.txt"
SENSING_DUMP = "sensing.dump"  # states of the sensing group (split laws only)


def num(value) -> str:
    """A float as LAMMPS reads it back exactly (17 significant digits)."""
    return repr(float(value))


def tsuji_polynomial(e: float) -> float:
    """LAMMPS's Tsuji damping constant d(e) (pair_granular.cpp, fix_wall_gran.cpp)."""
    return sum(c * e**k for k, c in enumerate(TSUJI_POLYNOMIAL))


def tsuji_restitution(damping: float) -> float:
    """The e for which LAMMPS's Tsuji polynomial gives ``damping`` (its d(e) = damping)."""
    low, high = TSUJI_RANGE
    if not tsuji_polynomial(high) < damping <= tsuji_polynomial(low):
        raise ConfigError(f"contact.axial_damping: a Tsuji constant of {damping:g} is outside "
                          f"what LAMMPS's polynomial gives ({tsuji_polynomial(high):.4g} .. "
                          f"{tsuji_polynomial(low):.4g})")
    return brentq(lambda e: tsuji_polynomial(e) - damping, low, high, xtol=1e-16, rtol=1e-15)


@dataclass(frozen=True)
class ContactModel:
    """One contact law in LAMMPS's terms; :meth:`parts` gives the words after
    ``pair_coeff I J`` or ``wall/gran granular``, one string per granular instance."""

    kn: float          # [Pa] 4/3 E*
    kt: float          # [Pa] 8 G* (times the wall factor); 0 without tangential force
    damping: float     # LAMMPS's Tsuji constant d; 0 for no damping
    xgammat: float     # tangential dashpot / normal dashpot
    friction: float

    @property
    def split(self) -> bool:
        """A tangential dashpot needs a second instance (see :meth:`parts`)."""
        return self.kt > 0.0 and self.xgammat > 0.0

    def parts(self) -> list[str]:
        """The law as one granular instance, or two when it has a tangential dashpot.

        LAMMPS caps the total tangential force (spring + dashpot) at mu |F_n|,
        granchan only the spring's part (Eq 11). Two instances summed give
        granchan's law: (1) a fraction 1 - SPLIT of the normal force (kn and the
        Tsuji prefactor scaled by it) with the whole tangential dashpot,
        xgammat/(1 - SPLIT) times its normal one, under a cap it never reaches;
        (2) the rest of the normal force with the Mindlin spring capped at
        (mu/SPLIT) |F_n,2| = mu |F_n|. The no-pull clamp of each part gives
        max(F_n, 0) for the sum, as both parts have the sign of F_n.
        """
        if not self.split:
            return [self._words(self.kn, self.damping, self.kt, 0.0 if self.kt == 0.0
                                else self.xgammat, self.friction, history=self.kt > 0.0)]
        rest = 1.0 - SPLIT
        # the dashpot first: pair hybrid/overlay (2021) hands compute pair/local the
        # single() extras of its last instance only, and the spring's have history
        return [self._words(rest * self.kn, math.sqrt(rest) * self.damping, 0.0,
                            self.xgammat / rest, UNREACHED_FRICTION, history=False),
                self._words(SPLIT * self.kn, math.sqrt(SPLIT) * self.damping, self.kt, 0.0,
                            self.friction / SPLIT, history=True)]

    def dashpot(self) -> tuple[float, float, float]:
        """(kn, Tsuji constant, xgammat) of the dashpot's instance of a split law."""
        rest = 1.0 - SPLIT
        return rest * self.kn, math.sqrt(rest) * self.damping, self.xgammat / rest

    @staticmethod
    def _words(kn, damping, kt, xgammat, friction, *, history) -> str:
        if damping > 0.0:
            normal = f"hertz {num(kn)} {num(tsuji_restitution(damping))} damping tsuji"
        else:
            normal = f"hertz {num(kn)} 0.0 damping velocity"
        if history:
            tangential = f"tangential mindlin {num(kt)} {num(xgammat)} {num(friction)}"
        else:
            tangential = f"tangential linear_nohistory {num(xgammat)} {num(friction)}"
        return f"{normal} {tangential} limit_damping"


def _damping(config: Config, mass_factor: float) -> tuple[float, float]:
    """(LAMMPS Tsuji constant d, xgammat) for a_n, a_t; mass_factor = sqrt(m_d/meff)."""
    contact = config.contact
    axial, rotational = contact.axial_damping, contact.rotational_damping
    if not contact.tangential:
        rotational = 0.0
    if axial == 0.0 and rotational > 0.0:
        axial = NORMAL_DAMPING_FLOOR * rotational
    if axial == 0.0:
        return 0.0, 0.0
    return axial * mass_factor, rotational / axial


def material_types(packing: Packing) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """LAMMPS atom type (1-based) of each particle: one per distinct (E, nu); and the pairs."""
    keys = list(zip(packing.youngs_modulus.tolist(), packing.poisson_ratio.tolist()))
    materials = list(dict.fromkeys(keys))
    index = {m: k + 1 for k, m in enumerate(materials)}
    return np.array([index[k] for k in keys], np.int64), materials


def pair_model(config: Config, material_a, material_b) -> ContactModel:
    """Bead-bead coefficients (granchan.model.contact.pair_coefficients) as LAMMPS's."""
    contact = config.contact
    e_comp = normal_compliance(*material_a) + normal_compliance(*material_b)
    g_comp = shear_compliance(*material_a) + shear_compliance(*material_b)
    # m_d/meff: 2 for "bead" (m_d = 2 meff), 1 for "effective"
    damping, xgammat = _damping(config, math.sqrt(2.0) if contact.damping_mass == "bead" else 1.0)
    kt = 8.0 / g_comp if contact.tangential else 0.0
    return ContactModel(4.0 / 3.0 / e_comp, kt, damping, xgammat, contact.friction)


def wall_model(config: Config, packing: Packing, wall: int, material) -> ContactModel:
    """Bead-wall coefficients (granchan.model.contact.wall_coefficients) as LAMMPS's."""
    contact = config.contact
    e_comp = normal_compliance(*material) + packing.wall_normal_compliance[wall]
    g_comp = shear_compliance(*material) + packing.wall_shear_compliance[wall]
    damping, xgammat = _damping(config, 1.0)  # m_d = meff = the particle's mass
    if not contact.wall_tangential_damping:
        xgammat = 0.0
    factor = PAPER_WALL_FACTOR if contact.wall_tangential_stiffness == "paper" else 1.0
    kt = factor * 8.0 / g_comp if contact.tangential else 0.0
    return ContactModel(4.0 / 3.0 / e_comp, kt, damping, xgammat, contact.wall_friction)


def dashpot_table(config: Config, packing: Packing):
    """(types (N,), kn (T+1, T+1), Tsuji constant, xgammat) of the pair dashpot's instance,
    or None when the pair law is not split (ContactModel.parts)."""
    types, materials = material_types(packing)
    if not pair_model(config, materials[0], materials[0]).split:
        return None
    kn = np.zeros((len(materials) + 1, len(materials) + 1))
    for a, first in enumerate(materials, start=1):
        for b, second in enumerate(materials, start=1):
            kn[a, b], damping, xgammat = pair_model(config, first, second).dashpot()
    return types, kn, damping, xgammat


def model_differences(config: Config, packing: Packing) -> list[str]:
    """Where the deck cannot give granchan's model exactly: one sentence each."""
    contact = config.contact
    notes = ["LAMMPS's velocity Verlet feeds the half-step velocity to the dashpots (granchan's "
             "Verlet the predicted full-step one): a first-order difference in dt, damped runs "
             "only.",
             "state angles are not tracked by LAMMPS (written as NaN); of the energy terms only "
             "the kinetic ones (translational, rotational) come from LAMMPS, the rest are NaN."]
    if contact.normal == "thornton":
        notes.append('contact.normal = "thornton": LAMMPS\'s pair granular has no '
                     "elastic-plastic normal law, so the deck uses Hertz: above Thornton's "
                     "yield speed the peaks differ (figures/REPORT.md, elastic-plastic section: "
                     "4.6% on the 1D chain at 0.55 m/s, far more at 5-10 m/s).")
    if contact.tangential:
        notes.append("LAMMPS's torque arm is R - d_n/2 with the slip rate's arm R; granchan "
                     f'uses R for both (torque_arm = "{contact.torque_arm}" gives '
                     f'{"R - d_n/2 for both" if contact.torque_arm == "exact" else "R"}): '
                     "a relative difference of d_n/(2R) in the torques.")
        if contact.coulomb_normal_force == "elastic":
            notes.append('coulomb_normal_force = "elastic": LAMMPS caps at mu times the total '
                         "normal force.")
        if contact.rotational_damping > 0.0:
            notes.append("the tangential dashpot is a second granular instance (LAMMPS caps "
                         "spring + dashpot together, granchan the spring alone); its cap is 0 "
                         "while the normal force is clamped at 0, where granchan keeps the "
                         "dashpot.")
            if contact.axial_damping == 0.0:
                notes.append(f"a_t > 0 with a_n = 0: LAMMPS's tangential dashpot is a multiple "
                             "of the normal one, so the deck adds "
                             f"a_n = {NORMAL_DAMPING_FLOOR:g} a_t.")
    return notes


# --------------------------------------------------------------------------
# The deck
# --------------------------------------------------------------------------
def sensing_beads(packing: Packing) -> np.ndarray:
    """Sensor beads and every bead within reach of one (0-based, sorted): the group whose
    contacts the sensor dump lists (compute pair/local takes pairs with both atoms in it)."""
    from scipy.spatial import cKDTree

    sensors = np.asarray(packing.sensors, np.int64)
    if sensors.size == 0:
        return sensors
    reach = 2.2 * float(packing.radius.max())  # contacts only; the displacements are small
    tree = cKDTree(packing.position)
    near = tree.query_ball_point(packing.position[sensors], reach)
    return np.unique(np.concatenate([sensors, *[np.asarray(n, np.int64) for n in near]]))


def simulation_box(packing: Packing, config: Config) -> np.ndarray:
    """[[xlo, xhi], [ylo, yhi]] (and [zlo, zhi] in 3D): the packing, the walls' points and
    a margin of travel."""
    dim = packing.dimension
    points = np.vstack([packing.position, packing.wall_point.reshape(-1, dim)])
    speed = float(np.abs(packing.velocity).max()) if packing.size else 0.0
    margin = 4.0 * float(packing.radius.max()) + 2.0 * speed * config.solver.duration
    return np.array([points.min(axis=0) - margin, points.max(axis=0) + margin]).T


def write_data(path: Path, packing: Packing, types: np.ndarray, n_types: int,
               box: np.ndarray) -> Path:
    """``data.granchan``: atoms (id type diameter density x y z) and velocities.

    LAMMPS sets a sphere's mass to 4/3 pi r^3 density, in 2D too; the density
    written is the one that gives the packing's mass. In 2D z = 0 in a slab of
    -0.5 .. 0.5 m and the spin is about z; in 3D the box's z extent, z and the
    spin's three components come from the packing.
    """
    density = packing.mass / (4.0 / 3.0 * math.pi * packing.radius**3)
    three = packing.dimension == 3
    z_box = f"{num(box[2, 0])} {num(box[2, 1])}" if three else "-0.5 0.5"
    lines = ["granchan packing (granchan lammps)", "", f"{packing.size} atoms",
             f"{n_types} atom types", "",
             f"{num(box[0, 0])} {num(box[0, 1])} xlo xhi",
             f"{num(box[1, 0])} {num(box[1, 1])} ylo yhi",
             f"{z_box} zlo zhi", "", "Atoms # sphere", ""]
    for p in range(packing.size):
        x, y, *z = packing.position[p]
        lines.append(f"{p + 1} {types[p]} {num(2.0 * packing.radius[p])} {num(density[p])} "
                     f"{num(x)} {num(y)} {num(z[0]) if three else '0.0'}")
    lines += ["", "Velocities", ""]
    for p in range(packing.size):
        if three:
            values = " ".join(num(v) for v in (*packing.velocity[p], *packing.omega[p]))
        else:
            vx, vy = packing.velocity[p]
            values = f"{num(vx)} {num(vy)} 0.0 0.0 0.0 {num(packing.omega[p])}"
        lines.append(f"{p + 1} {values}")
    return write_text(path, "\n".join(lines) + "\n")


def _ids(particles) -> list[str]:
    """LAMMPS atom ids (1-based) of 0-based particles, 100 to a line."""
    ids = [str(int(p) + 1) for p in particles]
    return [" ".join(ids[k:k + 100]) for k in range(0, len(ids), 100)]


def wall_place(point, normal, w: int) -> tuple[str, str]:
    """(the words that place wall ``w`` in its fix, the region command or "").

    A wall along an axis is ``fix wall/gran``'s xplane / yplane / zplane (the
    side the normal points to open); any other a plane region (``fix
    wall/gran/region``), in 2D with z = 0 and no z component.
    """
    point, normal = np.asarray(point, float), np.asarray(normal, float)
    for k, axis in enumerate("xyz"[:len(point)]):
        others = np.delete(normal, k)
        if abs(normal[k]) == 1.0 and np.all(others == 0.0):
            place = f"{axis}plane {num(point[k])} NULL" if normal[k] > 0 \
                else f"{axis}plane NULL {num(point[k])}"
            return place, ""
    pad = [0.0] * (3 - len(point))
    words = " ".join(num(v) for v in (*point, *pad, *normal, *pad))
    return f"region wall{w}", f"region wall{w} plane {words} side in"


def _wall_lines(config: Config, packing: Packing, types: np.ndarray, materials) -> list[str]:
    """Groups and fixes of the walls: one fix per (wall, bead material) (a fix has one model)."""
    lines = [f"group type{t} type {t}" for t in range(1, len(materials) + 1)]
    passes = packing.wall_passes_striker
    if passes is not None and passes.any():
        # the precompression stop holds the beads, not the striker (granchan.model.precompress)
        lines.append("group striker id 1")
        lines += [f"group type{t}_beads subtract type{t} striker"
                  for t in range(1, len(materials) + 1)]
    for w in range(len(packing.wall_point)):
        where, region = wall_place(packing.wall_point[w], packing.wall_normal[w], w)
        if region:
            lines.append(region)
        style = "wall/gran/region" if region else "wall/gran"
        for t, material in enumerate(materials, start=1):
            stop = passes is not None and passes[w]
            if stop and np.all(np.flatnonzero(types == t) == 0):
                continue  # a material only the striker has
            group = f"type{t}_beads" if stop else f"type{t}"
            model = wall_model(config, packing, w, material)
            for k, words in enumerate(model.parts()):
                lines.append(f"fix wall{w}_type{t}_{k} {group} {style} granular {words} {where}")
    return lines


def deck_text(config: Config, packing: Packing, types: np.ndarray, materials) -> str:
    """The input script: model, walls, integration, the sensor/state/energy outputs."""
    solver = config.solver
    steps = int(round(solver.duration / solver.dt))
    skin = 0.1 * float(packing.radius.min())  # granchan's Verlet skin
    split = pair_model(config, materials[0], materials[0]).split
    # tangential x-force of compute pair/local: single()'s svector[0]; of a split law the
    # spring's (the second instance, p13); the reader adds the dashpot's from the states
    tangential = "p13" if split else "p1"
    header = [f"# granchan lammps: {config.name} ({config.source})",
              "# granchan's model in LAMMPS (docs/lammps.md). Where it cannot be exact:"]
    header += [f"#  - {note}" for note in model_differences(config, packing)]
    three = packing.dimension == 3
    if three:
        header.append("#  - 3D: LAMMPS tracks no orientation (the run's orientation and angle "
                      "are NaN).")
    # 2D: a slab periodic in z, motion held in the plane (enforce2d); 3D: shrink-wrapped
    lines = header + [
        "units si", f"dimension {3 if three else 2}", f"boundary m m {'m' if three else 'p'}",
        "atom_style sphere", "atom_modify map array",
        "comm_modify vel yes", "newton on", f"read_data {DATA}",
        f"neighbor {num(skin)} bin", "neigh_modify delay 0 every 1 check yes",
        "pair_style hybrid/overlay granular granular" if split else "pair_style granular"]
    for a in range(len(materials)):
        for b in range(a, len(materials)):
            parts = pair_model(config, materials[a], materials[b]).parts()
            for k, words in enumerate(parts, start=1):
                style = f"granular {k} " if split else ""
                lines.append(f"pair_coeff {a + 1} {b + 1} {style}{words}")
    lines += _wall_lines(config, packing, types, materials)
    state = "id x y z vx vy vz omegax omegay omegaz" if three else "id x y vx vy omegaz"
    lines += ["fix integrate all nve/sphere"] + ([] if three else ["fix plane all enforce2d"])
    lines += [f"timestep {num(solver.dt)}",
              "compute kinetic all ke", "compute rotation all erotate/sphere",
              "variable kinetic equal c_kinetic", "variable rotation equal c_rotation",
              f'fix energy all print {solver.sensor_every} "$(step) ${{kinetic}} ${{rotation}}" '
              f"file {ENERGY_FILE} screen no "
              'title "# step translational_kinetic rotational_kinetic"',
              f"dump state all custom {solver.output_every} {STATE_DUMP} {state}",
              "dump_modify state sort id format float %.17g"]
    sensing = sensing_beads(packing)
    if sensing.size:
        lines += [f"group sensing id {chunk}" for chunk in _ids(sensing)]
        lines += ["compute sensor_pairs sensing property/local patom1 patom2 cutoff radius",
                  f"compute sensor_forces sensing pair/local fx {tangential} cutoff radius",
                  f"dump sensors all local {solver.sensor_every} {SENSOR_DUMP} "
                  "c_sensor_pairs[1] c_sensor_pairs[2] c_sensor_forces[*]",
                  "dump_modify sensors format float %.17g"]
        if split:
            lines += [f"dump sensing sensing custom {solver.sensor_every} {SENSING_DUMP} "
                      f"{state}", "dump_modify sensing sort id format float %.17g"]
    lines += ["thermo 10000", f"run {steps}"]
    if split:
        # LAMMPS 2021: each granular instance of the hybrid makes a placeholder fix of one
        # name, which the one with history then replaces; on exit the other deletes that
        # name and stops with an error unless it is there again
        lines.append("fix NEIGH_HISTORY_GRANULAR_DUMMY all DUMMY")
    return "\n".join(lines) + "\n"
