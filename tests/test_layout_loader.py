"""Layout files: valid ones load in SI; every malformed one gets its exact one-line message, exit 2."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import MECHANISMS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.errors import InputError
from iabcli.layout import load_layout

BASE = (MECHANISMS / "paper-8iab.yaml").read_text()
runner = CliRunner()


def _line_of(text: str, marker: str, nth: int = 1) -> int:
    count = 0
    for i, line in enumerate(text.splitlines(), start=1):
        if marker in line:
            count += 1
            if count == nth:
                return i
    raise AssertionError(f"marker {marker!r} not in text")


def _sub(old: str, new: str, count: int = 1):
    def f(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, count)

    return f


def _nth_sub(old: str, new: str, nth: int):
    def f(text: str) -> str:
        idx = -1
        for _ in range(nth):
            idx = text.index(old, idx + 1)
        return text[:idx] + new + text[idx + len(old) :]

    return f


OPEN_BOX_STL = """solid open
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 1 0
 endloop
endfacet
facet normal 0 -1 0
 outer loop
  vertex 0 0 0
  vertex 0 0 1
  vertex 1 0 0
 endloop
endfacet
endsolid open
"""

# (case id, mutation, marker of the offending line (nth occurrence), key, message)
CASES = [
    (
        "unknown-top-key",
        lambda t: t + "colour: red\n",
        ("colour:", 1),
        "colour",
        "unknown key (expected one of: name, description, head, materials, iab_types, contact, pressure, "
        "correction_box, requirements, supports, iabs, pneumatics)",
    ),
    (
        "unknown-nested-key",
        _sub("  friction: 0.5", "  friction: 0.5\n  stickiness: 2"),
        ("stickiness", 1),
        "contact.stickiness",
        "unknown key (expected one of: model, friction, torsional_friction)",
    ),
    (
        "duplicate-id",
        _sub("id: neck-R", "id: neck-L"),
        ("id: neck-L", 2),
        "iabs[1].id",
        "duplicate IAB id 'neck-L' (first at iabs[0])",
    ),
    (
        "shared-valve",
        _sub("valve: 1\n", "valve: 0\n"),
        ("valve: 0", 2),
        "iabs[1].valve",
        "valve 0 already drives IAB 'neck-L' (expected one valve per IAB)",
    ),
    (
        "zero-axis",
        _nth_sub("axis: [", "axis: [0, 0, 0] #", 1),
        ("axis: [0, 0, 0]", 1),
        "iabs[0].axis",
        "must be a non-zero direction (got [0, 0, 0])",
    ),
    (
        "nan-axis",
        _nth_sub("axis: [", "axis: [.nan, 0, 1] #", 3),
        ("axis: [.nan", 1),
        "iabs[2].axis",
        "component 0: expected a finite value, got nan",
    ),
    (
        "inf-mount",
        _nth_sub("mount: [", "mount: [.inf, 0, 1] #", 2),
        ("mount: [.inf", 1),
        "iabs[1].mount",
        "component 0: expected a finite value, got inf",
    ),
    (
        "negative-radius",
        _sub("radius: 2.75 cm", "radius: -2.75 cm"),
        ("radius: -2.75 cm", 1),
        "iab_types.dome-275.radius",
        "must be positive (got '-2.75 cm', expected a length > 0)",
    ),
    (
        "negative-thickness",
        _sub("thickness: 2.5 mm", "thickness: -1 mm"),
        ("thickness: -1 mm", 1),
        "iab_types.dome-275.thickness",
        "must be positive (got '-1 mm', expected a length > 0)",
    ),
    (
        "min-above-max",
        _sub("min: 3 psi", "min: 20 psi"),
        ("min: 20 psi", 1),
        "pressure.min",
        "minimum pressure above maximum (got 137895 Pa > 103421 Pa, expected min <= max)",
    ),
    (
        "wrong-units",
        _sub("mass: 5 kg", "mass: 5 m"),
        ("mass: 5 m", 1),
        "head.mass",
        "'5 m' is not a mass (expected units convertible to kg)",
    ),
    (
        "unparsable-quantity",
        _sub("max: 15 psi", "max: fifteen psi"),
        ("max: fifteen", 1),
        "pressure.max",
        "cannot read 'fifteen psi' as a pressure (expected a number in Pa or a value with units)",
    ),
    (
        "unknown-type",
        _sub("type: dome-275\n", "type: dome-999\n"),
        ("dome-999", 1),
        "iabs[0].type",
        "unknown IAB type 'dome-999' (expected one of: dome-275, dome-300)",
    ),
    (
        "unknown-contact-model",
        _sub("model: soft-finger", "model: sticky"),
        ("model: sticky", 1),
        "contact.model",
        "unknown value (got 'sticky', expected 'soft-finger', 'point-with-friction' or 'frictionless')",
    ),
    (
        "negative-valve",
        _sub("valve: 3\n", "valve: -1\n"),
        ("valve: -1", 1),
        "iabs[3].valve",
        "out of range (got -1, expected >= 0)",
    ),
    (
        "short-mount",
        _nth_sub("mount: [", "mount: [1 cm, 2 cm] #", 1),
        ("mount: [1 cm, 2 cm]", 1),
        "iabs[0].mount",
        "expected 3 values, got 2",
    ),
    (
        "negative-friction",
        _sub("friction: 0.5", "friction: -0.1"),
        ("friction: -0.1", 1),
        "contact.friction",
        "must not be negative (got -0.1, expected a number >= 0)",
    ),
    (
        "thick-wall",
        _sub("thickness: 2.5 mm", "thickness: 3 cm"),
        ("thickness: 3 cm", 1),
        "iab_types.dome-275.thickness",
        "wall as thick as the disc is wide (got H = 0.03 m, expected H < radius 0.0275 m)",
    ),
    ("missing-mass", _sub("  mass: 5 kg\n", ""), ("head:", 1), "head.mass", "missing required key"),
    (
        "empty-iabs",
        lambda t: t[: t.index("iabs:")] + "iabs: []\n",
        ("iabs: []", 1),
        "iabs",
        "too few items (got 0, expected at least 1)",
    ),
    (
        "bad-id",
        _sub("id: chin-R", "id: chin R!"),
        ("id: chin R!", 1),
        "iabs[7].id",
        "invalid name (got 'chin R!', expected at most 64 letters, digits and _ . + - starting with a letter or digit)",
    ),
    (
        "valve-not-integer",
        _sub("valve: 2\n", "valve: two\n"),
        ("valve: two", 1),
        "iabs[2].valve",
        "expected a whole number, got 'two'",
    ),
    (
        "duplicate-yaml-key",
        _sub("  friction: 0.5", "  friction: 0.5\n  friction: 0.6"),
        ("friction: 0.6", 1),
        "contact.friction",
        "duplicate key 'friction'",
    ),
    (
        "unknown-material",
        _sub("material: dragon-skin-10", "material: unobtainium"),
        ("unobtainium", 1),
        "iab_types.dome-275.material",
        None,
    ),
    (
        "ray-misses",
        _nth_sub("axis: [", "axis: [1, 0, 0] #", 1),
        ("axis: [1, 0, 0]", 1),
        "iabs[0].axis",
        "IAB 'neck-L' ray misses the head",
    ),
    (
        "mount-inside",
        _nth_sub("mount: [", "mount: [0 mm, 0 mm, 0 mm] #", 2),
        ("mount: [0 mm, 0 mm, 0 mm]", 1),
        "iabs[1].mount",
        "IAB 'neck-R' mount lies inside the head",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_malformed_layout_one_line_exit_2(tmp_path, case):
    _name, mutate, (marker, nth), key, message = case
    text = mutate(BASE)
    path = tmp_path / "layout.yaml"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    line = _line_of(text, marker, nth)
    prefix = f"{path}:{line}: {key}: "
    assert result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith(prefix), result.stderr
    if message is not None:
        assert result.stderr == prefix + message + "\n"
    assert result.stdout == ""


def test_malformed_yaml_syntax(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nhead: [1,\n")
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2
    assert re.fullmatch(rf"{re.escape(str(path))}:\d+: invalid YAML: .+\n", result.stderr)


def test_missing_mesh_and_open_mesh(tmp_path):
    head = "head:\n  shape: ellipsoid\n  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]\n"
    assert head in BASE
    missing = BASE.replace(head, "head:\n  shape: mesh\n  mesh: nothere.stl\n")
    path = tmp_path / "layout.yaml"
    path.write_text(missing)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2
    line = _line_of(missing, "mesh: nothere.stl")
    assert result.stderr == (
        f"{path}:{line}: head.mesh: mesh file not found (got 'nothere.stl', "
        f"looked for {tmp_path / 'nothere.stl'})\n"
    )

    (tmp_path / "open.stl").write_text(OPEN_BOX_STL)
    opened = BASE.replace(head, "head:\n  shape: mesh\n  mesh: open.stl\n")
    path.write_text(opened)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2
    line = _line_of(opened, "mesh: open.stl")
    assert result.stderr.startswith(f"{path}:{line}: head.mesh: ")
    assert "watertight" in result.stderr


def test_valid_layout_loads_in_si():
    loaded = load_layout(MECHANISMS / "paper-8iab.yaml")
    L = loaded.layout
    assert L.name == "paper-8iab"
    assert len(L.iabs) == 8
    assert L.pressure.min_pa == pytest.approx(3 * 6894.757293168, rel=1e-9)
    assert L.pressure.max_pa == pytest.approx(15 * 6894.757293168, rel=1e-9)
    assert L.iab_types["dome-275"].radius_m == pytest.approx(0.0275)
    assert L.head.mass_kg == 5.0
    for iab in L.iabs:
        assert math.isclose(np.linalg.norm(iab.axis), 1.0, rel_tol=1e-12)
    assert len(loaded.sha256) == 64
    assert loaded.line_of("iabs[2].valve") == _line_of(BASE, "valve: 2")


@pytest.mark.parametrize("name", ["paper-8iab", "symmetric-12iab", "minimal-6iab", "mesh-8iab"])
def test_bundled_layouts_check(name):
    result = runner.invoke(app, ["check", str(MECHANISMS / f"{name}.yaml")])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith(f"{MECHANISMS / name}.yaml: ok (layout '{name}'")


def test_schema_is_json_schema():
    import json

    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert schema["title"] == "iab layout"
    assert set(schema["required"]) >= {"name", "head", "iab_types", "pressure", "iabs"}
    assert schema["additionalProperties"] is False


_LINES = BASE.splitlines(keepends=True)


@st.composite
def mutated_layouts(draw):
    lines = list(_LINES)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "value", "garble", "indent"]))
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "value" and ":" in lines[i]:
            k, _, _ = lines[i].partition(":")
            junk = draw(
                st.sampled_from(
                    [
                        "",
                        "-1",
                        "1e400",
                        ".nan",
                        "[1, 2]",
                        "{a: 1}",
                        "'x'",
                        "0 psi",
                        "3 kg",
                        "[0, 0, 0]",
                        "true",
                        "~",
                        "[1 mm, 2 mm, nan mm]",
                    ]
                )
            )
            lines[i] = f"{k}: {junk}\n"
        elif op == "garble":
            line = lines[i]
            j = draw(st.integers(0, max(len(line) - 1, 0)))
            ch = draw(st.sampled_from(list(":[]{}-#'\"\t ,&*!|>%@`")))
            lines[i] = line[:j] + ch + line[j + 1 :]
        elif op == "indent":
            lines[i] = "  " + lines[i]
        if not lines:
            break
    return "".join(lines)


@settings(
    max_examples=60,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(text=mutated_layouts())
def test_mutations_never_traceback(tmp_path, text):
    path = tmp_path / "m.yaml"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code in (0, 2), (result.exit_code, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    if result.exit_code == 2:
        lines = result.stderr.splitlines()
        assert all(line.startswith(f"{path}") for line in lines)
        assert len(lines) == 1 or lines[-1] == f"{path}: {len(lines) - 1} errors"


def test_load_layout_raises_input_error(tmp_path):
    path = tmp_path / "l.yaml"
    path.write_text(BASE.replace("mass: 5 kg", "mass: 0 kg"))
    with pytest.raises(InputError) as info:
        load_layout(path)
    assert info.value.key == "head.mass"
    assert info.value.line == _line_of(BASE, "mass: 5 kg")
