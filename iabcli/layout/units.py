"""Quantities with units, parsed with pint and returned in SI.

YAML values and command-line options may carry units as strings (``"2.75 cm"``, ``"15 psi"``,
``"3 deg"``); bare numbers are SI. Pressures are gauge.
"""

from __future__ import annotations

import decimal
import math
import re
from functools import lru_cache
from typing import TYPE_CHECKING

from ..errors import InputError

if TYPE_CHECKING:
    import pint

# kind -> (SI unit string, human name of the dimension)
KINDS: dict[str, tuple[str, str]] = {
    "length": ("m", "a length"),
    "area": ("m**2", "an area"),
    "pressure": ("Pa", "a pressure"),
    "pressure_rate": ("Pa/s", "a pressure rate"),
    "angle": ("rad", "an angle"),
    "mass": ("kg", "a mass"),
    "time": ("s", "a time"),
    "frequency": ("Hz", "a frequency"),
    "force": ("N", "a force"),
    "moment": ("N*m", "a moment"),
    "stiffness": ("N/m", "a stiffness"),
    "density": ("kg/m**3", "a density"),
    "inertia": ("kg*m**2", "a moment of inertia"),
    "dimensionless": ("", "a number"),
}


# A number, then a product of unit names with small integer powers ("2.75 cm", "10 psi/s",
# "1070 kg/m**3", "3 deg"). Anything else is refused before pint sees it: pint evaluates
# arithmetic, and '9**9**9 m' would never finish.
_UNIT_NAME = r"[A-Za-z_\u00b0\u00b5\u03bc\u2126%][A-Za-z0-9_\u00b0\u00b5\u03bc\u2126%]{0,23}"
_UNIT_POWER = r"(?:\s*(?:\*\*|\^)\s*-?[1-4])?"
_QUANTITY_RE = re.compile(
    r"(?P<number>[+-]?(?:\d{1,30}(?:\.\d{0,30})?|\.\d{1,30})(?:[eE][+-]?\d{1,3})?)\s*"
    rf"(?P<unit>{_UNIT_NAME}{_UNIT_POWER}(?:\s*[*/ ]\s*{_UNIT_NAME}{_UNIT_POWER}){{0,4}})"
)


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry[float]:
    import pint

    return pint.UnitRegistry(autoconvert_offset_to_baseunit=True)


#: ``(unit, SI unit) -> factor`` of the units files and options spell most, exactly as pint
#: converts them (tests/test_layout_units.py checks every entry against pint): a file that uses
#: only these never imports pint nor builds its registry (about 0.3 s of every ``iab`` run).
KNOWN_FACTORS: dict[tuple[str, str], float] = {
    ("m", "m"): 1.0,
    ("cm", "m"): 0.01,
    ("mm", "m"): 0.001,
    ("um", "m"): 1e-06,
    ("µm", "m"): 1e-06,
    ("in", "m"): 0.0254,
    ("m^2", "m**2"): 1.0,
    ("m**2", "m**2"): 1.0,
    ("cm^2", "m**2"): 1e-04,
    ("cm**2", "m**2"): 1e-04,
    ("mm^2", "m**2"): 1e-06,
    ("mm**2", "m**2"): 1e-06,
    ("Pa", "Pa"): 1.0,
    ("kPa", "Pa"): 1000.0,
    ("MPa", "Pa"): 1000000.0,
    ("GPa", "Pa"): 1000000000.0,
    ("bar", "Pa"): 100000.0,
    ("mbar", "Pa"): 100.0,
    ("psi", "Pa"): 6894.7572931683635,
    ("Pa/s", "Pa/s"): 1.0,
    ("kPa/s", "Pa/s"): 1000.0,
    ("psi/s", "Pa/s"): 6894.7572931683635,
    ("rad", "rad"): 1.0,
    ("deg", "rad"): 0.017453292519943295,
    ("degree", "rad"): 0.017453292519943295,
    ("°", "rad"): 0.017453292519943295,
    ("mrad", "rad"): 0.001,
    ("kg", "kg"): 1.0,
    ("g", "kg"): 0.001,
    ("s", "s"): 1.0,
    ("ms", "s"): 0.001,
    ("us", "s"): 1e-06,
    ("µs", "s"): 1e-06,
    ("min", "s"): 60.0,
    ("Hz", "Hz"): 1.0,
    ("kHz", "Hz"): 1000.0,
    ("N", "N"): 1.0,
    ("kN", "N"): 1000.0,
    ("mN", "N"): 0.001,
    ("N*m", "N*m"): 1.0,
    ("N*mm", "N*m"): 0.001,
    ("N/m", "N/m"): 1.0,
    ("kN/m", "N/m"): 1000.0,
    ("N/mm", "N/m"): 1000.0,
    ("kg/m^3", "kg/m**3"): 1.0,
    ("kg/m**3", "kg/m**3"): 1.0,
    ("kg*m^2", "kg*m**2"): 1.0,
    ("kg*m**2", "kg*m**2"): 1.0,
    ("%", "dimensionless"): 0.01,
}


