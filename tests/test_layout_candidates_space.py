"""The design-space keys of candidate sets: ring stiffness, pressure range, optional and bounded
supports — bad values get one ``FILE:LINE: key: message`` line and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.layout.candidates import load_candidates

runner = CliRunner()
BUNDLED = Path(__file__).resolve().parent.parent / "mechanisms" / "candidates"
BASE = (BUNDLED / "head-24-headrest.yaml").read_text()

BAD = [
    (
        "ring_c4: {min: 1.0 MPa, max: 2.0 MPa}",
        "ring_c4: {min: -1 MPa, max: 2.0 MPa}",
        "sizes.ring_c4.min: must be positive (got '-1 MPa', expected a pressure > 0)",
    ),
    (
        "ring_c4: {min: 1.0 MPa, max: 2.0 MPa}",
        "ring_c4: {min: 3 MPa, max: 2.0 MPa}",
        "sizes.ring_c4.min: empty range (got min 3e+06 Pa > max 2e+06 Pa)",
    ),
    (
        "pressure_min: {min: 1 kPa, max: 3 psi}",
        "pressure_min: {min: 1000, max: 3 psi}",
        "sizes.pressure_min.min: needs units (got 1000, expected a pressure such as '1 kPa')",
    ),
    (
        "pressure_min: {min: 1 kPa, max: 3 psi}",
        "pressure_min: {min: 20 psi, max: 30 psi}",
        "sizes.pressure_min.min: floor range starts at or above the highest ceiling "
        "(got 137895 Pa >= 103421 Pa)",
    ),
    (
        "pressure_min: {min: 1 kPa, max: 3 psi}",
        "pressure_max: {min: 0.5 kPa, max: 0.8 kPa}",
        "sizes.pressure_max.max: ceiling range ends at or below the lowest floor "
        "(got 800 Pa <= 6894.76 Pa)",
    ),
    (
        "stiffness_range: {min: 5 kN/m, max: 20 kN/m}",
        "stiffness_range: {min: 25 kN/m, max: 20 kN/m}",
        "supports[0].stiffness_range.min: empty range (got min 25000 N/m > max 20000 N/m)",
    ),
    (
        "stiffness_range: {min: 5 kN/m, max: 20 kN/m}",
        "stiffness_range: {min: -5 kN/m, max: 20 kN/m}",
        "supports[0].stiffness_range.min: must be positive (got '-5 kN/m', expected a "
        "stiffness > 0)",
    ),
    (
        "area_range: {min: 60 cm^2, max: 120 cm^2}",
        "area_range: {min: 60, max: 120 cm^2}",
        "supports[0].area_range.min: needs units (got 60, expected an area such as '60 cm^2')",
    ),
    (
        "optional: true",
        "optional: maybe",
        "supports[0].optional: expected true or false, got 'maybe'",
    ),
]


def _check(tmp_path: Path, text: str):
    """``iab check`` of ``text``: (path, result), the exit code asserted to be 2."""
    path = tmp_path / "c.yaml"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2, result.output
    return path, result


def _line(text: str, marker: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if marker in line)


@pytest.mark.parametrize(("old", "new", "message"), BAD, ids=[b[2].split(":")[0] for b in BAD])
def test_bad_design_space_values(tmp_path, old, new, message):
    assert old in BASE
    text = BASE.replace(old, new, 1)
    path, result = _check(tmp_path, text)
    marker = new.split("\n")[-1].strip()  # the line the error must name
    assert result.stderr == f"{path}:{_line(text, marker)}: {message}\n"
    assert result.stdout == ""


def test_bundled_sets_carry_the_design_space():
    for name in ("head-24.yaml", "head-24-headrest.yaml"):
        sz = load_candidates(BUNDLED / name).candidates.sizes
        assert (sz.ring_c4.lo_pa, sz.ring_c4.hi_pa) == (1.0e6, 2.0e6)
        assert sz.pressure_min.lo_pa == 1000.0
        assert sz.pressure_min.hi_pa == pytest.approx(3 * 6894.757, rel=1e-6)
        assert sz.pressure_max is None
    (rest,) = load_candidates(BUNDLED / "head-24-headrest.yaml").candidates.supports
    assert rest.optional
    assert (rest.stiffness_range.lo_n_per_m, rest.stiffness_range.hi_n_per_m) == (5e3, 20e3)
    assert rest.area_range.lo_m2 == pytest.approx(60e-4)
    assert rest.area_range.hi_m2 == pytest.approx(120e-4)


def test_stiffness_bounds_need_a_linear_support(tmp_path):
    text = BASE.replace(
        "    stiffness: 10 kN/m\n", "    force_indentation: [[2 mm, 8 N], [5 mm, 30 N]]\n"
    )
    _, result = _check(tmp_path, text)
    assert result.stderr.endswith(
        "supports[0]: stiffness_range needs a linear stiffness, not force_indentation\n"
    )
