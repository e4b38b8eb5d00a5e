"""``iab check`` agrees with the commands: what check accepts, the commands accept; what check
refuses, they refuse with the same lines.

Layouts: check against the loader/build path of ``iab analyze`` (load, then build the mechanism).
Schedules: check --layout against ``iab run-schedule --dry-run``. Inputs are mutations of the
bundled files drawn by hypothesis (seeded, derandomised).
"""

from __future__ import annotations

import re

from conftest import MECHANISMS
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.errors import InputError
from iabcli.layout import load_layout
from iabcli.layout.model import build_mechanism

runner = CliRunner()
BASE = (MECHANISMS / "paper-8iab.yaml").read_text()
LINES = BASE.splitlines(keepends=True)
# lines whose value hypothesis may replace; keys that shape the actuator tables (radius,
# thickness, ring, pressure.max) get only values no build would reach, so valid mutations reuse
# the cached tables and the test stays fast
FREE = re.compile(
    r"^(\s*-?\s*)(mass|semi_axes|friction|min|max_rate|time_constant|translation|rotation|id|"
    r"mount|axis|valve|model|type|name|material): (.*)$"
)
TABLE = re.compile(r"^(\s*)(radius|thickness|ring_c4|max): (.*)$")
EDITABLE = [i for i, ln in enumerate(LINES) if FREE.match(ln) or TABLE.match(ln)]

SCALARS = st.sampled_from(
    [
        "0",
        "-1",
        "1",
        "2",
        "31",
        "32",
        "true",
        "false",
        "null",
        ".nan",
        ".inf",
        "-.inf",
        "1e308",
        "1e-308",
        "5 kg",
        "0 kg",
        "1e308 kg",
        "-5 kg",
        "5 m",
        "3 psi",
        "15 psi",
        "1e12 psi",
        "16 psi",
        "-3 psi",
        "10 psi/s",
        "0 psi/s",
        "50 ms",
        "0 s",
        "11 s",
        "5 mm",
        "-5 mm",
        "2 m",
        "3 deg",
        "200 deg",
        "0.5",
        "11",
        "soft-finger",
        "frictionless",
        "banana",
        "dome-275",
        "dome-300",
        "dome-999",
        "neck-L",
        "chin-R",
        "x",
        "''",
        "[]",
        "{}",
        "dragon-skin-10",
        "ecoflex-00-30",
        "9**9 kg",
        "1.5",
    ]
)
VECTORS = st.sampled_from(
    [
        "[47.27 mm, -83.92 mm, -34.86 mm]",
        "[0, 0, 0]",
        "[1, 0, 0]",
        "[0, 0, 1]",
        "[1, 2]",
        "[1, 2, 3, 4]",
        "[x, 0, 0]",
        "[.nan, 0, 0]",
        "[2 km, 0, 0]",
        "[0 mm, 0 mm, -80 mm]",
        "[-0.65041, 0.69106, 0.31529]",
        "[0.65041, -0.69106, -0.31529]",
        "[7.5 cm, 10 cm, 9.5 cm]",
        "[-1 cm, 10 cm, 9.5 cm]",
        "[1e308, 0, 0]",
    ]
)
PLAUSIBLE = {
    "mass": ["4 kg", "6.5 kg", "5"],
    "friction": ["0.3", "0.8", "0"],
    "min": ["0 psi", "2 psi", "1 kPa"],
    "max_rate": ["5 psi/s", "20 psi/s", "50 kPa/s"],
    "time_constant": ["20 ms", "0.1 s"],
    "translation": ["3 mm", "0", "1 cm"],
    "rotation": ["2 deg", "0", "0.05"],
    "valve": [str(v) for v in range(8, 32)],
    "id": ["new-id", "x1"],
    "model": ["point-with-friction", "frictionless", "soft-finger"],
    "type": ["dome-275", "dome-300"],
    "name": ["other-name"],
}
INVALID_FOR_TABLES = st.sampled_from(
    ["-1", "0", "x", "true", ".nan", "1e12 psi", "5 kg", "2 m", "[1, 2]", "-2.5 mm", "null"]
)


