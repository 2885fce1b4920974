"""Resolving a config: every key of the schema given a checked value or its default.

:func:`resolve` turns the raw TOML of a config (after
:mod:`granchan.model.overrides`) into its resolved sections, in schema order
(a kind-dependent default sees the keys before it), then checks what one
key cannot check alone: keys that only apply to some geometry kinds, bead
numbers that must exist, materials that must be defined, keys given
together that exclude each other. :class:`granchan.model.config.Config`
wraps the result.
"""

from __future__ import annotations

import math
import re
from typing import Any, Mapping

from granchan.errors import ConfigError
from granchan.model.overrides import apply_overrides, material_array
from granchan.model.schema import (BEADS_PER_CELL, DEFAULT_BEAD_MASS, LATTICE_KINDS_3D,
                                   MATERIAL_FIELDS, SCHEMA, _check, _show, hex_packing_beads,
                                   hex_pattern_columns)


def resolve(raw: dict, source: str, overrides,
            labels: Mapping[str, str] | None = None) -> tuple[dict, dict[str, dict[str, Any]]]:
    """(raw with overrides applied, resolved sections) of parsed TOML ``raw``.

    Every section of the schema gets every key: the given value, checked,
    or its default; then the relations between keys are checked. ``raw``
    itself is not changed. Raises ConfigError naming ``source`` and the key (or,
    for a value an override set, the option it came from: ``labels``, default --set for
    ``section.key=value`` items and nothing for a mapping, as Python gives them).
    """
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    if isinstance(raw.get("material"), list):
        material_array(raw, source)
    overridden = apply_overrides(raw, overrides, source, labels or {})
    resolved: dict[str, dict[str, Any]] = {}
    for section in raw:
        if section not in SCHEMA:
            raise ConfigError(f"{source}: [{section}]: unknown section; expected one of "
                              + ", ".join(SCHEMA))
        if not isinstance(raw[section], dict):
            raise ConfigError(f"{source}: {section}: expected a table, got {_show(raw[section])}")
    # Resolve in schema order: kind-dependent defaults see what came before.
    for section, keys in SCHEMA.items():
        given = raw.get(section, {})
        if section == "materials":  # keys are names, not schema keys
            resolved[section] = _check_material_tables(given, source)
            continue
        for key in given:
            if key not in keys:
                raise ConfigError(f"{source}: {section}.{key}: unknown key; expected one of "
                                  + ", ".join(keys))
        resolved[section] = {}
        for key, spec in keys.items():
            # a bad value from --set is blamed on --set, not on the file it overrides
            where = overridden.get((section, key), f"{source}: {section}.{key}")
            if key in given:  # vectors of [[geometry.particle]] take geometry.dimension
                value = _check(given[key], spec, where,
                               resolved.get("geometry", {}).get("dimension", 2))
            else:
                value = spec.default(resolved) if callable(spec.default) else spec.default
                if isinstance(value, list):
                    value = list(value)
            resolved[section][key] = value
    _check_striker(resolved, overridden, source)
    _check_relations(resolved, raw, source)
    return raw, resolved


def _check_striker(resolved: dict, overridden: dict, source: str) -> None:
    """A striker moving away from the packing would never hit it: refuse a negative speed."""
    speed = resolved["striker"]["velocity"]
    if speed is not None and speed < 0.0:
        where = overridden.get(("striker", "velocity"), f"{source}: striker.velocity")
        raise ConfigError(f"{where}: expected a speed >= 0 [m/s] towards the packing, got "
                          f"{speed:g} (the striker would move away and never hit it; "
                          "striker.angle_degrees sets the direction)")


def _check_material_tables(given: dict, source: str) -> dict:
    """[materials.NAME] tables -> {name: {key: value or None}} (every key of MATERIAL_FIELDS)."""
    checked = {}
    for name, table in given.items():
        where = f"{source}: materials.{name}"
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: expected a table [materials.{name}] of material keys, "
                              f"got {_show(table)}")
        for key in table:
            if key not in MATERIAL_FIELDS:
                raise ConfigError(f"{where}.{key}: unknown key; expected one of "
                                  + ", ".join(MATERIAL_FIELDS))
        checked[name] = {key: (_check(table[key], spec, f"{where}.{key}") if key in table
                               else None) for key, spec in MATERIAL_FIELDS.items()}
    return checked


