"""Tests of flexflight.model_io: reading models from TOML."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from flexflight.errors import InputError
from flexflight.model import DEFAULT_FORMULATION, HarmonicMotion, Load, Member, Model, Section, Support
from flexflight.model_io import load_model, member_start_tangent, model_from_dict

S2 = math.sqrt(0.5)

# A valid model exercising every form; the bad-input cases below edit it.
VALID = """\
title = "45 degree bend"
description = "Bathe-Bolourchi bend"
gravity = [0.0, 0.0, -9.81]

[points]
root = [0.0, 0.0, 0.0]
tip = [29.28932188134524, 70.71067811865476, 0.0]
far = [29.28932188134524, 80.71067811865476, 0.0]

[sections.square]
EA = 1.0e7
GA2 = 5.0e6
GA3 = 5.0e6
GJ = 8.333e5
EI2 = 8.333e5
EI3 = 8.333e5
mass_per_length = 2.5
inertia = [0.1, 0.05, 0.05]
cg_offset = [0.0, 0.01, -0.02]

[sections.soft]
compliance = [
  [1e-6, 0, 0, 0, 0, 0],
  [0, 2e-6, 0, 0, 0, 0],
  [0, 0, 2e-6, 0, 0, 0],
  [0, 0, 0, 1e-5, 0, 0],
  [0, 0, 0, 0, 2e-5, 1e-6],
  [0, 0, 0, 0, 1e-6, 4e-5],
]
inertia = [[0.2, 0.0, 0.0], [0.0, 0.1, 0.01], [0.0, 0.01, 0.1]]

[members.bend]
start = "root"
end = "tip"
section = "square"
elements = 8
orientation = [0.0, 0.0, 1.0]
arc_center = [100.0, 0.0, 0.0]

[members.stub]
start = "tip"
end = "far"
section = "soft"
elements = 3
nodes_per_element = 3
formulation = "d"
orientation = [1.0, 0.0, 0.0]
twist_deg = 90.0

[supports.root]
point = "root"
type = "clamped"

[supports.shaker]
point = "far"
type = "prescribed"
displacement = [0.0, 0.0, 0.001]
rotation = [0.0, 0.1, 0.0]

[supports.shaker.motion]
frequency_hz = 9.0
translation_amplitude = [0.0, 0.0, 0.006]
phase_deg = 90.0

[loads.tip]
type = "point_force"
point = "tip"
value = [0.0, 0.0, 300.0]
follower = true

