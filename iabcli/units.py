"""Unit constants, defined once (SI factors: multiply a value in the named unit to get SI).

The numeric core works in SI (m, Pa, N, rad); these are the factors the boundary and the
reports use to read and print other units. ``PSI_PA`` is the exact international pound-force
per square inch (0.45359237 kg x 9.80665 m/s^2 / 0.0254^2 m^2).
"""

from __future__ import annotations

__all__ = ["KPA_PA", "MM_M", "PSI_PA"]

#: One pound-force per square inch in pascal (exact by definition).
PSI_PA = 0.45359237 * 9.80665 / 0.0254**2

#: One kilopascal in pascal.
KPA_PA = 1.0e3

#: One millimetre in metres.
MM_M = 1.0e-3