def _check_relations(resolved: dict, raw: dict, source: str) -> None:
    """What one key cannot check alone (module docstring); fills in the values derived
    from other keys (the default mass, axial_damping from restitution, sizes)."""
    material, geometry, contact = resolved["material"], resolved["geometry"], resolved["contact"]
    if material["mass"] is not None and material["density"] is not None:
        raise ConfigError(f"{source}: material.mass: give mass or density, not both")
    if material["mass"] is None and material["density"] is None:
        material["mass"] = DEFAULT_BEAD_MASS
    kind = geometry["kind"]
    if kind == "hex-channel":
        _check_hex_pattern(geometry, source)
    elif "pattern" in raw.get("geometry", {}):
        raise ConfigError(f'{source}: geometry.pattern: only used with kind = "hex-channel", '
                          f'not "{kind}"')
    if kind == "square":
        _check_square(geometry, raw, source)
    elif kind == "hex-packing":
        _check_hex_packing(geometry, raw, source)
    elif any(key in raw.get("geometry", {}) for key in ("rows", "columns")):
        key = "rows" if "rows" in raw["geometry"] else "columns"
        raise ConfigError(f'{source}: geometry.{key}: only used with kind = "hex-packing", '
                          f'not "{kind}"')
    if kind in LATTICE_KINDS_3D:
        _check_lattice3(geometry, raw, source)
    else:
        for key in ("cells", "box_walls"):
            if key in raw.get("geometry", {}):
                raise ConfigError(f'{source}: geometry.{key}: only used with kind = "fcc", '
                                  f'"hcp" or "sc", not "{kind}"')
    pre = resolved["precompression"]
    planar = kind not in LATTICE_KINDS_3D and kind != "particles"  # (lifted to z = 0 in 3D)
    if geometry["dimension"] == 3 and not planar and any(pre[key] is not None for key in pre):
        key = next(key for key in pre if pre[key] is not None)
        raise ConfigError(f"{source}: precompression.{key}: in 3D precompression is for the "
                          f'planar kinds only (chain, hex-channel, hex-packing, square), not "{kind}"'
                          "; expected geometry.dimension = 2 or a planar kind")
    if geometry["dimension"] == 3 and resolved.get("output", {}).get("contacts"):
        raise ConfigError(f"{source}: output.contacts: contact recording is 2D only for now; "
                          "expected false with geometry.dimension = 3")
    if kind == "particles":
        _check_particles(resolved, raw, source)
    else:
        for key in ("particle", "wall"):
            if geometry[key]:
                raise ConfigError(f"{source}: geometry.{key}: only used with kind = "
                                  f'"particles", not "{kind}"')
    _check_beyond_paper(resolved, raw, source)
    _check_plastic(resolved, source)
    if "restitution" in raw.get("contact", {}):
        if "axial_damping" in raw.get("contact", {}):
            raise ConfigError(f"{source}: contact.restitution: give restitution or "
                              "axial_damping, not both")
        from granchan.model.contact import damping_from_restitution  # contact laws live there
        contact["axial_damping"] = damping_from_restitution(
            contact["restitution"], contact["damping_mass"])
    sensors = resolved["sensors"]["beads"]
    if sensors != "auto":
        count = geometry["beads"] if kind != "particles" else len(geometry["particle"]) - 1
        if kind == "hex-packing":
            count = hex_packing_beads(geometry["rows"], geometry["columns"])
        for bead in sensors:
            if bead > count:
                raise ConfigError(f"{source}: sensors.beads: bead {bead} does not exist; "
                                  f"expected numbers 1..{count} (0 is the striker)")
        if len(set(sensors)) != len(sensors):
            raise ConfigError(f"{source}: sensors.beads: bead numbers repeat: {sensors}")
    solver = resolved["solver"]
    if solver.get("checkpoint_every") is not None:
        wall_seconds(solver["checkpoint_every"], f"{source}: solver.checkpoint_every")
    if solver["dt"] > solver["duration"]:
        raise ConfigError(f"{source}: solver.dt: expected a step shorter than solver.duration "
                          f"({solver['duration']:g} s), got {solver['dt']:g}")


