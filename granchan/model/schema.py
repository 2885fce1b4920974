"""The config schema: every key granchan's TOML configs accept, with its type,
default and range, and the checks of one value against its key.

This is the single list of keys (granchan.model.config validates against it): a key
not here is an error. Defaults are the paper's values (Yang & Sutton 2015,
chrome steel E52100); a default may depend on keys resolved before it (e.g.
the number of beads on ``geometry.kind``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping

from granchan.errors import ConfigError

GEOMETRY_KINDS = ("chain", "hex-channel", "particles", "hex-packing", "square", "fcc", "hcp",
                  "sc")
LATTICE_KINDS_3D = ("fcc", "hcp", "sc")  # geometry.dimension = 3 only (granchan.model.geometry3)
BEADS_PER_CELL = {"fcc": 4, "hcp": 4, "sc": 1}  # beads of one unit cell of a 3D lattice


# --------------------------------------------------------------------------
# Key specifications
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Key:
    """One config key: its type, default and range.

    kind: "float", "int", "bool", "str", "int_list", "float_list", "table_list"
          ("table_list" is an array of tables checked against ``fields``) or "spin"
          (a table field: a number about z in 2D, a list of 3 numbers in 3D).
    default: a value, a callable ``f(resolved_so_far) -> value``, or None (unset).
    length: the number of items of a list, or "dimension" for a table field whose
          length is geometry.dimension (a 2- or 3-vector; its list default is then
          zeros of that length).
    """

    kind: str
    default: Any = None
    choices: tuple = ()
    minimum: float | None = None
    exclusive_minimum: bool = False
    maximum: float | None = None
    fields: Mapping[str, "Key"] | None = None
    length: int | str | None = None
    doc: str = ""


def _positive(default=None, doc=""):
    return Key("float", default, minimum=0.0, exclusive_minimum=True, doc=doc)


def _nonnegative(default=None, doc=""):
    return Key("float", default, minimum=0.0, doc=doc)


PARTICLE_FIELDS = {
    "position": Key("float_list", None, length="dimension", doc="[m] centre (x, y) or (x, y, z)"),
    "velocity": Key("float_list", [0.0, 0.0], length="dimension", doc="[m/s]"),
    "omega": Key("spin", 0.0, doc="[rad/s] spin about z (2D) or (wx, wy, wz) (3D)"),
    "radius": _positive(None, "[m] default: material.radius"),
    "mass": _positive(None, "[kg] default: from the material"),
}

WALL_FIELDS = {
    "point": Key("float_list", None, length="dimension", doc="[m] a point on the wall"),
    "normal": Key("float_list", None, length="dimension",
                  doc="points into the domain (towards the beads)"),
    "youngs_modulus": _positive(None, "[Pa] default: the beads' material"),
    "poisson_ratio": Key("float", None, minimum=-1.0, maximum=0.5, exclusive_minimum=True),
    "rigid": Key("bool", False, doc="an infinitely stiff wall"),
    "yield_pressure": _positive(None, "[Pa] Thornton's p_y; default: the beads' material"),
}

DEFECT_FIELDS = {
    "bead": Key("int", None, minimum=1, doc="bead number (1 is the bead the striker hits)"),
    "material": Key("str", None, doc="material name of that bead"),
    "radius": _positive(None, "chain: [m] radius of that bead"),
}

MATERIAL_FIELDS = {  # one [materials.NAME] table (granchan.model.materials)
    "base": Key("str", None, doc="a built-in material to start from"),
    "radius": _positive(None, "[m] default: the base's, or material.radius"),
    "youngs_modulus": _positive(None, "[Pa]"),
    "poisson_ratio": Key("float", None, minimum=-1.0, maximum=0.5, exclusive_minimum=True),
    "mass": _positive(None, "[kg] bead mass at this radius; exclusive with density"),
    "density": _positive(None, "[kg/m^3] exclusive with mass"),
    "yield_pressure": _positive(None, "[Pa] Thornton's limiting contact pressure p_y"),
}


def _default_beads(resolved):
    geometry = resolved["geometry"]
    if geometry["kind"] == "hex-channel" and geometry.get("pattern") not in (None, "1-2-1"):
        columns = hex_pattern_columns(geometry["pattern"])
        if columns is not None:
            return 12 * sum(columns)  # twelve units, as the paper's 36 beads of "1-2-1"
    return 64 if geometry["kind"] == "chain" else 36


def hex_pattern_columns(pattern: str) -> tuple[int, int] | None:
    """``"p-q-p"`` -> (p, q), the bead counts of a hex channel's alternating columns.

    None unless the pattern is three positive whole numbers with the first equal
    to the last and q = p +- 1 (a hexagonal packing between walls).
    """
    parts = pattern.split("-") if isinstance(pattern, str) else []
    if len(parts) != 3 or not all(p.strip().isdigit() for p in parts):
        return None
    p, q, last = (int(x) for x in parts)
    if p < 1 or q < 1 or last != p or abs(p - q) != 1:
        return None
    return p, q


def _default_hex_size(count):
    """Default rows/columns of kind = "hex-packing" (the 1-2-1 channel); unset otherwise."""
    return lambda resolved: count if resolved["geometry"]["kind"] == "hex-packing" else None


def hex_packing_beads(rows: int, columns: int) -> int:
    """Beads (striker excluded) of a hex packing: narrow columns hold rows - 1, wide ones rows."""
    return columns * rows - (columns + 1) // 2


def _lattice3(value):
    """A default of the 3D lattice kinds' keys: ``value`` for them, unset otherwise."""
    return lambda resolved: value if resolved["geometry"]["kind"] in LATTICE_KINDS_3D else None


