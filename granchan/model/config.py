"""TOML experiment configs: read, override, validate, resolve.

A config describes one experiment. Every key has the paper's value as its
default (Yang & Sutton 2015, chrome steel E52100), so an almost empty file is
the paper's 1-2-1 set-up. The schema (granchan.model.schema) is the single list of
keys: a key not in it is an error, never silently ignored.

    load_config(path, overrides)  ->  Config  (frozen; every section resolved)

Validation happens here, once, at the boundary. Messages name the file, the
dotted key path, what was expected and what was found, in one line.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import tomli_w

from granchan.errors import ConfigError
from granchan.model.schema import (  # noqa: F401  (re-exported: the schema is part of the config API)
    DEFAULT_BEAD_MASS, GEOMETRY_KINDS, MATERIAL_FIELDS, SCHEMA, Key, _check, _show,
    hex_packing_beads, hex_pattern_columns,
)

# --------------------------------------------------------------------------
# The resolved config
# --------------------------------------------------------------------------
class Section(Mapping):
    """A read-only section of a resolved config: ``cfg.contact.friction``."""

    def __init__(self, name: str, values: Mapping[str, Any]):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, key):
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(f"config section [{self._name}] has no key {key!r}") from None

    def __setattr__(self, key, value):
        raise AttributeError("config sections are read-only")

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def __repr__(self):
        return f"Section({self._name!r}, {self._values!r})"


@dataclass(frozen=True)
class Config:
    """A validated experiment: one :class:`Section` per TOML table.

    ``resolved`` holds every key with its value (defaults filled in, unset
    optional keys left out); ``toml`` is that dict as TOML text, which run
    files record and which loads back to the same Config.
    """

    name: str
    source: str
    resolved: Mapping[str, Mapping[str, Any]] = field(repr=False)
    raw: Mapping[str, Any] = field(repr=False, default_factory=dict)

    def __getattr__(self, section):
        resolved = object.__getattribute__(self, "resolved")
        if section in resolved:
            return Section(section, resolved[section])
        raise AttributeError(section)

    @property
    def toml(self) -> str:
        """The resolved config as TOML; it loads back to an equal Config."""
        resolved = {k: dict(v) for k, v in self.resolved.items()}
        # values derived from other keys are left out, so that they are derived again
        if resolved["contact"].get("restitution") is not None:
            resolved["contact"].pop("axial_damping")  # from restitution
        if resolved["geometry"]["kind"] in ("square", "hex-packing"):
            resolved["geometry"].pop("beads", None)  # from rows and columns
        for name, section in resolved.items():  # an empty array of tables is the default
            keys = SCHEMA.get(name, {})
            for key in [k for k, v in section.items()
                        if v == [] and k in keys and keys[k].kind == "table_list"]:
                del section[key]
        return dump_toml(resolved)

    @property
    def bead_mass(self) -> float:
        """[kg] mass of a bead of the config's material (Section [material])."""
        material = self.resolved["material"]
        if material.get("mass") is not None:
            return material["mass"]
        return material["density"] * 4.0 / 3.0 * math.pi * material["radius"] ** 3

    @property
    def output_path(self) -> Path:
        return Path(self.resolved["output"]["path"].format(name=self.name))

    def with_overrides(self, overrides: Sequence[str] | Mapping[str, Any]) -> "Config":
        """A new Config with dotted ``section.key=value`` overrides applied."""
        return _build(self.raw, self.source, self.name, overrides)


def dump_toml(data: Mapping) -> str:
    return tomli_w.dumps(_strip_none(data))


def _strip_none(data):
    if isinstance(data, Mapping):
        return {k: _strip_none(v) for k, v in data.items() if v is not None}
    if isinstance(data, (list, tuple)):
        return [_strip_none(v) for v in data]
    return data


# --------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------
def load_config(path: str | Path | None = None, overrides: Sequence[str] | Mapping[str, Any] = (),
                *, text: str | None = None, name: str | None = None,
                override_labels: Mapping[str, str] | None = None) -> Config:
    """Read a TOML config (a file, or ``text``), apply overrides, validate.

    overrides: ``["contact.friction=0.2", ...]`` (values are TOML; a value
    that is not TOML is taken as a bare string) or ``{"contact.friction": 0.2}``.
    override_labels: {dotted key: the option it came from} for messages (default --set).
    Raises ConfigError with a one-line message on any mistake.
    """
    if text is None:
        if path is None:
            raise ConfigError("no config given")
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ConfigError(f"{path}: no such config file") from None
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read config: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not a UTF-8 text file") from None
        source = str(path)
        name = name or path.stem
    else:
        source = str(path) if path is not None else "<config>"
        name = name or (Path(path).stem if path is not None else "run")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: invalid TOML: {exc}") from None
    return _build(raw, source, name, overrides, override_labels)


def parse_override(item: str, source: str = "--set") -> tuple[str, Any]:
    """``"contact.friction=0.2"`` -> ``("contact.friction", 0.2)``."""
    if "=" not in item:
        raise ConfigError(f"{source}: {item!r}: expected section.key=value")
    key, _, value = item.partition("=")
    key, value = key.strip(), value.strip()
    if "." not in key:
        raise ConfigError(f"{source}: {key!r}: expected a dotted key section.key")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value  # a bare word: --set geometry.kind=chain
    return key, parsed