def _check_particles(resolved: dict, raw: dict, source: str) -> None:
    """kind = "particles": the particle and wall tables; the sizes of the other kinds unset."""
    geometry = resolved["geometry"]
    if not geometry["particle"]:
        raise ConfigError(f'{source}: geometry.particle: kind = "particles" needs at least '
                          "one [[geometry.particle]] table")
    if "velocity" in raw.get("striker", {}):
        raise ConfigError(f'{source}: striker.velocity: not used with kind = "particles"; '
                          "give each [[geometry.particle]] its velocity")
    if "beads" in raw.get("geometry", {}) or "end" in raw.get("geometry", {}):
        key = "beads" if "beads" in raw["geometry"] else "end"
        raise ConfigError(f'{source}: geometry.{key}: not used with kind = "particles"')
    # Sizes come from the particle tables; keys that do not apply stay unset.
    geometry["beads"] = None
    geometry["end"] = None
    resolved["striker"]["velocity"] = None
    for index, wall in enumerate(geometry["wall"]):
        normal = wall["normal"]
        if math.hypot(*normal) == 0.0:
            raise ConfigError(f"{source}: geometry.wall[{index}].normal: expected a "
                              f"non-zero vector, got {[0] * len(normal)}")
        if wall["rigid"] and (wall["youngs_modulus"] is not None
                              or wall["poisson_ratio"] is not None
                              or wall["yield_pressure"] is not None):
            raise ConfigError(f"{source}: geometry.wall[{index}].rigid: a rigid wall takes "
                              "no youngs_modulus, poisson_ratio or yield_pressure")


def _check_hex_packing(geometry: dict, raw: dict, source: str) -> None:
    """kind = "hex-packing": sized by rows and columns; geometry.beads does not apply."""
    if "beads" in raw.get("geometry", {}):
        raise ConfigError(f'{source}: geometry.beads: not used with kind = "hex-packing"; '
                          "give geometry.rows and geometry.columns")
    geometry["beads"] = None  # the size is rows x columns (hex_packing_beads)


def _check_hex_pattern(geometry: dict, source: str) -> None:
    """kind = "hex-channel": a valid "p-q-p" pattern and whole units of p + q beads."""
    columns = hex_pattern_columns(geometry["pattern"])
    if columns is None:
        raise ConfigError(f'{source}: geometry.pattern: expected "p-q-p" with q = p + 1 or '
                          f'p - 1 (e.g. "1-2-1", "2-3-2", "3-4-3", "2-1-2"), '
                          f"got {_show(geometry['pattern'])}")
    unit = sum(columns)
    if geometry["beads"] % unit:
        what = ("units of one neck bead and a pair" if columns == (1, 2)
                else f"units of a column of {columns[0]} and a column of {columns[1]}")
        raise ConfigError(f"{source}: geometry.beads: expected a multiple of {unit} for "
                          f'kind = "hex-channel" ({what}), got {geometry["beads"]}')


def _check_lattice3(geometry: dict, raw: dict, source: str) -> None:
    """kind = "fcc", "hcp", "sc": 3D only, sized by geometry.cells, not geometry.beads."""
    kind = geometry["kind"]
    if geometry["dimension"] != 3:
        raise ConfigError(f'{source}: geometry.kind: "{kind}" is a 3D lattice; expected '
                          f"geometry.dimension = 3, got {geometry['dimension']}")
    if "beads" in raw.get("geometry", {}):
        raise ConfigError(f'{source}: geometry.beads: not used with kind = "{kind}"; '
                          "give geometry.cells = [nx, ny, nz]")
    nx, ny, nz = geometry["cells"]
    geometry["beads"] = BEADS_PER_CELL[kind] * nx * ny * nz


SQUARE_DEFAULT_ROWS, SQUARE_DEFAULT_COLUMNS = 3, 12


def _check_square(geometry: dict, raw: dict, source: str) -> None:
    """kind = "square": rows x columns on a square lattice; geometry.beads does not apply."""
    if "beads" in raw.get("geometry", {}):
        raise ConfigError(f'{source}: geometry.beads: not used with kind = "square"; '
                          "give geometry.rows and geometry.columns")
    if geometry["rows"] is None:
        geometry["rows"] = SQUARE_DEFAULT_ROWS
    if geometry["columns"] is None:
        geometry["columns"] = SQUARE_DEFAULT_COLUMNS
    geometry["beads"] = geometry["rows"] * geometry["columns"]


CHAIN_ONLY = ("bead_radii", "taper", "radius_spread", "max_gap")


def _check_plastic(resolved: dict, source: str) -> None:
    """contact.normal = "thornton" needs a finite yield_pressure somewhere."""
    if resolved["contact"]["normal"] != "thornton":
        return
    given = [resolved["material"].get("yield_pressure")]
    given += [table.get("yield_pressure") for table in resolved["materials"].values()]
    given += [wall.get("yield_pressure") for wall in resolved["geometry"]["wall"]]
    if all(value is None for value in given):
        raise ConfigError(f'{source}: contact.normal: "thornton" needs a yield pressure; '
                          "expected material.yield_pressure (or materials.NAME.yield_pressure"
                          ", geometry.wall[k].yield_pressure) [Pa]")