def _default_duration(resolved):
    # The 1D wave needs ~2.1 ms to cross 64 beads (MODEL.md); the channel 2 ms.
    return 2.5e-3 if resolved["geometry"]["kind"] == "chain" else 2e-3


SCHEMA: dict[str, dict[str, Key]] = {
    "material": {
        "radius": _positive(9.525e-3, "[m] bead radius R"),
        "youngs_modulus": _positive(210e9, "[Pa] E"),
        "poisson_ratio": Key("float", 0.27, minimum=-1.0, maximum=0.5, exclusive_minimum=True),
        "mass": _positive(None, "[kg] bead mass (default 28.2e-3); exclusive with density"),
        "density": _positive(None, "[kg/m^3] exclusive with mass"),
        "yield_pressure": _positive(None, "[Pa] Thornton's limiting contact pressure p_y "
                                    "(unset: never yields; docs/plasticity.md)"),
    },
    # [materials.NAME] tables: named bead materials (granchan.model.materials); the keys
    # of this section are the names, each checked against MATERIAL_FIELDS.
    "materials": {},
    "geometry": {
        "kind": Key("str", "hex-channel", choices=GEOMETRY_KINDS),
        "dimension": Key("int", 2, choices=(2, 3),
                         doc="2: the plane; 3: space (fcc, hcp, sc; 2D kinds lifted to z = 0)"),
        "cells": Key("int_list", _lattice3([4, 4, 4]), minimum=1, length=3,
                     doc="fcc, hcp, sc: unit cells [nx, ny, nz] along x, y, z"),
        "box_walls": Key("bool", _lattice3(False),
                         doc="fcc, hcp, sc: walls on the +x, -y, +y, -z, +z faces"),
        "pattern": Key("str", lambda r: "1-2-1" if r["geometry"]["kind"] == "hex-channel"
                       else None, doc='hex-channel: column pattern "p-q-p" (q = p +- 1)'),
        "beads": Key("int", _default_beads, minimum=1,
                     doc="chain: beads after the striker; hex-channel: a multiple of 3"),
        "end": Key("str", "free", choices=("free", "wall")),
        "particle": Key("table_list", [], fields=PARTICLE_FIELDS),
        "wall": Key("table_list", [], fields=WALL_FIELDS),
        "rows": Key("int", _default_hex_size(2), minimum=2,
                    doc="hex-packing: beads across a wide column (2: the 1-2-1 channel)"),
        "columns": Key("int", _default_hex_size(24), minimum=1,
                       doc="hex-packing: columns along x, narrow (rows - 1) and wide alternating"),
        "bead_materials": Key("str_list", None,
                              doc="material names repeated along beads 1..N (dimer: two)"),
        "bead_radii": Key("float_list", None, minimum=0.0,
                          doc="chain: [m] radii repeated along beads 1..N"),
        "taper": _positive(None, "chain: radius factor from one bead to the next"),
        "defect": Key("table_list", [], fields=DEFECT_FIELDS),
        "radius_spread": Key("float", None, minimum=0.0, maximum=0.5,
                             doc="chain: radii times 1 + U(-s, s) (seeded)"),
        "max_gap": _nonnegative(None, "chain: [m] gaps U(0, max_gap) between beads (seeded)"),
        "seed": Key("int", 0, minimum=0, doc="seed of the disorder's random generator"),
    },
    "striker": {
        "velocity": Key("float", 0.55, doc="[m/s] along +x"),
        "material": Key("str", None, doc='a material name (default: "default")'),
        "radius": _positive(None, "[m] default: the striker material's radius"),
        "mass": _positive(None, "[kg] default: from the striker's material and radius"),
        "angle_degrees": Key("float", None, minimum=-90.0, maximum=90.0,
                             doc="[degrees] direction of motion from +x, towards +y"),
    },
    "precompression": {
        "force": _nonnegative(None, "[N] static load through the end wall"),
        "displacement": _nonnegative(None, "[m] or: the end wall moved in by this much"),
    },
    "contact": {
        "normal": Key("str", "hertz", choices=("hertz", "thornton"),
                      doc="normal law: Hertz, or Thornton's elastic-plastic (docs/plasticity.md)"),
        "tangential": Key("bool", True),
        "friction": _nonnegative(0.099, "bead-bead Coulomb coefficient mu"),
        "wall_friction": _nonnegative(lambda r: r["contact"]["friction"], "bead-wall mu"),
        "axial_damping": _nonnegative(6.313e-3, "a_n (Eq 5)"),
        "restitution": Key("float", None, minimum=0.0, maximum=1.0, exclusive_minimum=True,
                           doc="bead-bead restitution; converted to a_n (Tsuji)"),
        "rotational_damping": _nonnegative(6.375e-2, "a_t (Eq 12)"),
        "wall_tangential_stiffness": Key("str", "paper", choices=("paper", "mindlin")),
        "damping_mass": Key("str", "bead", choices=("bead", "effective")),
        "coulomb_normal_force": Key("str", "total", choices=("total", "elastic")),
        "wall_tangential_damping": Key("bool", True),
        "torque_arm": Key("str", "paper", choices=("paper", "exact")),
    },
    "solver": {
        "dt": _positive(5e-8, "[s] RK4 step"),
        "duration": _positive(_default_duration, "[s] simulated time"),
        "output_every": Key("int", 100, minimum=1, doc="steps between saved states"),
        "sensor_every": Key("int", 1, minimum=1, doc="steps between sensor and energy samples"),
        "integrator": Key("str", "rk4", choices=("rk4", "verlet"),
                          doc="rk4 (the paper's) or velocity Verlet (docs/integrators.md)"),
        "threads": Key("int", 1, minimum=1,
                       doc="ensemble batches run at once (sweeps, simulate_many); "
                       "a single run uses one thread"),
        "checkpoint_every": Key("str", None, doc='wall-clock time between checkpoints of '
                                '"granchan run" ("60s" when unset, "10min", "0" off)'),
    },
    "sensors": {
        "beads": Key("int_list", "auto", minimum=0, doc='"auto" or a list of bead numbers'),
    },
    "output": {
        "path": Key("str", "runs/{name}.h5"),
        "xdmf": Key("bool", True, doc="write RUN.xdmf beside the run file (ParaView)"),
        "contacts": Key("bool", False, doc="save each saved state's contact list with its "
                        "forces (/contacts; docs/runfile.md)"),
        "fields": Key("str_list", None, choices=("position", "velocity", "angle", "omega"),
                      doc="state datasets to save (all when unset)"),
        "compression": Key("str", None, choices=("none", "lzf", "gzip"),
                           doc="filter of the growing datasets (none when unset)"),
    },
}

