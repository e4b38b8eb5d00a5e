"""Recognising what kind of input a file is, so a file of the wrong kind is named as such.

``iab synth layout.yaml`` should say "this is a layout, not a candidate set" rather than list the
candidate keys the layout lacks. The sniffers look only at top-level keys (YAML) or the first
line and header (CSV); a file they cannot place is left to the reader of the expected kind.
"""

from __future__ import annotations

import csv
from typing import Any

from ..errors import InputError
from .textfile import InputKind

__all__ = ["expect_kind", "sniff_csv", "sniff_yaml"]

_TRAJECTORY_AXES = {"t", "x", "y", "z", "rx", "ry", "rz"}
_BENCH_MARKERS = {"pressure_kpa", "pressure_pa", "pressure_psi"}
_TENSILE_MARKERS = {"stretch", "engineering_strain", "engineering_strain_percent"}


def sniff_yaml(data: dict[str, Any]) -> InputKind | None:
    """The kind of a YAML mapping from its top-level keys, or ``None`` if unclear."""
    if "iabs" in data and "sites" not in data:
        return InputKind.LAYOUT
    if "sites" in data or "count" in data:
        return InputKind.CANDIDATES
    return None


def _header(text: str) -> tuple[str | None, list[str]]:
    first = None
    for raw in text.splitlines():
        line = raw.strip()
        if not line:
            continue
        if first is None:
            first = line
        if line.startswith("#"):
            continue
        sep = ";" if line.count(";") > line.count(",") else ","
        try:  # the readers parse the header as CSV (quoted cells too), so the sniffer does
            cells = next(csv.reader([line], delimiter=sep), [])
        except csv.Error:
            cells = line.split(sep)
        return first, [c.strip().lower() for c in cells]
    return first, []


def sniff_csv(text: str) -> InputKind | None:
    """The kind of a CSV text from its first line and header, or ``None`` if unclear."""
    first, cols = _header(text)
    if first is not None and first.replace(" ", "").lower().startswith("#layout:"):
        return InputKind.SCHEDULE
    if not cols:
        return None
    if cols[0] in ("parameter", "time (s)"):
        return InputKind.TENSILE_CSV
    if any(c in _BENCH_MARKERS for c in cols):
        return InputKind.BENCH_CSV
    if cols[0] in _TENSILE_MARKERS or any(c.endswith(("_stress_kpa", "_stress_mpa")) for c in cols):
        return InputKind.TENSILE_CSV
    axes = {c.rpartition("_")[0] for c in cols[1:]}
    if cols[0] in ("t_s", "t_ms") and axes & (_TRAJECTORY_AXES - {"t"}):
        return InputKind.TRAJECTORY
    if cols[0] == "t_s":
        return InputKind.SCHEDULE  # IAB-id columns; its '# layout:' line is missing
    return None


_HINTS = {
    InputKind.LAYOUT: "a layout has head, iab_types, pressure and iabs",
    InputKind.CANDIDATES: "a candidate set has sites and count",
    InputKind.TRAJECTORY: "a trajectory has the header t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg",
    InputKind.SCHEDULE: "a schedule starts with '# layout: NAME sha256:HASH'",
    InputKind.BENCH_CSV: "a bench CSV has a pressure_kpa column",
    InputKind.TENSILE_CSV: "a tensile CSV has stretch and nominal_stress_<unit> columns",
}


def expect_kind(found: InputKind | None, expected: InputKind, file: str) -> None:
    """Refuse a file recognised as another kind than ``expected``, naming both.

    Raises
    ------
    InputError
        ``FILE:1: this is a layout, not a candidate set (... )``.
    """
    if found is None or found == expected:
        return
    hint = _HINTS.get(expected, "")
    raise InputError(
        f"this is {found.article}, not {expected.article}" + (f" ({hint})" if hint else ""),
        file=file,
        line=1,
    )