def _check_beyond_paper(resolved: dict, raw: dict, source: str) -> None:
    """Named materials, per-bead patterns, disorder, striker and precompression keys."""
    from granchan.model.materials import bead_materials, check_name, resolve_materials

    geometry, striker = resolved["geometry"], resolved["striker"]
    kind = geometry["kind"]
    given_geometry, given_striker = raw.get("geometry", {}), raw.get("striker", {})
    materials = resolve_materials(resolved["material"], resolved["materials"], source)
    if kind == "particles":
        for key in ("bead_materials", "defect", *CHAIN_ONLY):
            if key in given_geometry:
                raise ConfigError(f'{source}: geometry.{key}: not used with kind = "particles"; '
                                  "give each [[geometry.particle]] its radius and mass")
        for key in ("material", "radius", "mass", "angle_degrees"):
            if key in given_striker:
                raise ConfigError(f'{source}: striker.{key}: not used with kind = "particles"; '
                                  "particle 0 is the striker")
        if any(v is not None for v in resolved["precompression"].values()):
            raise ConfigError(f'{source}: precompression: not used with kind = "particles"')
        return
    for key in CHAIN_ONLY:
        if key in given_geometry and kind != "chain":
            raise ConfigError(f'{source}: geometry.{key}: only used with kind = "chain", '
                              f'not "{kind}" (a lattice needs beads of one radius)')
    for index, radius in enumerate(geometry["bead_radii"] or []):
        if radius <= 0.0:
            raise ConfigError(f"{source}: geometry.bead_radii[{index}]: expected a radius > 0, "
                              f"got {radius:g}")
    beads = geometry["beads"]
    if kind == "hex-packing":
        beads = hex_packing_beads(geometry["rows"], geometry["columns"])
    for index, name in enumerate(geometry["bead_materials"] or []):
        check_name(name, materials, f"{source}: geometry.bead_materials[{index}]")
    seen = set()
    for index, defect in enumerate(geometry["defect"]):
        where = f"{source}: geometry.defect[{index}]"
        if defect["bead"] is None:
            raise ConfigError(f"{where}.bead: missing; expected a bead number 1..{beads}")
        if defect["bead"] > beads:
            raise ConfigError(f"{where}.bead: bead {defect['bead']} does not exist; expected "
                              f"numbers 1..{beads} (0 is the striker)")
        if defect["bead"] in seen:
            raise ConfigError(f"{where}.bead: bead {defect['bead']} has two defect tables")
        seen.add(defect["bead"])
        if defect["material"] is None and defect["radius"] is None:
            raise ConfigError(f"{where}: expected a material, a radius or both")
        if defect["material"] is not None:
            check_name(defect["material"], materials, f"{where}.material")
        if defect["radius"] is not None and kind != "chain":
            raise ConfigError(f'{where}.radius: only used with kind = "chain", not "{kind}"')
    if kind != "chain":  # a lattice: every bead of the lattice radius
        lattice = resolved["material"]["radius"]
        for bead, name in enumerate(bead_materials(geometry, beads), start=1):
            if materials[name].radius != lattice:
                raise ConfigError(f"{source}: materials.{name}.radius: bead {bead} of kind = "
                                  f'"{kind}" has radius {materials[name].radius:g} m, expected '
                                  f"the lattice radius material.radius = {lattice:g} m (other "
                                  'radii need kind = "chain")')
    if striker["material"] is not None:
        check_name(striker["material"], materials, f"{source}: striker.material")
    pre = resolved["precompression"]
    if pre["force"] is not None and pre["displacement"] is not None:
        raise ConfigError(f"{source}: precompression.force: give force or displacement, "
                          "not both")
    loaded = (pre["force"] or 0.0) > 0.0 or (pre["displacement"] or 0.0) > 0.0
    if loaded and geometry["end"] != "wall":
        key = "force" if pre["force"] is not None else "displacement"
        raise ConfigError(f"{source}: precompression.{key}: the load is applied through the "
                          'end wall; expected geometry.end = "wall", '
                          f"got {_show(geometry['end'])}")


_WALL_UNITS = {"": 1.0, "s": 1.0, "min": 60.0, "h": 3600.0}


def wall_seconds(text: str, where: str) -> float:
    """A wall-clock interval such as "60s", "10min", "1h" or "0" (off), in seconds."""
    match = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*(s|min|h|)\s*", text)
    if match is None or (match.group(2) == "" and float(match.group(1)) != 0.0):
        raise ConfigError(f'{where}: expected a wall-clock interval like "60s", "10min", '
                          f'"1h" or "0" (off), got "{text}"')
    return float(match.group(1)) * _WALL_UNITS[match.group(2)]

