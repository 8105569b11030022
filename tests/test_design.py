"""Design parameters: Table I values, validation at construction, TOML round trip.

Table I values are typed here in the paper's units (mm, degrees) and converted in the
test, so that a slip in the package's own conversion would show.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

import rss6_pin.files
from rss6_pin import Design, DesignError

TABLE_I_MM = {"l1": 82.0, "l2": 285.0, "r_b": 250.0, "r_p": 145.0}
TABLE_I_DEG = {
    "lambda_b": [0, 100, 120, 220, 240, 340],
    "lambda_p": [32.5, 67.5, 152.5, 187.5, 272.5, 307.5],
}
TABLE_I_KG = {"m_l1": 0.184, "m_l2": 0.085, "m_p": 0.483}


# ------------------------------------------------------------------ paper values
def test_paper_design_equals_table_one():
    """Design.paper() holds Table I: lengths (mm → m), offsets (deg → rad), masses (kg).

    Tolerance 1e-15 relative: one multiplication by 1e-3 or π/180 apart.
    """
    design = Design.paper()
    for name, mm in TABLE_I_MM.items():
        assert getattr(design, name) == pytest.approx(mm * 1e-3, rel=1e-15), name
    for name, deg in TABLE_I_DEG.items():
        np.testing.assert_allclose(getattr(design, name), np.deg2rad(deg), rtol=1e-15, atol=1e-15)
    for name, kg in TABLE_I_KG.items():
        assert getattr(design, name) == kg, name


def test_paper_design_has_section_3_4_motor_and_spec_defaults():
    """Motor values of section 3.4 / SPEC, no payload, c_d = 0, gravity 9.81 m/s²."""
    design = Design.paper()
    assert design.rotor_inertia == 17.65e-5
    assert design.viscous_friction == 0.178
    assert design.torque_constant == 0.000455
    assert design.link_damping == 0.0
    assert design.payload_mass == 0.0
    assert design.payload_offset == (0.0, 0.0, 0.0)
    assert design.gravity_mps2 == 9.81
    assert (design.input_link_radius, design.coupler_radius, design.platform_thickness) == (0.006, 0.004, 0.006)


def test_design_is_frozen_and_replace_gives_case_two():
    """dataclasses.replace(design, payload_mass=0.2) gives SPEC's case II; the original is unchanged."""
    design = Design.paper()
    case_two = dataclasses.replace(design, payload_mass=0.2)
    assert case_two.payload_mass == 0.2
    assert design.payload_mass == 0.0
    assert dataclasses.replace(case_two, payload_mass=0.0) == design
    with pytest.raises(dataclasses.FrozenInstanceError):
        design.l1 = 0.1  # type: ignore[misc]


def test_replace_is_validated_too():
    """replace() runs the same checks as the constructor."""
    with pytest.raises(DesignError, match="payload_mass"):
        dataclasses.replace(Design.paper(), payload_mass=-0.2)


def test_sequences_are_stored_as_float_tuples():
    """Lists and integer angles are accepted and stored as tuples of floats (hashable, comparable)."""
    design = Design(lambda_b=list(np.deg2rad(TABLE_I_DEG["lambda_b"])), payload_offset=[0, 0, 1])
    assert isinstance(design.lambda_b, tuple)
    assert design.payload_offset == (0.0, 0.0, 1.0)
    assert all(isinstance(v, float) for v in design.payload_offset)
    assert design == dataclasses.replace(Design.paper(), payload_offset=(0.0, 0.0, 1.0))


# ------------------------------------------------------------------ validation
def assert_design_error(info: pytest.ExceptionInfo, field: str, value_text: str) -> None:
    """The error carries the field and names it and the value in its message."""
    assert info.value.field == field
    assert repr(field) in str(info.value)
    assert value_text in str(info.value)


def test_negative_length_refused():
    """A negative input-link length names l1 and its value."""
    with pytest.raises(DesignError, match="> 0") as info:
        Design(l1=-0.082)
    assert_design_error(info, "l1", "-0.082")


def test_zero_mass_refused():
    """A platform of zero mass is refused (masses must be > 0)."""
    with pytest.raises(DesignError, match="> 0") as info:
        Design(m_p=0.0)
    assert_design_error(info, "m_p", "0.0")


def test_five_offsets_refused():
    """λ_b with 5 values names the field and says that 6 are needed and 5 were given."""
    with pytest.raises(DesignError, match="exactly 6") as info:
        Design(lambda_b=tuple(np.deg2rad([0, 100, 120, 220, 240])))
    assert_design_error(info, "lambda_b", "got 5")


def test_short_coupler_refused():
    """l2 = 0.1 m is shorter than the 0.2237 m from A_i to B_i at θ = 0: it cannot assemble.

    The limit is derived here by the law of cosines in the horizontal plane
    (|A_i − B_i|² = (r_b + l1)² + r_p² − 2 (r_b + l1) r_p cos(λ_b − λ_p)), and the message
    must state it (to the 6 digits it prints).
    """
    d = Design.paper()
    reach = math.sqrt((d.r_b + d.l1) ** 2 + d.r_p**2
                      - 2 * (d.r_b + d.l1) * d.r_p * math.cos(d.lambda_b[0] - d.lambda_p[0]))
    with pytest.raises(DesignError, match="cannot assemble") as info:
        Design(l2=0.1)
    assert_design_error(info, "l2", "0.1")
    assert f"{reach:.6g}" in str(info.value)


def test_nan_refused():
    """A NaN length is refused as not finite."""
    with pytest.raises(DesignError, match="finite") as info:
        Design(r_b=float("nan"))
    assert_design_error(info, "r_b", "nan")


