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
