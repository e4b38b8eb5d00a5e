"""Quantities with units, parsed with pint and returned in SI.

YAML values and command-line options may carry units as strings (``"2.75 cm"``, ``"15 psi"``,
``"3 deg"``); bare numbers are SI. Pressures are gauge.
"""

from __future__ import annotations

import math
from functools import lru_cache

import pint

from ..errors import InputError

# kind -> (SI unit string, human name of the dimension)
KINDS: dict[str, tuple[str, str]] = {
    "length": ("m", "a length"),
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


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    return ureg


def parse_quantity(value, kind: str) -> float:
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
        out = float(value)
    elif isinstance(value, str):
        out = _parse_text(value, si, human)
    else:
        raise InputError(f"expected {human}, got {type(value).__name__} {value!r}")
    if not math.isfinite(out):
        raise InputError(f"expected a finite value, got {value!r}")
    return out


def _parse_text(value: str, si: str, human: str) -> float:
    text = value.strip()
    if not text:
        raise InputError(f"expected {human}, got an empty string")
    try:
        # YAML 1.1 reads '3e-2' as a string; a bare number is SI whatever its spelling.
        return float(text)
    except ValueError:
        pass
    try:
        q = registry().Quantity(text)
    except Exception:
        raise InputError(
            f"cannot read {value!r} as {human} (expected a number in {si or 'SI'} "
            f"or a value with units)"
        ) from None
    if not isinstance(q, pint.Quantity):
        return float(q)
    try:
        return float(q.to(si or "dimensionless").magnitude)
    except pint.DimensionalityError:
        raise InputError(
            f"{value!r} is not {human} (expected units convertible to {si or 'a plain number'})"
        ) from None
    except Exception:
        raise InputError(f"cannot read {value!r} as {human}") from None