DEFAULT_BEAD_MASS = 28.2e-3


# --------------------------------------------------------------------------
# Type checks
# --------------------------------------------------------------------------
def _show(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    return repr(value)


def _check(value, spec: Key, where: str, dimension: int = 2):
    """``value`` checked against ``spec`` (ConfigError naming ``where`` if it fails);
    ``dimension``: geometry.dimension, the length of "dimension" vectors and spins."""
    kind = spec.kind
    if kind == "spin":  # a rate about z in the plane, a vector in space
        if dimension == 3 and not isinstance(value, list):
            raise ConfigError(f"{where}: expected 3 numbers [wx, wy, wz] (geometry.dimension "
                              f"= 3), got {_show(value)}")
        spec = Key("float") if dimension == 2 else Key("float_list", length="dimension")
        return _check(value, spec, where, dimension)
    if spec.length == "dimension":
        if isinstance(value, list) and len(value) != dimension:
            hint = (" (geometry.dimension = 3)" if dimension == 3 else
                    " (3 numbers need geometry.dimension = 3)" if len(value) == 3 else "")
            raise ConfigError(f"{where}: expected {dimension} numbers, got {len(value)}{hint}")
        spec = replace(spec, length=dimension)
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {_show(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value}")
        _check_range(value, spec, where)
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected a whole number, got {_show(value)}")
        if spec.choices and value not in spec.choices:
            options = ", ".join(str(c) for c in spec.choices)
            raise ConfigError(f"{where}: expected one of {options}, got {value}")
        _check_range(value, spec, where)
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {_show(value)}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {_show(value)}")
        if spec.choices and value not in spec.choices:
            options = ", ".join(f'"{c}"' for c in spec.choices)
            raise ConfigError(f"{where}: expected one of {options}, got {_show(value)}")
        return value
    if kind == "str_list":
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{where}: expected a non-empty list of strings, got {_show(value)}")
        return [_check(v, Key("str", choices=spec.choices), f"{where}[{i}]")
                for i, v in enumerate(value)]
    if kind in ("int_list", "float_list"):
        if kind == "int_list" and spec.default == "auto" and value == "auto":
            return value
        if not isinstance(value, list):
            what = '"auto" or a list of whole numbers' if spec.default == "auto" else "a list"
            raise ConfigError(f"{where}: expected {what}, got {_show(value)}")
        if spec.length is not None and len(value) != spec.length:
            raise ConfigError(f"{where}: expected {spec.length} numbers, got {len(value)}")
        item = Key("int" if kind == "int_list" else "float", minimum=spec.minimum,
                   maximum=spec.maximum)
        return [_check(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
    if kind == "table_list":
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise ConfigError(f"{where}: expected an array of tables ([[...]]), got {_show(value)}")
        tables = []
        for index, table in enumerate(value):
            here = f"{where}[{index}]"
            for key in table:
                if key not in spec.fields:
                    raise ConfigError(f"{here}.{key}: unknown key; expected one of "
                                      + ", ".join(spec.fields))
            checked = {}
            for key, sub in spec.fields.items():
                if key in table:
                    checked[key] = _check(table[key], sub, f"{here}.{key}", dimension)
                elif sub.default is None and key in ("position", "point", "normal"):
                    raise ConfigError(f"{here}.{key}: missing; expected {sub.doc or 'a value'}")
                else:
                    checked[key] = _field_default(sub, dimension)
            tables.append(checked)
        return tables
    raise AssertionError(f"unknown key kind {kind}")


def _field_default(spec: Key, dimension: int):
    """The default of a table field: zeros of the dimension's length for a vector or a
    3D spin, a copy of a list, else the default itself."""
    if spec.length == "dimension" and isinstance(spec.default, list):
        return [0.0] * dimension
    if spec.kind == "spin" and dimension == 3:
        return [float(spec.default)] * 3
    return list(spec.default) if isinstance(spec.default, list) else spec.default


def _check_range(value, spec: Key, where: str) -> None:
    if spec.minimum is not None:
        if spec.exclusive_minimum and value <= spec.minimum:
            raise ConfigError(f"{where}: expected a value > {spec.minimum:g}, got {value:g}")
        if not spec.exclusive_minimum and value < spec.minimum:
            raise ConfigError(f"{where}: expected a value >= {spec.minimum:g}, got {value:g}")
    if spec.maximum is not None and value > spec.maximum:
        raise ConfigError(f"{where}: expected a value <= {spec.maximum:g}, got {value:g}")
