"""Tensile-curve reader: the real database files, the plain CSV, exact messages for bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.errors import InputError
from iabcli.layout.tensile import read_tensile_csv
from iabcli.units import PSI_PA

DATA = Path(__file__).parent / "data" / "materials"


def test_database_files_read_the_engineering_columns():
    c = read_tensile_csv(DATA / "dragon-skin-10-medium-tensile.csv")
    assert c.format == "srmd" and c.stretch.size == 457
    assert c.columns == ("Engineering Strain", "Engineering Stress (MPa)")
    # first data row (line 19): 0.2;0.0436...;0.00207...;0.0445783731527225;0.00198801196097173
    assert c.line[0] == 19 and c.line[-1] == 475
    assert c.stretch[0] == pytest.approx(1.0445783731527225, rel=1e-15)
    assert c.nominal_stress_pa[0] == pytest.approx(1988.01196097173, rel=1e-12)
    assert c.metadata["Material"] == "DragonSkin10" and c.metadata["Standard"] == "ASTM D412"
    assert np.all(np.diff(c.stretch) > 0)
    assert c.sha256 == "01cbda9d2aabe7bd32aa16f0464ece700ab5872a8e225948c9a3fa91f00cbbf2"
    e = read_tensile_csv(DATA / "ecoflex-00-30-tensile.csv")
    assert e.stretch.size == 705 and e.metadata["Material"] == "EcoFlex30"
    assert e.stretch[-1] == pytest.approx(17.06818) and e.nominal_stress_pa[-1] == pytest.approx(
        1.35949e6
    )


@pytest.mark.parametrize(
    "header,rows,lam,pa",
    [
        ("stretch,nominal_stress_kpa", ["1.0,0", "1.5,12.5"], [1.0, 1.5], [0.0, 12500.0]),
        ("engineering_strain,engineering_stress_mpa", ["0.5,0.1"], [1.5], [1e5]),
        ("engineering_strain_percent,nominal_stress_psi", ["250,2"], [3.5], [2 * PSI_PA]),
        ("Nominal_Stress_Pa, Stretch", ["7, 2"], [2.0], [7.0]),
    ],
)
def test_plain_csv_columns_and_units(tmp_path, header, rows, lam, pa):
    f = tmp_path / "curve.csv"
    f.write_text("# a comment\n\n" + header + "\n" + "\n".join(rows) + "\n")
    c = read_tensile_csv(f)
    assert c.format == "csv" and c.metadata == {}
    np.testing.assert_allclose(c.stretch, lam, rtol=1e-15)
    np.testing.assert_allclose(c.nominal_stress_pa, pa, rtol=1e-15)
    assert list(c.line) == list(range(4, 4 + len(rows)))


SRMD_HEAD = (
    "PARAMETER;INFO;URL;;\nMaterial;X;;;\n;;;;\n"
    "Time (s);True Strain;True Stress (MPa);Engineering Strain;Engineering Stress (MPa)\n"
)


@pytest.mark.parametrize(
    "text,message",
    [
        (
            "stretch,nominal_stress_kpa\n1.2,abc\n",
            "{f}:2: nominal_stress_kpa: not a number (got 'abc')",
        ),
        (
            "stretch,stress\n",
            "{f}:1: stress: unknown column (expected one of stretch, "
            "engineering_strain, engineering_strain_percent and one of nominal_stress_pa|kpa|mpa|psi or "
            "engineering_stress_pa|kpa|mpa|psi)",
        ),
        (
            "nominal_stress_kpa\n1\n",
            "{f}:1: header: missing a strain column (expected one of "
            "stretch, engineering_strain, engineering_strain_percent)",
        ),
        (
            "stretch,engineering_strain,nominal_stress_kpa\n",
            "{f}:1: header: more than one strain "
            "column (expected one of stretch, engineering_strain, engineering_strain_percent)",
        ),
        (
            "stretch\n1\n",
            "{f}:1: header: missing a stress column (expected e.g. nominal_stress_kpa)",
        ),
        ("stretch,nominal_stress_kpa\n1.2,3\n1.3\n", "{f}:3: row: expected 2 cells (got 1)"),
        (
            "stretch,nominal_stress_kpa\n-1.2,3\n",
            "{f}:2: stretch: must be positive (got -1.2; the stretch must be positive)",
        ),
        (
            "engineering_strain,nominal_stress_kpa\n-1,3\n",
            "{f}:2: engineering_strain: must be > -1 (got -1; the stretch must be positive)",
        ),
        (
            "stretch,nominal_stress_kpa\n1.2,inf\n",
            "{f}:2: nominal_stress_kpa: must be finite (got 'inf')",
        ),
        ("stretch,nominal_stress_kpa\n1.2,\n", "{f}:2: nominal_stress_kpa: missing (empty cell)"),
        ("# c\nstretch,nominal_stress_kpa\n", "{f}:2: header: no data rows after the header"),
        (
            "# only a comment\n",
            "{f}:1: header: no header line (expected e.g. stretch,"
            "nominal_stress_kpa or the Soft Robotics Materials Database format)",
        ),
        (
            "PARAMETER;INFO\nMaterial;X\n",
            "{f}:2: header: no column header line (expected a row "
            "starting 'Time (s);True Strain;...' with 'Engineering Strain' and 'Engineering Stress (MPa)')",
        ),
        (
            "PARAMETER;INFO\nTime (s);True Strain;Engineering Strain\n",
            "{f}:2: header: missing column "
            "'Engineering Stress (MPa)' (got 'Time (s);True Strain;Engineering Strain')",
        ),
        (
            SRMD_HEAD + "0.1;0.1;0.1;0.1;0.01\n0.2;0.2;0.2;x;0.02\n",
            "{f}:6: Engineering Strain: not a number (got 'x')",
        ),
        (
            SRMD_HEAD + "0.1;0.1;0.1\n",
            "{f}:5: row: expected at least 5 ';'-separated cells (got 3)",
        ),
        (
            SRMD_HEAD + "0.1;0.1;0.1;-2;0.01\n",
            "{f}:5: Engineering Strain: must be > -1 (got -2; "
            "stretch = 1 + strain must be positive)",
        ),
        (SRMD_HEAD + ";;;;\n", "{f}:4: header: no data rows after the column header"),
    ],
)
def test_bad_files_one_line_with_file_line_column(tmp_path, text, message):
    f = tmp_path / "curve.csv"
    f.write_text(text)
    with pytest.raises(InputError) as exc:
        read_tensile_csv(f)
    assert exc.value.one_line() == message.format(f=str(f))


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError) as exc:
        read_tensile_csv(tmp_path / "none.csv")
    assert exc.value.one_line() == f"{tmp_path / 'none.csv'}: file not found"
    f = tmp_path / "bin.csv"
    f.write_bytes(b"stretch,nominal_stress_kpa\n\xff\xfe\n")
    with pytest.raises(InputError) as exc:
        read_tensile_csv(f)
    assert exc.value.one_line() == f"{f}:2: not UTF-8 text (expected a tensile CSV)"
    with pytest.raises(InputError) as exc:
        read_tensile_csv(tmp_path)
    assert (
        exc.value.one_line()
        == f"{tmp_path}: is a folder, not a regular file (expected a tensile CSV)"
    )


_num = st.floats(0.01, 50.0, allow_nan=False, allow_infinity=False)


@settings(derandomize=True, max_examples=50, deadline=None)
@given(
    st.lists(st.tuples(_num, st.floats(-1e3, 1e3, allow_nan=False)), min_size=1, max_size=15),
    st.booleans(),
)
def test_valid_curves_roundtrip(tmp_path_factory, rows, srmd):
    f = tmp_path_factory.mktemp("t") / "curve.csv"
    if srmd:
        body = "".join(f"0;0;0;{lam - 1.0!r};{p / 1e3!r}\n" for lam, p in rows)
        f.write_text(SRMD_HEAD + body)
        first = 5
    else:
        f.write_text(
            "stretch,nominal_stress_kpa\n" + "".join(f"{lam!r},{p!r}\n" for lam, p in rows)
        )
        first = 2
    c = read_tensile_csv(f)
    np.testing.assert_allclose(c.stretch, [r[0] for r in rows], rtol=1e-12, atol=1e-14)
    scale = 1e3
    np.testing.assert_allclose(
        c.nominal_stress_pa, [r[1] * scale for r in rows], rtol=1e-12, atol=1e-9
    )
    assert list(c.line) == list(range(first, first + len(rows)))


@settings(derandomize=True, max_examples=80, deadline=None)
@given(st.text(alphabet="0123456789.,;-e abc#\n", max_size=80), st.booleans())
def test_junk_gives_input_errors_only(tmp_path_factory, junk, srmd):
    f = tmp_path_factory.mktemp("j") / "curve.csv"
    f.write_text((SRMD_HEAD if srmd else "stretch,nominal_stress_kpa\n") + junk)
    try:
        c = read_tensile_csv(f)
    except InputError as exc:
        line = exc.one_line()
        assert line.startswith(str(f)) and "\n" not in line
    else:
        assert np.all(c.stretch > 0) and np.all(np.isfinite(c.nominal_stress_pa))