[loads.wind]
type = "distributed_moment"
member = "stub"
value = [1.0, 0.0, 0.0]
"""


def write(tmp_path, text, name="model.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def replace(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


# --------------------------------------------------------------------------- valid input


def test_valid_model_round_trips(tmp_path):
    path = write(tmp_path, VALID)
    model = load_model(path)
    assert isinstance(model, Model)
    assert model.source == str(path)
    np.testing.assert_array_equal(model.gravity, [0.0, 0.0, -9.81])
    assert list(model.points) == ["root", "tip", "far"]
    np.testing.assert_array_equal(model.points["tip"], [29.28932188134524, 70.71067811865476, 0.0])

    sq = model.sections["square"]
    assert isinstance(sq, Section) and sq.name == "square"
    np.testing.assert_array_equal(sq.stiffness, np.diag([1e7, 5e6, 5e6, 8.333e5, 8.333e5, 8.333e5]))
    assert sq.mass_per_length == 2.5
    np.testing.assert_array_equal(sq.inertia, np.diag([0.1, 0.05, 0.05]))
    np.testing.assert_array_equal(sq.cg_offset, [0.0, 0.01, -0.02])

    soft = model.sections["soft"]
    compliance = np.diag([1e-6, 2e-6, 2e-6, 1e-5, 2e-5, 4e-5])
    compliance[4, 5] = compliance[5, 4] = 1e-6
    np.testing.assert_allclose(soft.stiffness, np.linalg.inv(compliance), rtol=1e-12)
    np.testing.assert_array_equal(soft.stiffness, soft.stiffness.T)
    assert soft.mass_per_length == 0.0
    np.testing.assert_array_equal(soft.inertia, [[0.2, 0, 0], [0, 0.1, 0.01], [0, 0.01, 0.1]])
    np.testing.assert_array_equal(soft.cg_offset, np.zeros(3))

    bend, stub = model.members
    assert isinstance(bend, Member)
    assert (bend.name, bend.start, bend.end, bend.section, bend.elements) == ("bend", "root", "tip", "square", 8)
    assert (bend.nodes_per_element, bend.formulation, bend.twist) == (2, DEFAULT_FORMULATION, 0.0)
    assert isinstance(bend.orientation, np.ndarray) and isinstance(bend.arc_center, np.ndarray)
    np.testing.assert_array_equal(bend.orientation, [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(bend.arc_center, [100.0, 0.0, 0.0])
    assert (stub.nodes_per_element, stub.elements, stub.arc_center) == (3, 3, None)
    assert stub.twist == pytest.approx(math.pi / 2)

    clamp, shaker = model.supports
    assert isinstance(clamp, Support)
    assert (clamp.name, clamp.point, clamp.kind, clamp.motion) == ("root", "root", "clamped", None)
    np.testing.assert_array_equal(clamp.displacement, np.zeros(3))
    assert (shaker.point, shaker.kind) == ("far", "prescribed")
    np.testing.assert_array_equal(shaker.displacement, [0, 0, 0.001])
    np.testing.assert_array_equal(shaker.rotation, [0, 0.1, 0])
    assert isinstance(shaker.motion, HarmonicMotion)
    assert shaker.motion.frequency_hz == 9.0
    np.testing.assert_array_equal(shaker.motion.translation_amplitude, [0, 0, 0.006])
    np.testing.assert_array_equal(shaker.motion.rotation_amplitude, np.zeros(3))
    assert shaker.motion.phase == pytest.approx(math.pi / 2)

    tip, wind = model.loads
    assert isinstance(tip, Load)
    assert (tip.name, tip.kind, tip.target, tip.follower) == ("tip", "point_force", "tip", True)
    np.testing.assert_array_equal(tip.value, [0, 0, 300.0])
    assert (wind.kind, wind.target, wind.follower) == ("distributed_moment", "stub", False)


def test_minimal_model_defaults():
    data = {
        "points": {"a": [0, 0, 0], "b": [1, 0, 0]},
        "sections": {"s": {"stiffness": np.eye(6).tolist()}},
        "members": {"m": {"start": "a", "end": "b", "section": "s", "elements": 1, "orientation": [0, 1, 0]}},
    }
    model = model_from_dict(data, "mem.toml")
    assert model.source == "mem.toml"
    assert model.supports == () and model.loads == ()
    np.testing.assert_array_equal(model.gravity, np.zeros(3))
    np.testing.assert_array_equal(model.sections["s"].stiffness, np.eye(6))
    m = model.members[0]
    assert (m.nodes_per_element, m.formulation, m.twist, m.arc_center) == (2, DEFAULT_FORMULATION, 0.0, None)


def test_slightly_asymmetric_stiffness_is_symmetrised():
    k = np.eye(6) * 1e6
    k[0, 1] = 1.0
    k[1, 0] = 1.0 + 1e-7  # relative asymmetry 1e-13
    data = {
        "points": {"a": [0, 0, 0], "b": [1, 0, 0]},
        "sections": {"s": {"stiffness": k.tolist()}},
        "members": {"m": {"start": "a", "end": "b", "section": "s", "elements": 1, "orientation": [0, 1, 0]}},
    }
    s = model_from_dict(data, "x.toml").sections["s"].stiffness
    np.testing.assert_array_equal(s, s.T)


def test_member_start_tangent():
    np.testing.assert_allclose(member_start_tangent([0, 0, 0], [2, 0, 0], None), [1, 0, 0])
    np.testing.assert_allclose(
        member_start_tangent([0, 0, 0], [100 - 100 * S2, 100 * S2, 0], [100, 0, 0]), [0, 1, 0], atol=1e-14
    )
    # a 135 degree arc still starts toward the end along the shorter arc
    np.testing.assert_allclose(
        member_start_tangent([1, 0, 0], [-S2, 0, -S2], [0, 0, 0]), [0, 0, -1], atol=1e-14
    )
    with pytest.raises(ValueError):
        member_start_tangent([1, 0, 0], [-1, 0, 0], [0, 0, 0])


# --------------------------------------------------------------------------- bad input

BAD_CASES = {
    "unknown top-level key": (lambda t: "colour = 'red'\n" + t, "colour"),
    "unknown section key": (lambda t: replace(t, "EA = 1.0e7", "EA = 1.0e7\nE = 1.0e7"), "sections.square.E"),
    "unknown member key": (lambda t: replace(t, "elements = 8", "elements = 8\nelement = 8"),
                           "members.bend.element"),
    "unknown load key": (lambda t: replace(t, "follower = true", "follower = true\nscale = 2"),
                         "loads.tip.scale"),
    "unknown motion key": (lambda t: replace(t, "frequency_hz = 9.0", "frequency_hz = 9.0\nomega = 1"),
                           "supports.shaker.motion.omega"),
    "wrong type string for number": (lambda t: replace(t, "EA = 1.0e7", "EA = 'big'"), "sections.square.EA"),
    "wrong type for section name": (lambda t: replace(t, 'section = "square"', "section = 1"),
                                    "members.bend.section"),
    "wrong vector length": (lambda t: replace(t, "root = [0.0, 0.0, 0.0]", "root = [0.0, 0.0]"), "points.root"),
    "wrong gravity type": (lambda t: replace(t, "gravity = [0.0, 0.0, -9.81]", "gravity = -9.81"), "gravity"),
    "bool in vector": (lambda t: replace(t, "value = [0.0, 0.0, 300.0]", "value = [0.0, true, 300.0]"),
                       "loads.tip.value"),
    "float elements": (lambda t: replace(t, "elements = 8", "elements = 8.0"), "members.bend.elements"),
    "bool elements": (lambda t: replace(t, "elements = 8", "elements = true"), "members.bend.elements"),
    "zero elements": (lambda t: replace(t, "elements = 8", "elements = 0"), "members.bend.elements"),
    "bad nodes_per_element": (lambda t: replace(t, "nodes_per_element = 3", "nodes_per_element = 4"),
                              "members.stub.nodes_per_element"),
    "bad formulation": (lambda t: replace(t, 'formulation = "d"', 'formulation = "q"'), "members.stub.formulation"),
    "missing member key": (lambda t: replace(t, "elements = 8\n", ""), "members.bend.elements"),
    "missing orientation": (lambda t: replace(t, "orientation = [0.0, 0.0, 1.0]\n", ""),
                            "members.bend.orientation"),
    "missing points table": (lambda t: t[: t.index("[points]")] + t[t.index("[sections.square]") :], "points"),
    "partial shorthand": (lambda t: replace(t, "GJ = 8.333e5\n", ""), "sections.square.GJ"),
    "two section forms": (lambda t: replace(t, "EA = 1.0e7", "EA = 1.0e7\nstiffness = 1"), "sections.square"),
    "negative shorthand": (lambda t: replace(t, "GA2 = 5.0e6", "GA2 = -5.0e6"), "sections.square.GA2"),
    "negative mass": (lambda t: replace(t, "mass_per_length = 2.5", "mass_per_length = -2.5"),
                      "sections.square.mass_per_length"),
    "axial cg offset": (lambda t: replace(t, "cg_offset = [0.0, 0.01", "cg_offset = [0.1, 0.01"),
                        "sections.square.cg_offset"),
    "indefinite inertia": (lambda t: replace(t, "[0.0, 0.1, 0.01], [0.0, 0.01, 0.1]", "[0.0, 0.1, 1], [0.0, 1, 0.1]"),
                           "sections.soft.inertia"),
    "compliance not positive definite": (lambda t: replace(t, "[0, 0, 0, 1e-5, 0, 0]", "[0, 0, 0, -1e-5, 0, 0]"),
                                         "sections.soft.compliance"),
    "compliance not symmetric": (lambda t: replace(t, "[0, 0, 0, 0, 1e-6, 4e-5]", "[0, 0, 0, 0, 3e-6, 4e-5]"),
                                 "sections.soft.compliance"),
    "unknown start point": (lambda t: replace(t, 'start = "root"', 'start = "rot"'), "members.bend.start"),
    "same start and end": (lambda t: replace(t, 'end = "far"', 'end = "tip"'), "members.stub.end"),
    "unknown section": (lambda t: replace(t, 'section = "square"', 'section = "round"'), "members.bend.section"),
    "unknown load member": (lambda t: replace(t, 'member = "stub"', 'member = "stab"'), "loads.wind.member"),
    "unknown support point": (lambda t: replace(t, 'point = "root"', 'point = "roof"'), "supports.root.point"),
    "unequal arc radii": (lambda t: replace(t, "arc_center = [100.0, 0.0, 0.0]", "arc_center = [101.0, 0.0, 0.0]"),
                          "members.bend.arc_center"),
    "collinear arc": (lambda t: replace(t, "arc_center = [100.0, 0.0, 0.0]",
                                        "arc_center = [14.64466094067262, 35.35533905932738, 0.0]"),
                      "members.bend.arc_center"),
    "orientation parallel to arc tangent": (
        lambda t: replace(t, "orientation = [0.0, 0.0, 1.0]", "orientation = [0.0, -2.0, 0.0]"),
        "members.bend.orientation"),
    "orientation parallel to straight tangent": (
        lambda t: replace(t, "orientation = [1.0, 0.0, 0.0]", "orientation = [0.0, 1.0, 0.0]"),
        "members.stub.orientation"),
    "zero orientation": (lambda t: replace(t, "orientation = [1.0, 0.0, 0.0]", "orientation = [0.0, 0.0, 0.0]"),
                         "members.stub.orientation"),
    "point on no member": (lambda t: replace(t, "[sections.square]", "lonely = [5.0, 5.0, 5.0]\n\n[sections.square]"),
                           "points.lonely"),
    "prescribed-only key on clamped support": (
        lambda t: replace(t, 'type = "clamped"', 'type = "clamped"\ndisplacement = [0.0, 0.0, 0.0]'),
        "supports.root.displacement"),
    "bad support type": (lambda t: replace(t, 'type = "clamped"', 'type = "welded"'), "supports.root.type"),
    "two supports on one point": (lambda t: replace(t, 'point = "far"', 'point = "root"'), "supports.shaker.point"),
    "zero frequency": (lambda t: replace(t, "frequency_hz = 9.0", "frequency_hz = 0.0"),
                       "supports.shaker.motion.frequency_hz"),
    "point key on distributed load": (lambda t: replace(t, 'member = "stub"', 'member = "stub"\npoint = "tip"'),
                                      "loads.wind.point"),
    "member key on point load": (lambda t: replace(t, 'point = "tip"', 'point = "tip"\nmember = "bend"'),
                                 "loads.tip.member"),
    "bad load type": (lambda t: replace(t, 'type = "point_force"', 'type = "pressure"'), "loads.tip.type"),
    "non-bool follower": (lambda t: replace(t, "follower = true", "follower = 1"), "loads.tip.follower"),
    "string title": (lambda t: replace(t, 'title = "45 degree bend"', "title = 45"), "title"),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_input_names_file_and_key(tmp_path, case):
    edit, key = BAD_CASES[case]
    path = write(tmp_path, edit(VALID), name="bad_model.toml")
    with pytest.raises(InputError) as info:
        load_model(path)
    err = info.value
    assert err.source == str(path)
    assert err.key == key
    assert str(path) in str(err) and key in str(err)
    assert err.exit_status == 2


STIFF = np.diag([1e7, 5e6, 5e6, 8e5, 8e5, 8e5])


@pytest.mark.parametrize(
    "stiffness, fragment",
    [
        (np.diag([1e7, 5e6, 5e6, 8e5, 8e5, -8e5]), "positive-definite"),
        (STIFF + np.outer(np.eye(6)[0], np.eye(6)[1]) * 1e3, "symmetric"),
        (np.ones((6, 6)), "positive-definite"),
        (np.eye(5), "6x6"),
    ],
    ids=["negative-diagonal", "asymmetric", "singular", "wrong-shape"],
)
def test_bad_stiffness(tmp_path, stiffness, fragment):
    rows = ",\n".join("  [" + ", ".join(repr(float(x)) for x in row) + "]" for row in stiffness)
    text = replace(VALID, "[sections.soft]\n", "[sections.soft]\nstiffness = [\n" + rows + "\n]\n")
    text = text[: text.index("compliance = [")] + text[text.index("inertia = [[") :]
    path = write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_model(path)
    assert info.value.key == "sections.soft.stiffness"
    assert fragment in str(info.value) and str(path) in str(info.value)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(InputError) as info:
        load_model(path)
    assert info.value.key == "<file>" and "nope.toml" in str(info.value)


def test_toml_syntax_error(tmp_path):
    path = write(tmp_path, "points = [\n", name="broken.toml")
    with pytest.raises(InputError) as info:
        load_model(path)
    assert info.value.key == "<toml>" and "broken.toml" in str(info.value)


def test_unknown_key_lists_allowed_keys(tmp_path):
    path = write(tmp_path, replace(VALID, "elements = 8", "elements = 8\nelement = 8"))
    with pytest.raises(InputError) as info:
        load_model(path)
    msg = str(info.value)
    for allowed in ("start", "end", "section", "elements", "orientation", "arc_center", "twist_deg"):
        assert allowed in msg


@pytest.mark.parametrize("table, key", [
    ("[substructure]\nmodes = -1\n", "substructure.modes"),
    ("[substructure]\nmodes = 2.5\n", "substructure.modes"),
    ("[substructure]\nload_vectors = 1\n", "substructure.load_vectors"),
    ("[substructure]\nmode = 3\n", "substructure.mode"),
])
def test_bad_substructure_options_name_the_key(tmp_path, table, key):
    path = write(tmp_path, VALID + "\n" + table)
    with pytest.raises(InputError) as exc:
        load_model(path)
    assert key in str(exc.value) and str(path) in str(exc.value)


def test_substructure_options_are_read(tmp_path):
    model = load_model(write(tmp_path, VALID + "\n[substructure]\nmodes = 4\nload_vectors = false\n"))
    assert model.substructure.modes == 4 and model.substructure.load_vectors is False


@pytest.mark.parametrize("before, after, key", [
    ("", "[static]\nsolver = \"fixedpoint\"\n", "static.solver"),
    ("", "[static]\nsolver = 1\n", "static.solver"),
    ("", "[static]\nsolvr = \"newton\"\n", "static.solvr"),
    ("static = 1\n", "", "static"),
])
def test_bad_static_options_name_the_key(tmp_path, before, after, key):
    path = write(tmp_path, before + VALID + "\n" + after)
    with pytest.raises(InputError) as exc:
        load_model(path)
    assert key in str(exc.value) and str(path) in str(exc.value)


def test_static_solver_is_read_and_defaults_to_newton(tmp_path):
    assert load_model(write(tmp_path, VALID)).static.solver == "newton"
    model = load_model(write(tmp_path, VALID + "\n[static]\nsolver = \"fixed_point\"\n"))
    assert model.static.solver == "fixed_point"