def parse_quantity(value: object, kind: str) -> float:
    """Return ``value`` in SI units of ``kind``.

    Parameters
    ----------
    value
        A number (taken as SI) or a string such as ``"2.75 cm"``.
    kind
        One of :data:`KINDS` (``"length"``, ``"pressure"``, ...).

    Returns
    -------
    float
        The value in SI (m, Pa, rad, kg, s, N, ...).

    Raises
    ------
    InputError
        If the string does not parse, has the wrong dimension, or is not finite. The error carries
        no location; callers add file, line and key.
    """
    si, human = KINDS[kind]
    if isinstance(value, bool):
        raise InputError(f"expected {human}, got {value!r}")
    if isinstance(value, (int, float)):
        try:
            out = float(value)
        except OverflowError:  # an integer beyond any float
            raise InputError(
                f"expected a finite value, got an integer of {len(str(value))} digits"
            ) from None
    elif isinstance(value, str):
        out = _parse_text(value, si, human)
    else:
        raise InputError(f"expected {human}, got {type(value).__name__} {value!r}")
    if not math.isfinite(out):
        raise InputError(f"expected a finite value, got {value!r}")
    return out


def check_range(
    out: float,
    value: object,
    kind: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    upper: float | None = None,
    magnitude: float | None = None,
) -> float:
    """``out`` (``value`` in SI) if it lies in the given range, else a ``ValueError`` saying how.

    The schema's physical ranges (``iabcli.layout.schema``), the requirements and the supports
    all refuse through this one function, so their messages read alike.
    """
    si, human = KINDS[kind]
    unit = f" {si}" if si else ""
    if positive and not out > 0:
        raise ValueError(f"must be positive (got {value!r}, expected {human} > 0)")
    if nonnegative and out < 0:
        raise ValueError(f"must not be negative (got {value!r}, expected {human} >= 0)")
    if upper is not None and out > upper:
        raise ValueError(f"out of range (got {value!r}, expected {human} <= {upper:g}{unit})")
    if magnitude is not None and abs(out) > magnitude:
        raise ValueError(
            f"out of range (got {value!r}, expected {human} within +-{magnitude:g}{unit})"
        )
    return out


def bounded_quantity(
    value: object,
    kind: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    upper: float | None = None,
    magnitude: float | None = None,
) -> float:
    """:func:`parse_quantity` then :func:`check_range`."""
    return check_range(
        parse_quantity(value, kind),
        value,
        kind,
        positive=positive,
        nonnegative=nonnegative,
        upper=upper,
        magnitude=magnitude,
    )


def _parse_text(value: str, si: str, human: str) -> float:
    text = value.strip()
    if not text:
        raise InputError(f"expected {human}, got an empty string")
    try:
        # YAML 1.1 reads '3e-2' as a string; a bare number is SI whatever its spelling.
        return float(text)
    except ValueError:
        pass
    m = _QUANTITY_RE.fullmatch(text)
    if m is None:
        raise InputError(
            f"cannot read {value!r} as {human} (expected a number in {si or 'SI'} "
            f"or a value with units)"
        )
    number = float(m["number"])
    try:
        factor = _unit_factor(m["unit"], si or "dimensionless")
    except _UnknownUnit:
        raise InputError(
            f"cannot read {value!r} as {human} (unknown unit {m['unit']!r}; expected units "
            f"convertible to {si or 'a plain number'})"
        ) from None
    except _WrongDimension:
        raise InputError(
            f"{value!r} is not {human} (expected units convertible to {si or 'a plain number'})"
        ) from None
    return number * factor


class _UnknownUnit(Exception):
    pass


class _WrongDimension(Exception):
    pass


@lru_cache(maxsize=512)
def _unit_factor(unit: str, si: str) -> float:
    """SI value of one ``unit`` (cached: pint is slow, and a file repeats a few units).

    Every unit of :data:`KINDS` converts by a factor (no offset units such as degC are kinds).
    The common units come from :data:`KNOWN_FACTORS`; the rest, and every error, from pint.
    """
    known = KNOWN_FACTORS.get((unit, si))
    if known is not None:
        return known
    import pint

    try:
        # pint evaluates unit expressions; only a plain unit product reaches it (see _QUANTITY_RE)
        q = registry().Quantity(1.0, unit)
    except Exception:  # noqa: BLE001 - pint raises many unrelated types for an unknown unit
        raise _UnknownUnit(unit) from None
    try:
        return float(q.to(si).magnitude)
    except pint.DimensionalityError:
        raise _WrongDimension(unit) from None
    except Exception:  # noqa: BLE001 - as above: pint's conversion errors share no base
        raise _UnknownUnit(unit) from None


#: Largest |time| a schedule or trajectory row may carry (about 11.5 days), in microseconds.
MAX_TIME_US = 10**12


def parse_time_us(text: str, unit_us: int = 1_000_000) -> int:
    """A time written in decimal (``"128.004"``) as integer microseconds, exactly.

    Parameters
    ----------
    text
        The decimal text of the time.
    unit_us
        Microseconds per unit of ``text`` (1,000,000 for seconds, 1000 for milliseconds).

    Returns
    -------
    int
        The time in microseconds, rounded half-even to 1 us.

    Raises
    ------
    InputError
        Not a number, not finite, or beyond +-:data:`MAX_TIME_US` (no location; callers add it).
    """
    try:
        d = decimal.Decimal(text.strip())
    except decimal.InvalidOperation:
        raise InputError(f"not a number (got {text!r}, expected a time)") from None
    if not d.is_finite():
        raise InputError(f"not finite (got {text!r})")
    limit_s = MAX_TIME_US // 10**6
    # look at the exponent first: 1e999999999 must not become a huge integer
    if d.adjusted() > 15:
        raise InputError(f"time out of range (got {text!r}, expected |t| <= {limit_s:,} s)")
    us = int((d * unit_us).to_integral_value(rounding=decimal.ROUND_HALF_EVEN))
    if abs(us) > MAX_TIME_US:
        raise InputError(f"time out of range (got {text!r}, expected |t| <= {limit_s:,} s)")
    return us
