"""The experiments behind the paper's figures, as configs from ``configs/``.

Three sets cover Figs 3-13:

- the 1D chain (Figs 3-4): ``chain64.toml`` (a_n = 6.313e-3) and
  ``chain64-undamped.toml``;
- the four model variants of the 1-2-1 channel (Figs 5-7, 9-11), labelled
  as in the paper's legends;
- the full model at five striker speeds (Figs 8, 12-13): ``hex121.toml``
  with ``striker.velocity`` = 0.1, 0.5, 1, 5, 10 m/s.

User overrides (``--set``) apply to every config of a set; a set's own
override (the striker speed) is applied after them, since it defines the figure.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from granchan.model.config import Config, load_config
from granchan.errors import InputError

CHAIN = {"damped": "chain64.toml", "undamped": "chain64-undamped.toml"}

VARIANTS = {
    "Axial only": "hex121-axial.toml",
    "+ Rotational": "hex121-rotational.toml",
    "+ Axial dissipation": "hex121-axial-damping.toml",
    "+ Rotational dissipation": "hex121-rotational-damping.toml",
}

FULL_MODEL = "hex121.toml"
STRIKER_SPEEDS = (0.1, 0.5, 1.0, 5.0, 10.0)  # [m/s] Fig 8, 12, 13
SENSOR_POSITIONS = 10  # the 1-2-1 figures show sensor positions 1-10 (Figs 5-8)

SET_FILES = {"chain": CHAIN, "variants": VARIANTS}


def config_dir() -> Path:
    """The ``configs/`` folder of the checkout granchan runs from (or of the cwd)."""
    for candidate in (Path(__file__).resolve().parents[2] / "configs", Path.cwd() / "configs"):
        if (candidate / FULL_MODEL).is_file():
            return candidate
    raise InputError("configs/: the paper's configs (configs/hex121.toml, ...) were not found "
                     "next to the granchan package or in the current folder; run from a "
                     "granchan checkout")


def speed_label(speed: float) -> str:
    """``0.1`` -> ``"0.1 m/s"``."""
    return f"{speed:g} m/s"


def case_configs(kind: str, overrides: Sequence[str] = ()) -> dict[str, Config]:
    """The configs of one set, by label: kind is "chain", "variants" or "speeds"."""
    folder = config_dir()
    overrides = list(overrides)
    if kind == "speeds":
        return {speed_label(v): load_config(folder / FULL_MODEL,
                                            overrides + [f"striker.velocity={v!r}"],
                                            name=f"hex121-v{v:g}")
                for v in STRIKER_SPEEDS}
    files = SET_FILES[kind]
    return {label: load_config(folder / name, overrides) for label, name in files.items()}

