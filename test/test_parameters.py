"""Parameters: presets, validation messages, params files (ROS-free)."""
import math

import pytest
import yaml

from bearing_ros.model.parameters import (BearingParameters, ParameterError, load_params_file, params_file_text,
                                          preset, resolve_bearing)

CONFIG = __import__("pathlib").Path(__file__).resolve().parents[1] / "config"


def test_table1_and_derived_geometry():
    p = preset("A")
    assert p.inner_race_radius_m == 0.040 and p.inner_race_thickness_m == 0.005 and p.ball_count == 40
    assert p.bore_radius_m == pytest.approx(0.035)
    assert p.rotor_radius_m == pytest.approx(0.03425)
    assert p.pitch_radius_m == pytest.approx(0.0434)
    assert p.ball_spacing_rad == pytest.approx(0.157, abs=1e-3)
    assert preset("C").ball_spacing_rad == pytest.approx(0.209, abs=1e-3)
    assert p.rolling_cage_ratio == pytest.approx(0.461, abs=1e-3)
    # docs/model.md "Geometry and what follows": I_eff = I_I + N 0.35 m_b R^2 = 2.871e-4 (40 balls), 2.798e-4
    # (30 balls, before the separator)
    assert p.effective_inertia_kg_m2 == pytest.approx(2.871e-4, rel=2e-3)
    c = preset("C")
    assert c.effective_inertia_kg_m2 - c.separator_inertia_kg_m2 * c.rolling_cage_ratio ** 2 == pytest.approx(
        2.798e-4, rel=2e-3)
    assert p.max_acceleration(2000) == pytest.approx(2.44e4, rel=0.01)
    assert c.replace(separator_mass_kg=0.0).max_acceleration(10000) == pytest.approx(1.25e5, rel=0.01)
    assert p.sync_speed(3000 * 0.035 / 0.03425) == pytest.approx(3000)


@pytest.mark.parametrize("field,value,fragment", [
    ("ball_count", 2, "ball_count"),
    ("ball_count", 12.5, "whole number"),
    ("rotor_race_friction", -0.1, "rotor_race_friction"),
    ("inner_race_radius_m", float("nan"), "inner_race_radius_m"),
    ("traction_model", "wet", "'dry', 'ehl'"),
    ("has_separator", "yes", "true or false"),
    ("no_such_field", 1.0, "known bearing parameter"),
    ("ball_count", 60, "at most"),
])
def test_bad_values_get_one_line_naming_field_value_and_range(field, value, fragment):
    with pytest.raises(ParameterError) as info:
        preset("A").replace(**{field: value})
    message = str(info.value)
    assert "\n" not in message
    assert field in message or field == "no_such_field"
    assert fragment in message
    assert repr(value) in message or (isinstance(value, float) and math.isnan(value) and "nan" in message)


def test_every_field_has_unit_range_and_source():
    for name, spec in BearingParameters.field_specs().items():
        assert spec.description, name
        assert spec.source, name
        assert spec.choices or spec.unit in ("bool",) or spec.low is not None, name


@pytest.mark.parametrize("letter", "ABCD")
def test_config_files_hold_the_presets(letter):
    path = CONFIG / f"bearing_{letter.lower()}.yaml"
    assert load_params_file(path) == preset(letter)
    document = yaml.safe_load(path.read_text())
    values = document["/**"]["ros__parameters"]
    assert set(values) == set(BearingParameters.field_specs()) | {"name"}
    assert path.read_text() == params_file_text(preset(letter)), "regenerate with: make configs"


def test_custom_params_file(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(params_file_text(preset("C").replace(name="mine", separator_mass_kg=0.02)))
    assert resolve_bearing(str(path)).separator_mass_kg == 0.02
    path.write_text("bearing_node:\n  ros__parameters:\n    ball_count: -3\n")
    with pytest.raises(ParameterError, match="ball_count"):
        resolve_bearing(str(path))
    with pytest.raises(ParameterError, match="params file"):
        resolve_bearing(str(tmp_path / "missing.yaml"))


def test_digest_changes_with_physics_only():
    a = preset("A")
    assert a.digest() == a.replace(name="renamed").digest()
    assert a.digest() != a.replace(ball_ball_friction=0.2).digest()
