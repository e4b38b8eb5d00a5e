"""Quantities with units (pint, behind a strict grammar) and exact microsecond times."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.errors import InputError
from iabcli.layout.units import MAX_TIME_US, parse_quantity, parse_time_us

PSI = 6894.757293168361


@pytest.mark.parametrize(
    ("text", "kind", "si"),
    [
        ("2.75 cm", "length", 0.0275),
        ("15 psi", "pressure", 15 * PSI),
        ("10 psi/s", "pressure_rate", 10 * PSI),
        ("1070 kg/m**3", "density", 1070.0),
        ("1 kg m^2", "inertia", 1.0),
        ("3 deg", "angle", math.radians(3)),
        ("50 ms", "time", 0.05),
        (".5 mm", "length", 0.0005),
        ("3e-2", "length", 0.03),
        (0.1, "length", 0.1),
    ],
)
def test_quantities(text, kind, si):
    assert parse_quantity(text, kind) == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("9**9**9 m", "cannot read '9**9**9 m' as a length"),
        ("(1) m", "cannot read '(1) m' as a length"),
        ("2 m + 3 m", "cannot read"),
        ("5 kg", "'5 kg' is not a length"),
        ("2 furlongz", "unknown unit 'furlongz'"),
        ("1e400 m", "expected a finite value"),
        (float("nan"), "expected a finite value"),
        (True, "expected a length, got True"),
        ("", "expected a length, got an empty string"),
        ("m" * 200, "cannot read"),
    ],
)
def test_refused(value, message):
    with pytest.raises(InputError) as exc:
        parse_quantity(value, "length")
    assert message in exc.value.message


@settings(max_examples=200, derandomize=True)
@given(ms=st.integers(0, 10**9), digits=st.integers(3, 6))
def test_times_are_exact_microseconds(ms, digits):
    text = f"{ms / 1000:.{digits}f}"
    assert parse_time_us(text) == ms * 1000
    assert parse_time_us(f"{ms}", unit_us=1000) == ms * 1000


def test_time_bounds():
    assert parse_time_us("1e-7") == 0
    assert parse_time_us("-3") == -3_000_000
    for text in ("1e999999999", "nan", "inf", "x", f"{MAX_TIME_US + 1}e-6"):
        with pytest.raises(InputError):
            parse_time_us(text)


def test_known_factors_are_pints_own_conversions():
    # the fast path is exact: every tabulated factor is what pint computes for that unit
    from iabcli.layout.units import KNOWN_FACTORS, registry

    for (unit, si), factor in KNOWN_FACTORS.items():
        want = float(registry().Quantity(1.0, unit).to(si).magnitude)
        assert factor == want, (unit, si, factor, want)
    assert len(KNOWN_FACTORS) >= 30


def test_a_file_of_common_units_never_imports_pint():
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from iabcli.layout.units import parse_quantity\n"
        "v = [parse_quantity(t, k) for t, k in [('2.75 cm', 'length'), ('15 psi', 'pressure'),"
        " ('3 deg', 'angle'), ('50 ms', 'time'), ('1070 kg/m^3', 'density')]]\n"
        "print('pint' in sys.modules, v)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("False ")