@st.composite
def mutated_layouts(draw):
    lines = list(LINES)
    for _ in range(draw(st.integers(1, 2))):
        i = draw(st.sampled_from(EDITABLE))
        m = FREE.match(lines[i]) or TABLE.match(lines[i])
        assert m is not None
        key = m.group(2)
        if TABLE.match(lines[i]) and not FREE.match(lines[i]):
            value = draw(INVALID_FOR_TABLES)
        elif key in PLAUSIBLE and draw(st.booleans()):
            value = draw(st.sampled_from(PLAUSIBLE[key]))
        elif m.group(3).startswith("["):
            value = draw(VECTORS)
        else:
            value = draw(SCALARS)
        lines[i] = f"{m.group(1)}{m.group(2)}: {value}\n"
    return "".join(lines)


def _seeded(examples: int):
    """Derandomised hypothesis settings of these tests (``examples`` drawn inputs)."""
    return settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


def _build_lines(path) -> list[str] | None:
    """What the analyze path says: None if it loads and builds, else its error lines."""
    try:
        build_mechanism(load_layout(path))
    except InputError as exc:
        return exc.lines()
    return None


@_seeded(60)
@given(text=mutated_layouts())
def test_check_agrees_with_the_analyze_path(tmp_path, text):
    path = tmp_path / "layout.yaml"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code in (0, 2), (result.exit_code, result.output, result.exception)
    built = _build_lines(path)
    event(f"check exit {result.exit_code}")
    if result.exit_code == 0:
        assert built is None, built
    else:
        assert built is not None, result.stderr
        assert result.stderr.splitlines() == built


# the sections with their own ranges (supports, requirements, pneumatics), each value drawn from
# plausible, out-of-range, wrong-unit and wrong-type spellings
SECTION_VALUES = {
    "area": ["80 cm^2", "1 m^2", "2 m^2", "80 cm", "9**9 m^2", "-1 cm^2", "true", "0.008"],
    "stiffness": ["10 kN/m", "1e300 N/m", "10 kN", "0", "x"],
    "indentation": ["4.5 mm", "2 m", "-1 mm", ".nan", "4.5 kPa"],
    "skin": ["10 kPa", "1e300 kPa", "10 kPa/s", "0", "true"],
    "squeeze": ["3", "1e308", ".inf", "-1", "3 m"],
    "force": ["0.1 N", "10 kN", "1e300 N", "0 N", "5 N*m"],
    "length": ["5 m", "0 m", "2 m", "1e300 m", "5"],
    "segments": ["4", "true", "2.0", "'3'", "13", "0"],
    "gas": ["true", "false", "1", "'yes'"],
}
SECTIONS = {
    "supports": "supports:\n  - id: headrest\n    mount: [0 mm, 0 mm, -110 mm]\n"
    "    axis: [0, 0, 1]\n    area: {area}\n    stiffness: {stiffness}\n"
    "    indentation: {indentation}\n",
    "requirements": "requirements:\n  skin_pressure_max: {skin}\n  squeeze_max: {squeeze}\n"
    "  holding: {{min_normal_force: {force}}}\n",
    "pneumatics": "pneumatics:\n  line_length: {length}\n  line_segments: {segments}\n"
    "  gas_stiffness: {gas}\n",
}


@st.composite
def layouts_with_sections(draw):
    name = draw(st.sampled_from(sorted(SECTIONS)))
    # the first spelling is valid: drawn half the time, so a section is often valid as a whole
    values = {
        k: draw(st.one_of(st.just(v[0]), st.sampled_from(v))) for k, v in SECTION_VALUES.items()
    }
    return BASE.replace("iabs:\n", SECTIONS[name].format(**values) + "iabs:\n", 1)


@_seeded(30)
@given(text=layouts_with_sections())
def test_check_agrees_with_the_analyze_path_on_sections(tmp_path, text):
    test_check_agrees_with_the_analyze_path.hypothesis.inner_test(tmp_path, text)