def test_nan_in_offsets_refused():
    """A NaN inside a sequence field names that field."""
    angles = list(Design.paper().lambda_p)
    angles[3] = float("nan")
    with pytest.raises(DesignError, match="finite") as info:
        Design(lambda_p=angles)
    assert_design_error(info, "lambda_p", "nan")


def test_unequal_leg_geometry_refused():
    """Offsets for which the six legs differ at θ = 0 admit no home pose (SPEC's definition)."""
    shifted = list(Design().lambda_p)
    shifted[2] += 0.1  # one platform joint moved along the circle: its leg is longer than the others at θ = 0
    with pytest.raises(DesignError, match="no home pose") as info:
        Design(lambda_p=tuple(shifted))
    assert info.value.field == "lambda_p"


@pytest.mark.parametrize("field", ["lambda_b", "lambda_p"])
def test_coincident_legs_refused(field):
    angles = list(getattr(Design(), field))
    angles[1] = angles[0] + 2 * np.pi  # the same point of the circle
    with pytest.raises(DesignError, match="legs 1 and 2 coincide") as info:
        Design(**{field: tuple(angles)})
    assert info.value.field == field


def test_a_design_singular_at_home_is_refused():
    """Platform joints at the base angles: every coupler points at the platform centre's vertical, a type II case.

    With λ_p = λ_b and r_p = r_b + l1 every coupler is vertical at home: the six rows of J_x have the same
    linear part (0, 0, 1), so J_x has rank 4 (z and the moments about x and y only are held).
    """
    d = Design()
    with pytest.raises(DesignError, match=r"J_x .* singular") as info:
        Design(lambda_p=d.lambda_b, r_p=d.r_b + d.l1)
    assert info.value.field == "lambda_p"


@pytest.mark.parametrize(("field", "value"), [("m_p", 1e308), ("l1", 1e-40), ("gravity_mps2", 1e12)])
def test_values_beyond_the_float_range_of_the_model_are_refused(field, value):
    with pytest.raises(DesignError, match="overflow or vanish") as info:
        Design(**{field: value})
    assert info.value.field == field


@pytest.mark.parametrize(("field", "value"), [("l1", "0.082"), ("lambda_b", ("a",) * 6)],
                         ids=["string-scalar", "string-in-sequence"])
def test_non_numeric_value_refused_with_design_error(field, value):
    """A non-numeric value (as a hand-edited TOML file may hold) is a DesignError naming the field,
    not a bare TypeError/ValueError from inside the checks."""
    with pytest.raises(DesignError) as info:
        Design(**{field: value})
    assert info.value.field == field


# ------------------------------------------------------------------ TOML
def test_toml_round_trip(tmp_path):
    """to_toml then from_toml gives an equal design, also for non-default values (exact floats)."""
    design = dataclasses.replace(Design.paper(), payload_mass=0.2, payload_offset=(0.01, -0.02, 0.03),
                                 link_damping=1e-3, rotor_teeth=200)
    path = tmp_path / "design.toml"
    design.to_toml(path)
    assert Design.from_toml(path) == design
    assert Design.from_toml(str(path)) == design


def test_written_toml_is_complete(tmp_path):
    """The written file parses on its own and holds every field (written atomically: no temp file left)."""
    path = tmp_path / "design.toml"
    Design.paper().to_toml(path)
    with open(path, "rb") as stream:
        table = tomllib.load(stream)
    assert set(table) == {f.name for f in dataclasses.fields(Design)}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design.toml"]


def test_failed_write_leaves_previous_file_intact(tmp_path, monkeypatch):
    """If the final rename fails, the old file is untouched and the temporary file is removed."""
    path = tmp_path / "design.toml"
    Design.paper().to_toml(path)
    before = path.read_bytes()

    def failing_replace(src, dst):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(rss6_pin.files.os, "replace", failing_replace)
    with pytest.raises(OSError, match="simulated"):
        dataclasses.replace(Design.paper(), payload_mass=0.2).to_toml(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design.toml"]


def test_partial_toml_takes_paper_values(tmp_path):
    """Missing keys take the paper's value."""
    path = tmp_path / "case2.toml"
    path.write_text("payload_mass = 0.2\n", encoding="utf-8")
    assert Design.from_toml(path) == dataclasses.replace(Design.paper(), payload_mass=0.2)


def test_unknown_toml_key_named(tmp_path):
    """An unknown key is a DesignError naming the key (a typo must not be silently ignored)."""
    path = tmp_path / "typo.toml"
    path.write_text("payload_mas = 0.2\n", encoding="utf-8")
    with pytest.raises(DesignError, match="unknown key") as info:
        Design.from_toml(path)
    assert info.value.field == "payload_mas"
    assert "'payload_mas'" in str(info.value)


def test_malformed_toml_refused(tmp_path):
    """A file that is not TOML is a DesignError naming the file."""
    path = tmp_path / "broken.toml"
    path.write_text("l1 = = 0.082\n", encoding="utf-8")
    with pytest.raises(DesignError, match="not valid TOML") as info:
        Design.from_toml(path)
    assert str(path) in str(info.value)


def test_invalid_value_in_toml_refused(tmp_path):
    """A TOML file with a well-formed but invalid value is refused by the same checks."""
    path = tmp_path / "bad.toml"
    path.write_text("l2 = 0.1\n", encoding="utf-8")
    with pytest.raises(DesignError, match="cannot assemble") as info:
        Design.from_toml(path)
    assert info.value.field == "l2"


def test_string_value_in_toml_refused(tmp_path):
    """``l1 = "0.082"`` (a quoted number) is a DesignError naming l1, not a TypeError."""
    path = tmp_path / "quoted.toml"
    path.write_text('l1 = "0.082"\n', encoding="utf-8")
    with pytest.raises(DesignError) as info:
        Design.from_toml(path)
    assert info.value.field == "l1"
