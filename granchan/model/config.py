"""TOML experiment configs: read, override, validate, resolve.

A config describes one experiment. Every key has the paper's value as its
default (Yang & Sutton 2015, chrome steel E52100), so an almost empty file is
the paper's 1-2-1 set-up. The schema (granchan.model.schema) is the single list of
keys: a key not in it is an error, never silently ignored.

    load_config(path, overrides)  ->  Config  (frozen; every section resolved)

Validation happens here, once, at the boundary. Messages name the file, the
dotted key path, what was expected and what was found, in one line. This
module holds the Config type and reading a file; the steps between live in
:mod:`granchan.model.overrides` (``--set`` items and the ``[[material]]``
form, applied to the raw TOML) and :mod:`granchan.model.resolve` (defaults
filled in, values and their relations checked).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import tomli_w

from granchan.errors import ConfigError
from granchan.model.overrides import parse_override  # noqa: F401  (re-exported)
from granchan.model.resolve import resolve
from granchan.model.schema import (  # noqa: F401  (re-exported: the schema is part of the config API)
    DEFAULT_BEAD_MASS, GEOMETRY_KINDS, LATTICE_KINDS_3D, MATERIAL_FIELDS, SCHEMA, Key, _check,
    _show, hex_packing_beads, hex_pattern_columns,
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
        if resolved["geometry"]["kind"] in ("square", "hex-packing", *LATTICE_KINDS_3D):
            resolved["geometry"].pop("beads", None)  # from rows and columns, or cells
        if resolved["geometry"].get("dimension") == 2:
            resolved["geometry"].pop("dimension")  # the default: 2D configs' text as before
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
    override_labels: {dotted key: the option it came from} for messages (default --set
    for ``section.key=value`` items; none for a mapping: ``striker.velocity: expected ...``).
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


def _build(raw: dict, source: str, name: str, overrides, labels=None) -> Config:
    """The Config of parsed TOML ``raw`` with ``overrides`` applied (granchan.model.resolve)."""
    raw, resolved = resolve(raw, source, overrides, labels)
    return Config(name=name, source=source, resolved=resolved, raw=raw)


def as_config(config: "Config | str | Path", overrides=None) -> Config:
    """A Config from a Config or a path, with dotted-key ``overrides`` (a dict or
    ``section.key=value`` items) applied: what the Python API's functions accept. A bad
    override's message names the key, not ``--set``: ``striker.velocity: expected ...``."""
    overrides = python_overrides(overrides)
    if isinstance(config, Config):
        return config.with_overrides(overrides) if overrides else config
    return load_config(config, overrides)


def python_overrides(overrides) -> dict:
    """Overrides as Python gives them, a mapping or ``section.key=value`` items, as a
    mapping (whose messages name the key without ``--set``)."""
    if not overrides:
        return {}
    if isinstance(overrides, Mapping):
        return dict(overrides)
    if isinstance(overrides, str):
        overrides = [overrides]
    return dict(parse_override(item, "overrides") for item in overrides)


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
