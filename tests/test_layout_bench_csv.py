"""``iabcli.layout.bench_csv``: the bench CSV parser (round trip, junk, exact messages)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.errors import InputError
from iabcli.layout.bench_csv import read_bench_csv

_num = st.floats(0.01, 500.0, allow_nan=False, allow_infinity=False)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(
    st.lists(
        st.one_of(st.tuples(st.just("h"), _num, _num), st.tuples(st.just("f"), _num, _num, _num)),
        min_size=1,
        max_size=12,
    )
)
def test_valid_bench_rows_roundtrip(tmp_path_factory, rows):
    lines = ["# generated", "pressure_kpa,apex_height_mm,standoff_mm,force_n"]
    for r in rows:
        lines.append(f"{r[1]!r},{r[2]!r},," if r[0] == "h" else f"{r[1]!r},,{r[2]!r},{r[3]!r}")
    f = tmp_path_factory.mktemp("b") / "bench.csv"
    f.write_text("\n".join(lines) + "\n")
    d = read_bench_csv(f)
    assert d.pressure_pa.size == len(rows)
    for i, r in enumerate(rows):
        assert d.pressure_pa[i] == pytest.approx(r[1] * 1e3)
        if r[0] == "h":
            assert d.apex_height_m[i] == pytest.approx(r[2] * 1e-3) and d.is_height[i]
        else:
            assert d.standoff_m[i] == pytest.approx(r[2] * 1e-3)
            assert d.force_n[i] == pytest.approx(r[3]) and d.is_force[i]
    assert list(d.line) == list(range(3, 3 + len(rows)))


@settings(derandomize=True, max_examples=80, deadline=None)
@given(st.text(alphabet="0123456789.,-e abc#\n", max_size=80))
def test_junk_bench_files_give_input_errors_only(tmp_path_factory, junk):
    f = tmp_path_factory.mktemp("j") / "bench.csv"
    f.write_text("pressure_kpa,apex_height_mm,standoff_mm,force_n\n" + junk)
    try:
        read_bench_csv(f)
    except InputError as exc:
        line = exc.one_line()
        assert line.startswith(str(f)) and "\n" not in line


@pytest.mark.parametrize(
    "text,line,key,message",
    [
        ("pressure_kpa,apex_height_mm\n10,abc\n", 2, "apex_height_mm", "not a number (got 'abc')"),
        ("pressure_psi,apex_height_m\n1.5,0.02\n", None, None, None),
        ("pressure_kpa,apex_height_mm\n10,5\n20\n", 3, "row", "expected 2 cells (got 1)"),
        (
            "pressure_kpa,pressure_pa,force_n\n",
            1,
            "pressure_pa",
            "a second pressure column (first: pressure_kpa)",
        ),
        (
            "pressure_kpa,apex_height_mm\n10,inf\n",
            2,
            "apex_height_mm",
            "must be finite (got 'inf')",
        ),
        (
            "pressure_kpa,standoff_mm,force_n\n10,5,-1\n",
            2,
            "force_n",
            "must not be negative (got -1)",
        ),
    ],
)
def test_parser_messages_and_units(tmp_path, text, line, key, message):
    f = tmp_path / "bench.csv"
    f.write_text(text)
    if message is None:
        d = read_bench_csv(f)
        assert d.pressure_pa[0] == pytest.approx(1.5 * 6894.757293168361)
        assert d.apex_height_m[0] == pytest.approx(0.02)
        return
    with pytest.raises(InputError) as e:
        read_bench_csv(f)
    assert (e.value.file, e.value.line, e.value.key, e.value.message) == (
        str(f),
        line,
        key,
        message,
    )
