"""Config validation: defaults, overrides, and one-line errors with exit code 2."""

import pytest

from conftest import invoke

from granchan.model.config import load_config, parse_override, parse_time
from granchan.errors import ConfigError


def test_empty_config_is_the_papers_channel():
    cfg = load_config(text="")
    assert cfg.geometry.kind == "hex-channel" and cfg.geometry.beads == 36
    assert cfg.material.radius == 9.525e-3 and cfg.bead_mass == 28.2e-3
    assert cfg.contact.friction == 0.099 == cfg.contact.wall_friction
    assert cfg.contact.axial_damping == 6.313e-3 and cfg.contact.rotational_damping == 6.375e-2
    assert cfg.striker.velocity == 0.55 and cfg.solver.dt == 5e-8
    assert cfg.solver.duration == 2e-3


def test_kind_dependent_defaults():
    chain = load_config(text='[geometry]\nkind = "chain"\n')
    assert chain.geometry.beads == 64 and chain.solver.duration == 2.5e-3


def test_wall_friction_follows_friction_unless_given():
    assert load_config(text="[contact]\nfriction = 0.3\n").contact.wall_friction == 0.3
    cfg = load_config(text="[contact]\nfriction = 0.3\nwall_friction = 0.1\n")
    assert cfg.contact.wall_friction == 0.1


def test_resolved_toml_round_trips():
    cfg = load_config(text="[contact]\nrestitution = 0.95\n[geometry]\nkind = 'chain'\n")
    again = load_config(text=cfg.toml)
    assert again.resolved == cfg.resolved
    assert cfg.contact.axial_damping > 0


def test_density_gives_the_mass():
    cfg = load_config(text="[material]\ndensity = 7790.0\n")
    assert cfg.bead_mass == pytest.approx(28.2e-3, rel=2e-3)


def test_overrides_take_toml_values_and_bare_words():
    assert parse_override("contact.friction=0.2") == ("contact.friction", 0.2)
    assert parse_override("geometry.kind=chain") == ("geometry.kind", "chain")
    assert parse_override("sensors.beads=[1, 2]") == ("sensors.beads", [1, 2])
    cfg = load_config(text="", overrides=["geometry.kind=chain", "geometry.beads=10"])
    assert cfg.geometry.beads == 10
    assert cfg.with_overrides(["striker.velocity=2"]).striker.velocity == 2.0


def test_parse_time_units():
    assert parse_time("1ms") == pytest.approx(1e-3)
    assert parse_time("250us") == pytest.approx(2.5e-4)
    assert parse_time("1e-3") == 1e-3
    with pytest.raises(ConfigError):
        parse_time("soon")


BAD = [
    ("[geometry]\nkind = 'hex'\n", 'geometry.kind: expected one of "chain", "hex-channel", "particles"'),
    ("[geometry]\nkind = 'hex'\n", 'got "hex"'),
    ("[contact]\nfricton = 0.1\n", "contact.fricton: unknown key"),
    ("[contakt]\nfriction = 0.1\n", "[contakt]: unknown section"),
    ("[material]\nradius = -1.0\n", "material.radius: expected a value > 0, got -1"),
    ("[contact]\nfriction = -0.1\n", "contact.friction: expected a value >= 0, got -0.1"),
    ("[solver]\ndt = 0.0\n", "solver.dt: expected a value > 0, got 0"),
    ("[solver]\ndt = 'small'\n", 'solver.dt: expected a number, got "small"'),
    ("[geometry]\nbeads = 35\n", "geometry.beads: expected a multiple of 3"),
    ("[geometry]\nbeads = 2.5\n", "geometry.beads: expected a whole number, got 2.5"),
    ("[contact]\ntangential = 1\n", "contact.tangential: expected true or false, got 1"),
    ("[material]\nmass = 0.03\ndensity = 7800.0\n", "material.mass: give mass or density, not both"),
    ("[contact]\nrestitution = 0.9\naxial_damping = 0.01\n", "give restitution or axial_damping"),
    ("[sensors]\nbeads = [1, 99]\n", "sensors.beads: bead 99 does not exist"),
    ("[solver]\noutput_every = 0\n", "solver.output_every: expected a value >= 1, got 0"),
    ("[geometry]\nkind = 'particles'\n", "geometry.particle: kind = \"particles\" needs at least one"),
    ("[geometry]\nkind = 'particles'\n[[geometry.particle]]\nvelocity = [1.0, 0.0]\n",
     "geometry.particle[0].position: missing"),
    ("[geometry]\nkind = 'particles'\n[[geometry.particle]]\nposition = [0.0]\n",
     "geometry.particle[0].position: expected 2 numbers, got 1"),
    ("[geometry]\nkind = 'particles'\n[[geometry.particle]]\nposition = [0.0, 0.0]\n"
     "[[geometry.particle]]\nposition = [0.01, 0.0]\n", "particles 0 and 1 overlap"),
    ("[solver]\nduration = 1e-9\n", "solver.dt: expected a step shorter than solver.duration"),
    ("this is not toml", "invalid TOML"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_bad_config_gives_one_line_error_and_exit_2(write_config, text, message):
    path = write_config(text)
    result = invoke("run", str(path), "-q", "-o", str(path.with_suffix(".h5")))
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"granchan: error: {path}") or "--set" in lines[0]
    assert message in lines[0]
    assert "Traceback" not in result.output
    assert not path.with_suffix(".h5").exists()


@pytest.mark.parametrize("override, message", [
    ("contact.fricton=0.1", "--set contact.fricton: unknown key 'fricton' in [contact]"),
    ("solver=1", "expected a dotted key"),
    ("contact.friction", "expected section.key=value"),
    ("contact.friction=high", 'contact.friction: expected a number, got "high"'),
])
def test_bad_override_gives_one_line_error(write_config, override, message):
    path = write_config("")
    result = invoke("run", str(path), "-q", "--set", override)
    assert result.exit_code == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert message in result.stderr


def test_missing_config_file(tmp_path):
    result = invoke("run", str(tmp_path / "nope.toml"))
    assert result.exit_code == 2
    assert "nope.toml: no such config file" in result.stderr


def test_a_bad_set_value_is_blamed_on_set_not_the_file(tmp_path):
    path = tmp_path / "base.toml"
    path.write_text("[striker]\nvelocity = 1.0\n")
    with pytest.raises(ConfigError) as info:
        load_config(path, ["striker.velocity=fast"])
    assert str(info.value) == '--set striker.velocity: expected a number, got "fast"'
    with pytest.raises(ConfigError, match=r"^.*base.toml: striker.velocity: expected a number"):
        path.write_text('[striker]\nvelocity = "fast"\n')
        load_config(path)


def test_a_striker_moving_away_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"^--set striker.velocity: expected a speed >= 0 "
                                          r"\[m/s\] towards the packing, got -1 \(the striker "
                                          "would move away"):
        load_config(text="", overrides=["striker.velocity=-1"])
    assert load_config(text="[striker]\nvelocity = 0.0\n").striker.velocity == 0.0
