"""Bead materials: the default ``[material]``, named ``[materials.NAME]`` tables, built-ins.

A config has one default bead material, the ``[material]`` table (the paper's
chrome steel unless told otherwise; it keeps working exactly as before), and
any number of named ones, each a sub-table of ``[materials]``:

    [material]                # the default bead material: every bead unless told otherwise
    radius = 9.525e-3

    [materials.light]         # a named material: keys not given come from [material]
    density = 2670.0

    [materials.brass]         # a built-in name: keys not given come from the built-in
    radius = 6.35e-3

    [materials.soft]          # or start from any built-in with base = "..."
    base = "ptfe"
    youngs_modulus = 1.2e9

Beads name their material in ``geometry.bead_materials`` (a pattern repeated
along the bead numbers) and ``[[geometry.defect]]`` tables; the striker in
``striker.material``. The name ``"default"`` is the ``[material]`` table, and
the built-in names below may be used without a table. A config may instead
give an array of ``[[material]]`` tables, each with a ``name`` (TOML forbids
``material`` being both a table and an array, so it is one or the other):
granchan.model.config turns the one named "default", or else the first, into
``[material]`` and the others into ``[materials.NAME]``.

A material is a bead species: elastic constants, density (or a mass at its
radius) and a radius. A built-in carries no radius; a bead of a built-in
material has the default material's radius unless a table or a per-bead
radius says otherwise. A bead of another radius than its material's keeps the
material's density: mass = m_material (r / R_material)^3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from granchan.errors import ConfigError

DEFAULT = "default"


@dataclass(frozen=True)
class Material:
    """One bead species.

    youngs_modulus [Pa], poisson_ratio [-], radius [m]; exactly one of
    ``mass`` [kg] (the mass of a bead of ``radius``) and ``density``
    [kg/m^3] is set. ``source``: where the values come from.
    yield_pressure [Pa]: Thornton's limiting contact pressure p_y (inf: the
    material does not yield; docs/plasticity.md).
    """

    name: str
    youngs_modulus: float
    poisson_ratio: float
    radius: float
    mass: float | None = None
    density: float | None = None
    source: str = ""
    yield_pressure: float = math.inf

    def bead_mass(self, radius: float) -> float:
        """[kg] mass of a bead of this material with the given radius [m]."""
        if self.mass is not None:
            if radius == self.radius:
                return self.mass  # exactly the given mass (the paper's 28.2 g)
            return self.mass * (radius / self.radius) ** 3
        return self.density * 4.0 / 3.0 * math.pi * radius**3

    @property
    def bead_density(self) -> float:
        """[kg/m^3] density, given or implied by the mass at the material's radius."""
        if self.density is not None:
            return self.density
        return self.mass / (4.0 / 3.0 * math.pi * self.radius**3)


@dataclass(frozen=True)
class Reference:
    """A built-in material: E [Pa], nu [-], density [kg/m^3] and where they come from."""

    youngs_modulus: float
    poisson_ratio: float
    density: float
    source: str


# Reference values, each with its source. They are nominal values for the
# alloy or polymer named; a real batch of beads differs by a few per cent
# (PTFE by more, and it is viscoelastic): override them with your supplier's
# data in a [materials.NAME] table.
BUILTIN: dict[str, Reference] = {
    "chrome-steel": Reference(
        210e9, 0.27, 7790.0,
        "AISI 52100 (E52100) chrome steel as in Yang & Sutton, Int. J. Solids Struct. "
        "(2015): E = 210 GPa, nu = 0.27; density 7790 kg/m^3 from their 28.2 g bead of "
        "radius 9.525 mm"),
    "stainless-steel": Reference(
        193e9, 0.30, 8000.0,
        "type 316 stainless steel as in Daraio, Nesterenko, Herbold & Jin, Phys. Rev. E 73, "
        "026610 (2006): E = 193 GPa, nu = 0.3, density 8000 kg/m^3"),
    "ptfe": Reference(
        1.46e9, 0.46, 2200.0,
        "PTFE (Teflon) as in Daraio, Nesterenko, Herbold & Jin, Phys. Rev. E 73, 026610 "
        "(2006): E = 1.46 GPa, nu = 0.46, density 2200 kg/m^3"),
    "brass": Reference(
        110e9, 0.375, 8530.0,
        "cartridge brass UNS C26000 (70Cu-30Zn), ASM Handbook Vol. 2 (1990), 'Properties "
        "of wrought copper and copper alloys': E = 110 GPa, nu = 0.375, density "
        "8530 kg/m^3"),
    "aluminium": Reference(
        68.9e9, 0.33, 2700.0,
        "aluminium alloy 6061-T6, ASM Handbook Vol. 2 (1990), 'Properties of wrought "
        "aluminum and aluminum alloys': E = 68.9 GPa, nu = 0.33, density 2700 kg/m^3"),
}

