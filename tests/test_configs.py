"""Every shipped config loads, validates and runs (a few microseconds of it)."""

from pathlib import Path

import numpy as np
import pytest

from granchan.model.config import load_config
from granchan.simulation import simulate

CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.toml"))


def test_the_papers_configs_are_shipped():
    names = {path.stem for path in CONFIGS}
    assert {"hex121", "hex121-axial", "hex121-rotational", "hex121-axial-damping",
            "hex121-rotational-damping", "chain64", "chain64-undamped"} <= names


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_config_runs(path):
    config = load_config(path)
    assert load_config(text=config.toml).resolved == config.resolved
    result = simulate(config.with_overrides(["solver.duration=2e-5"]))
    assert result.complete, result.message
    assert result.closure_error < 1e-6
    assert np.all(np.isfinite(result.sensor_force))


def test_variants_differ_only_in_their_switches():
    base = load_config(CONFIGS[0].parent / "hex121-rotational-damping.toml").resolved
    for name, switches in {
        "hex121-axial": {"tangential": False, "axial_damping": 0.0, "rotational_damping": 0.0},
        "hex121-rotational": {"tangential": True, "axial_damping": 0.0, "rotational_damping": 0.0},
        "hex121-axial-damping": {"axial_damping": 6.313e-3, "rotational_damping": 0.0},
    }.items():
        variant = load_config(CONFIGS[0].parent / f"{name}.toml").resolved
        assert {k: v for k, v in variant["contact"].items() if k not in switches} == \
            {k: v for k, v in base["contact"].items() if k not in switches}
        assert all(variant["contact"][k] == v for k, v in switches.items())
        assert variant["geometry"] == base["geometry"] and variant["solver"] == base["solver"]