def _apply_overrides(raw: dict, overrides, source: str, labels: Mapping[str, str]) -> dict:
    """Apply ``--set`` overrides to ``raw``; returns {(section, key): the option that set it}
    (``labels[dotted key]``, "--set" by default), so a bad value is blamed on that option."""
    items = overrides.items() if isinstance(overrides, Mapping) else (
        parse_override(o) for o in overrides)
    applied = {}
    for key, value in items:
        section, _, name = key.partition(".")
        if section not in SCHEMA:
            raise ConfigError(f"--set {key}: unknown section [{section}]; expected one of "
                              + ", ".join(SCHEMA))
        if section == "materials":  # --set materials.NAME.key=value
            _override_material(raw, key, name, value, source)
            continue
        if name not in SCHEMA[section]:
            raise ConfigError(f"--set {key}: unknown key {name!r} in [{section}]; expected one of "
                              + ", ".join(SCHEMA[section]))
        raw.setdefault(section, {})
        if not isinstance(raw[section], dict):
            raise ConfigError(f"{source}: {section}: expected a table")
        raw[section][name] = value
        applied[section, name] = labels.get(key, "--set")
    return applied


def _override_material(raw: dict, key: str, name: str, value, source: str) -> None:
    material, _, field_name = name.partition(".")
    if not material or field_name not in MATERIAL_FIELDS:
        raise ConfigError(f"--set {key}: expected materials.NAME.KEY with KEY one of "
                          + ", ".join(MATERIAL_FIELDS))
    tables = raw.get("materials", {})
    if not isinstance(tables, dict):
        raise ConfigError(f"{source}: materials: expected a table of [materials.NAME] tables")
    tables = dict(tables)
    tables[material] = dict(tables.get(material, {}))  # never mutate the caller's raw
    tables[material][field_name] = value
    raw["materials"] = tables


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


def _material_array(raw: dict, source: str) -> None:
    """``[[material]]`` tables, each with a ``name``, in place of ``[material]``.

    The table named "default", or else the first, becomes the default bead
    material ``[material]``; every other one becomes ``[materials.NAME]``
    (granchan.model.materials), and the first is also known by its own name.
    """
    named: dict[str, dict] = {}
    for index, table in enumerate(raw["material"]):
        where = f"{source}: material[{index}]"
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: expected a [[material]] table, got {_show(table)}")
        table = dict(table)
        label = table.pop("name", None)
        if not isinstance(label, str) or not label:
            raise ConfigError(f"{where}.name: expected a name for each [[material]] table, "
                              f"got {_show(label) if label is not None else 'none'}")
        if label in named:
            raise ConfigError(f"{where}.name: material {label!r} is defined twice")
        named[label] = table
    if not named:
        raise ConfigError(f"{source}: material: expected at least one [[material]] table")
    default = "default" if "default" in named else next(iter(named))
    raw["material"] = dict(named[default])
    materials = dict(raw.get("materials", {}))
    for label, table in named.items():
        if label == "default":
            continue
        if label in materials:
            raise ConfigError(f"{source}: materials.{label}: defined both as [[material]] and "
                              f"[materials.{label}]")
        materials[label] = table
    raw["materials"] = materials


def _build(raw: dict, source: str, name: str, overrides, labels=None) -> Config:
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    if isinstance(raw.get("material"), list):
        _material_array(raw, source)
    overridden = _apply_overrides(raw, overrides, source, labels or {})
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
            where = (f"{overridden[section, key]} {section}.{key}" if (section, key) in
                     overridden else f"{source}: {section}.{key}")
            if key in given:
                value = _check(given[key], spec, where)
            else:
                value = spec.default(resolved) if callable(spec.default) else spec.default
                if isinstance(value, list):
                    value = list(value)
            resolved[section][key] = value
    _check_striker(resolved, overridden, source)
    _check_relations(resolved, raw, source)
    return Config(name=name, source=source, resolved=resolved, raw=raw)


def _check_striker(resolved: dict, overridden: dict, source: str) -> None:
    """A striker moving away from the packing would never hit it: refuse a negative speed."""
    speed = resolved["striker"]["velocity"]
    if speed is not None and speed < 0.0:
        where = (f"{overridden['striker', 'velocity']} striker.velocity"
                 if ("striker", "velocity") in overridden else f"{source}: striker.velocity")
        raise ConfigError(f"{where}: expected a speed >= 0 [m/s] towards the packing, got "
                          f"{speed:g} (the striker would move away and never hit it; "
                          "striker.angle_degrees sets the direction)")


def _check_relations(resolved: dict, raw: dict, source: str) -> None:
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
    if kind == "particles":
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
                                  "non-zero vector, got [0, 0]")
            if wall["rigid"] and (wall["youngs_modulus"] is not None
                                  or wall["poisson_ratio"] is not None):
                raise ConfigError(f"{source}: geometry.wall[{index}].rigid: a rigid wall takes "
                                  "no youngs_modulus or poisson_ratio")
    else:
        for key in ("particle", "wall"):
            if geometry[key]:
                raise ConfigError(f"{source}: geometry.{key}: only used with kind = "
                                  f'"particles", not "{kind}"')
    _check_beyond_paper(resolved, raw, source)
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
    if solver["dt"] > solver["duration"]:
        raise ConfigError(f"{source}: solver.dt: expected a step shorter than solver.duration "
                          f"({solver['duration']:g} s), got {solver['dt']:g}")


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


def parse_time(text: str | float, what: str = "time") -> float:
    """``"1ms"``, ``"250us"``, ``"1e-3"``, ``"2 s"`` -> seconds."""
    if isinstance(text, (int, float)):
        return float(text)
    units = {"ns": 1e-9, "us": 1e-6, "µs": 1e-6, "ms": 1e-3, "s": 1.0}
    raw = text.strip()
    for suffix in sorted(units, key=len, reverse=True):
        if raw.endswith(suffix):
            number = raw[: -len(suffix)].strip()
            try:
                return float(number) * units[suffix]
            except ValueError:
                break
    try:
        return float(raw)
    except ValueError:
        raise ConfigError(f"{what}: expected a time such as 1ms, 250us or 1e-3, got {text!r}") from None
