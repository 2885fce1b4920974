"""The constants a fit varies: config keys with a start and bounds, and their parsers.

``"contact.axial_damping=3e-3:0:0.05"`` (``--param``) -> :class:`Parameter`;
``"contact.rotational_damping:0:0.2:9"`` (``--profile``) -> a grid of values.
Only numeric config keys (:data:`granchan.model.config.SCHEMA`) qualify.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from granchan.errors import ConfigError
from granchan.model.config import SCHEMA, Config


@dataclass(frozen=True)
class Parameter:
    """A config key to fit: starting value and bounds, in the key's SI units."""

    key: str
    initial: float
    lower: float = -math.inf
    upper: float = math.inf

    @property
    def scale(self) -> float:
        """Typical size of the value: sets the difference step and x_scale."""
        if self.initial != 0.0:
            return abs(self.initial)
        width = self.upper - self.lower
        return width if math.isfinite(width) and width > 0 else 1.0


def numeric_key(key: str, what: str = "--param"):
    """The SCHEMA entry of a numeric ``section.key``; ConfigError otherwise."""
    section, _, name = key.partition(".")
    if section not in SCHEMA or name not in SCHEMA[section]:
        known = [f"{s}.{k}" for s, keys in SCHEMA.items() for k, spec in keys.items()
                 if spec.kind == "float"]
        raise ConfigError(f"{what} {key}: unknown config key; numeric keys are "
                          + ", ".join(known))
    spec = SCHEMA[section][name]
    if spec.kind not in ("float", "int"):
        raise ConfigError(f"{what} {key}: expected a numeric key, but {key} is a {spec.kind}")
    return spec


def current_value(config: Config, key: str):
    """The resolved value of ``section.key`` in ``config``."""
    section, _, name = key.partition(".")
    return config.resolved[section][name]


def _float(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{where}: expected a number, got {text!r}") from None


_PARAM = re.compile(r"^(?P<key>[^=:]+)(=(?P<init>[^:]*))?(:(?P<lo>[^:]*):(?P<hi>[^:]*))?$")


def parse_parameter(text: str, config: Config) -> Parameter:
    """``"contact.rotational_damping[=initial][:lo:hi]"`` -> Parameter.

    The initial value defaults to the config's, the bounds to the key's
    valid range (an empty lo or hi keeps that side's default). Whole-number
    keys (kind "int") cannot be least-squares parameters; scan them with
    ``--profile``.
    """
    match = _PARAM.match(text.strip())
    if not match:
        raise ConfigError(f"--param {text}: expected section.key[=initial][:lo:hi]")
    key = match["key"].strip()
    spec = numeric_key(key)
    if spec.kind == "int":
        raise ConfigError(f"--param {key}: a whole-number key has no derivative for least "
                          "squares; scan it with --profile KEY:lo:hi:n")
    where = f"--param {text}"
    lower = -math.inf if spec.minimum is None else float(spec.minimum)
    upper = math.inf if spec.maximum is None else float(spec.maximum)
    if match["lo"] is not None and match["lo"].strip():
        lower = _float(match["lo"], where)
    if match["hi"] is not None and match["hi"].strip():
        upper = _float(match["hi"], where)
    if match["init"] is not None:
        initial = _float(match["init"], where)
    else:
        initial = current_value(config, key)
        if initial is None:
            raise ConfigError(f"{where}: {key} is not set in the config; give a starting "
                              f"value: {key}=VALUE")
    if not lower < upper:
        raise ConfigError(f"{where}: expected lo < hi, got {lower:g} and {upper:g}")
    if not lower <= initial <= upper:
        raise ConfigError(f"{where}: starting value {initial:g} is outside [{lower:g}, {upper:g}]")
    return Parameter(key, float(initial), lower, upper)


def parse_profile(text: str) -> tuple[str, np.ndarray]:
    """``"contact.rotational_damping:lo:hi:n"`` -> (key, n values from lo to hi)."""
    parts = [p.strip() for p in text.split(":")]
    if len(parts) != 4:
        raise ConfigError(f"--profile {text}: expected section.key:lo:hi:n")
    key = parts[0]
    spec = numeric_key(key, "--profile")
    lo, hi = (_float(p, f"--profile {text}") for p in parts[1:3])
    try:
        n = int(parts[3])
    except ValueError:
        raise ConfigError(f"--profile {text}: n: expected a whole number, got {parts[3]!r}") \
            from None
    if n < 2 or not lo < hi:
        raise ConfigError(f"--profile {text}: expected lo < hi and n >= 2")
    values = np.linspace(lo, hi, n)
    if spec.kind == "int":
        values = np.unique(np.round(values))
    return key, values