def _analyze_refusal(path) -> tuple[int, str]:
    result = runner.invoke(app, ["analyze", "--json", str(path)])
    return result.exit_code, result.stderr


def test_analyze_command_refuses_with_the_check_line(tmp_path):
    """The full command, not only its loader, prints check's lines (one bad file suffices:
    every command goes through the same loader)."""
    path = tmp_path / "layout.yaml"
    path.write_text(
        BASE.replace("mass: 5 kg", "mass: 1e308 kg").replace("valve: 1\n", "valve: true\n")
    )
    check = runner.invoke(app, ["check", str(path)])
    code, stderr = _analyze_refusal(path)
    assert check.exit_code == code == 2
    assert check.stderr == stderr
    assert len(stderr.splitlines()) == 3  # two errors and the count line


# --- schedules ---------------------------------------------------------------------------

LAYOUT = MECHANISMS / "paper-8iab.yaml"
IDS = ["neck-L", "neck-R", "occiput-L", "occiput-R", "forehead-L", "forehead-R", "chin-L", "chin-R"]
STEPS_MS = st.sampled_from(
    [20, 20, 10, 10, 50, 2, 2, 0.5, 0, -10]
)  # 1 ms exactly: see the xfail below
PRESSURES = st.sampled_from(
    ["30", "21", "20.684", "103", "104", "0", "-1", "nan", "inf", "x", "", "1e12", "40", "60"]
)


@st.composite
def schedules(draw):
    from iabcli.layout.loader import file_sha256

    header = f"# layout: paper-8iab sha256:{file_sha256(LAYOUT)}"
    if draw(st.integers(0, 5)) == 5:
        header = draw(
            st.sampled_from(
                [header.replace("f", "0", 1), "# layout: other sha256:" + "0" * 64, "t_s,x"]
            )
        )
    cols = list(IDS)
    if draw(st.integers(0, 5)) == 5:
        cols = draw(st.permutations(IDS))[: draw(st.integers(6, 8))]
    t = 0.0
    rows = []
    for _ in range(draw(st.integers(1, 5))):
        values = [draw(st.sampled_from(["30", "30", "30", "30.1"])) for _ in cols]
        if draw(st.integers(0, 7)) == 7:
            values[draw(st.integers(0, len(cols) - 1))] = draw(PRESSURES)
        rows.append(",".join([f"{t:.4f}", *values]))
        t += draw(STEPS_MS) / 1000
    bom = "\ufeff" if draw(st.booleans()) else ""
    return bom + "\n".join([header, "t_s," + ",".join(cols), *rows]) + "\n"


@_seeded(60)
@given(text=schedules())
def test_check_agrees_with_run_schedule(tmp_path, text):
    path = tmp_path / "s.csv"
    path.write_bytes(text.encode())
    check = runner.invoke(app, ["check", "--layout", str(LAYOUT), str(path)])
    run = runner.invoke(
        app, ["run-schedule", str(path), "--layout", str(LAYOUT), "--dry-run", "--json"]
    )
    assert check.exit_code in (0, 2), (check.output, check.exception)
    event(f"check exit {check.exit_code}")
    assert run.exit_code == check.exit_code, (check.stderr, run.stderr)
    if check.exit_code == 2:
        assert run.stderr == check.stderr


def test_rows_exactly_1ms_apart_are_accepted(tmp_path):
    from iabcli.layout.loader import file_sha256

    rows = [f"{128 + k / 1000:.3f}," + ",".join(["30"] * 8) for k in range(11)]
    text = "\n".join(
        [f"# layout: paper-8iab sha256:{file_sha256(LAYOUT)}", "t_s," + ",".join(IDS), *rows]
    )
    path = tmp_path / "s.csv"
    path.write_text(text + "\n")
    check = runner.invoke(app, ["check", "--layout", str(LAYOUT), str(path)])
    assert check.exit_code == 0, check.stderr
    run = runner.invoke(
        app, ["run-schedule", str(path), "--layout", str(LAYOUT), "--dry-run", "--json"]
    )
    assert run.exit_code == 0, run.stderr
