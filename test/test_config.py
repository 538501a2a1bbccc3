"""Configuration: presets load, every kind of bad input is refused with key, value and range."""

from __future__ import annotations

import math

import pytest

from catapult_twin.model import CatapultParams
from catapult_twin.model.config import SCHEMA, ConfigError, build, load, load_file, parse_assignment, to_flat

#: The public configuration contract (msg_docs/parameters.md; presets and scripts use them): these dotted names must exist exactly so.
CONTRACT = """uav.mass uav.wing_area uav.lift_coefficient uav.lift_to_drag uav.static_thrust_ratio uav.propeller_rpm
trolley.mass trolley.start_distance trolley.attach_height trolley.roller_friction pulley.diameter pulley.bearing_friction
cylinder.bore cylinder.dead_length cylinder.stroke cylinder.piston_gap cylinder.piston_mass receiver.volume
receiver.charge_pressure_gauge receiver.max_pressure_gauge launcher.elevation_deg environment.ambient_pressure
environment.air_density environment.temperature solver.dt solver.separation solver.geometry""".split()


def test_contract_keys_exist():
    missing = [k for k in CONTRACT if k not in SCHEMA]
    assert not missing
    assert SCHEMA["receiver.max_pressure_gauge"].default == 3.0e6
    assert set(SCHEMA["solver.separation"].choices) == {"contact", "paper"}
    assert set(SCHEMA["solver.geometry"].choices) == {"exact", "paper"}


def test_float_defaults_are_floats():
    for key in SCHEMA.values():
        if key.type is float:
            assert isinstance(key.default, float), key.name


def test_presets_load_and_match_the_paper():
    p50, p250 = load("config/paper_50kg.yaml"), load("config/paper_250kg.yaml")
    assert p50.uav.mass == 50.0 and p250.uav.mass == 250.0
    assert p50.trolley.start_distance == 4.5 and p50.cylinder.bore == 0.075 and p50.receiver.volume == 0.040
    assert p250.wing_area == pytest.approx(19.0)
    # Every key of the schema is spelled out in the default preset, so it documents them all.
    assert set(load_file("config/paper_50kg.yaml")) == set(SCHEMA)


def bad(values, key_expected, *fragments):
    with pytest.raises(ConfigError) as info:
        build(values)
    err = info.value
    assert err.key == key_expected
    text = str(err)
    for fragment in fragments:
        assert fragment in text, text
    return text


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("uav.mass", -1.0, "(0, 10000] kg"),
        ("uav.mass", 0.0, "(0, 10000] kg"),
        ("trolley.mass", 0, "(0, 10000] kg"),
        ("cylinder.bore", 0.0, "(0, 2] m"),
        ("receiver.volume", -0.01, "(0, 100] m^3"),
        ("solver.dt", 0.5, "[1e-06, 0.02] s"),
        ("uav.lift_coefficient", math.nan, "finite"),
        ("environment.air_density", math.inf, "finite"),
        ("uav.mass", "heavy", "number"),
        ("uav.mass", True, "number"),
        ("cylinder.labyrinth_grooves", 1.5, "whole number"),
        ("solver.separation", "early", "contact | paper"),
        ("solver.geometry", 3, "exact | paper"),
    ],
)
def test_single_bad_values(key, value, fragment):
    text = bad({key: value}, key, fragment)
    assert text.startswith(f"{key} = "), text  # names the key, then the value given


def test_attach_height_must_be_above_the_pulley_radius():
    bad({"trolley.attach_height": 0.07}, "trolley.attach_height", "0.07", "pulley radius 0.075 m")


def test_charge_above_rated_maximum():
    bad({"receiver.charge_pressure_gauge": 3.5e6}, "receiver.charge_pressure_gauge", "3500000.0", "max_pressure_gauge = 3e+06 Pa")


def test_start_distance_beyond_the_stroke():
    # docs/model.md §9: x_p(x = 0) must fit the stroke; the default needs 4.25 m of 4.4 m.
    text = bad({"trolley.start_distance": 4.8}, "trolley.start_distance", "4.8", "cylinder.stroke = 4.4 m")
    # The travel it would need: the default's 4.25 m plus ~0.3 m, far from the pulley dx_p ~ ds.
    needed = float(text.split("needs ")[1].split(" m")[0])
    assert needed == pytest.approx(4.55, abs=0.005)


def test_unknown_key_with_suggestion():
    bad({"uav.mas": 50.0}, "uav.mas", "unknown key", "did you mean uav.mass")
    bad({"nonsense": 1}, "nonsense", "unknown key")


def test_nothing_is_applied_when_anything_is_wrong():
    base = CatapultParams()
    with pytest.raises(ConfigError):
        build({"uav.mass": 80.0, "cylinder.bore": -1.0}, base)
    assert base.uav.mass == 50.0  # frozen, and no partial result escapes


def test_bad_preset_files(tmp_path):
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load(tmp_path / "list.yaml")
    (tmp_path / "broken.yaml").write_text("uav: {mass: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load(tmp_path / "broken.yaml")
    with pytest.raises(ConfigError, match="cannot read"):
        load(tmp_path / "missing.yaml")
    (tmp_path / "typo.yaml").write_text("uav:\n  mass: 50.0\n  wingspan: 3.0\n")
    with pytest.raises(ConfigError, match=r"uav\.wingspan"):
        load(tmp_path / "typo.yaml")


def test_numbers_read_as_meant():
    assert parse_assignment("receiver.charge_pressure_gauge=0.7e6") == ("receiver.charge_pressure_gauge", 700000.0)
    assert parse_assignment("solver.geometry=paper") == ("solver.geometry", "paper")
    with pytest.raises(ConfigError, match="key=value"):
        parse_assignment("uav.mass")


def test_round_trip_of_every_key():
    p = load("config/paper_250kg.yaml")
    assert build(to_flat(p)) == p