MATERIAL_KEYS = ("base", "radius", "youngs_modulus", "poisson_ratio", "mass", "density",
                 "yield_pressure")


def default_material(material: Mapping) -> Material:
    """The ``[material]`` table (resolved: mass or density set) as a Material."""
    return Material(DEFAULT, material["youngs_modulus"], material["poisson_ratio"],
                    material["radius"], mass=material.get("mass"),
                    density=material.get("density"), source="[material]",
                    yield_pressure=material.get("yield_pressure") or math.inf)


def resolve_materials(material: Mapping, named: Mapping[str, Mapping],
                      source: str = "<config>") -> dict[str, Material]:
    """Every material a config can name: "default", the built-ins, and ``[materials.NAME]``.

    material: the resolved ``[material]`` section; named: ``{name: table}`` of
    checked ``[materials.NAME]`` tables (keys in MATERIAL_KEYS, None where unset).
    A table inherits every key it does not give from ``base`` (a built-in;
    by default the built-in of the same name, if there is one) or, without a
    base, from ``[material]``.
    """
    default = default_material(material)
    table: dict[str, Material] = {DEFAULT: default}
    for name, ref in BUILTIN.items():
        table[name] = Material(name, ref.youngs_modulus, ref.poisson_ratio, default.radius,
                               density=ref.density, source=ref.source)
    for name, given in named.items():
        where = f"{source}: materials.{name}"
        if name == DEFAULT:
            raise ConfigError(f'{where}: the name "default" is the [material] table; '
                              "expected another name")
        base_name = given.get("base") or (name if name in BUILTIN else None)
        if base_name is not None and base_name not in BUILTIN:
            options = ", ".join(f'"{b}"' for b in BUILTIN)
            raise ConfigError(f"{where}.base: expected one of {options}, got \"{base_name}\"")
        base = table[base_name] if base_name is not None else default
        if given.get("mass") is not None and given.get("density") is not None:
            raise ConfigError(f"{where}.mass: give mass or density, not both")
        radius = given.get("radius") or base.radius
        if given.get("mass") is not None:
            mass, density = given["mass"], None
        elif given.get("density") is not None:
            mass, density = None, given["density"]
        else:
            mass, density = None, base.bead_density  # the base's density at this radius
        youngs = given.get("youngs_modulus") or base.youngs_modulus
        poisson = (base.poisson_ratio if given.get("poisson_ratio") is None
                   else given["poisson_ratio"])
        origin = f"[materials.{name}]" + (f" from {base_name}" if base_name else
                                          " from [material]")
        yield_pressure = given.get("yield_pressure") or base.yield_pressure
        table[name] = Material(name, youngs, poisson, radius, mass=mass, density=density,
                               source=origin, yield_pressure=yield_pressure)
    return table


def check_name(name: str, materials: Mapping[str, Material], where: str) -> Material:
    """The material called ``name``; ConfigError naming ``where`` if there is none."""
    if name not in materials:
        options = ", ".join(f'"{m}"' for m in materials)
        raise ConfigError(f"{where}: unknown material \"{name}\"; expected one of {options} "
                          "(define others in [materials.NAME] tables)")
    return materials[name]


def bead_materials(geometry: Mapping, beads: int) -> list[str]:
    """Material name of each bead 1..beads: the repeated pattern, then the defects."""
    pattern = geometry.get("bead_materials") or [DEFAULT]
    names = [pattern[k % len(pattern)] for k in range(beads)]
    for defect in geometry.get("defect") or []:
        if defect.get("material") is not None:
            names[defect["bead"] - 1] = defect["material"]
    return names
