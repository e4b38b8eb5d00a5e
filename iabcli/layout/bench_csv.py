"""The bench CSV of ``iab calibrate``: free-inflation heights and contact forces of one IAB.

Format (docs/model/mechanics.md, "Bench CSV"): ``#`` comment lines, then a header naming the
columns with their units, then one measurement per row::

    pressure_kpa,apex_height_mm,standoff_mm,force_n
    20.684,32.93,,          <- free inflation: pressure and apex height
    41.369,,10.0,55.87      <- contact: pressure, plate standoff and normal force

Accepted columns: ``pressure_kpa | pressure_pa | pressure_psi`` (required), ``apex_height_mm |
apex_height_m``, ``standoff_mm | standoff_m``, ``force_n``. Empty cell = not measured.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..mechanics.calibration import BenchData
from ..units import KPA_PA, MM_M, PSI_PA
from .textfile import csv_cells, read_text_file

__all__ = ["BENCH_COLUMNS", "read_bench_csv"]

#: Accepted columns: name -> (quantity, factor to SI).
BENCH_COLUMNS: dict[str, tuple[str, float]] = {
    "pressure_kpa": ("pressure", KPA_PA),
    "pressure_pa": ("pressure", 1.0),
    "pressure_psi": ("pressure", PSI_PA),
    "apex_height_mm": ("height", MM_M),
    "apex_height_m": ("height", 1.0),
    "standoff_mm": ("standoff", MM_M),
    "standoff_m": ("standoff", 1.0),
    "force_n": ("force", 1.0),
}
_COLUMNS = BENCH_COLUMNS
#: Largest value of each quantity (SI, and in words): a bench test of one IAB, not a value no
#: fit can use (1e300 kPa). Pressures stop where the valve protocol does.
_BENCH_MAX = {
    "pressure": (999_999.0, "999.999 kPa"),
    "height": (1.0, "1 m"),
    "standoff": (1.0, "1 m"),
    "force": (1e4, "10 kN"),
}


def read_bench_csv(path: str | os.PathLike[str]) -> BenchData:
    """Parse and validate a bench CSV into :class:`~iabcli.mechanics.calibration.BenchData`.

    Raises
    ------
    InputError
        ``FILE:LINE: column: what is wrong`` for the first problem found.
    """
    file = str(path)
    text = read_text_file(Path(path), "a bench CSV")
    lines = text.splitlines()
    header_line = None
    header: list[str] = []
    rows = []
    for no, raw in enumerate(lines, start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = csv_cells(raw, file, no)
        if header_line is None:
            header_line = no
            header = [c.strip().lower() for c in cells]
            seen: dict[str, str] = {}
            for c in header:
                if c not in _COLUMNS:
                    raise InputError(
                        f"unknown column (expected some of: {', '.join(_COLUMNS)})",
                        file=file,
                        line=no,
                        key=c or "(empty)",
                    )
                kind = _COLUMNS[c][0]
                if kind in seen:
                    raise InputError(
                        f"a second {kind} column (first: {seen[kind]})", file=file, line=no, key=c
                    )
                seen[kind] = c
            if "pressure" not in seen:
                raise InputError(
                    "missing a pressure column (expected pressure_kpa, pressure_pa "
                    "or pressure_psi)",
                    file=file,
                    line=no,
                    key="header",
                )
            if ("standoff" in seen) != ("force" in seen):
                missing = "force_n" if "standoff" in seen else "standoff_mm"
                raise InputError(
                    f"missing column {missing} (standoff and force come together)",
                    file=file,
                    line=no,
                    key="header",
                )
            if "height" not in seen and "force" not in seen:
                raise InputError(
                    "no measurement column (expected apex_height_mm and/or "
                    "standoff_mm with force_n)",
                    file=file,
                    line=no,
                    key="header",
                )
            continue
        if len(cells) != len(header):
            raise InputError(
                f"expected {len(header)} cells (got {len(cells)})", file=file, line=no, key="row"
            )
        vals = {}
        for name, cell in zip(header, cells, strict=False):
            cell = cell.strip()
            kind, scale = _COLUMNS[name]
            if cell == "":
                vals[kind] = math.nan
                continue
            try:
                v = float(cell)
            except ValueError:
                raise InputError(
                    f"not a number (got {cell!r})", file=file, line=no, key=name
                ) from None
            if not math.isfinite(v):
                raise InputError(f"must be finite (got {cell!r})", file=file, line=no, key=name)
            if kind == "pressure" and not v > 0:
                raise InputError(
                    f"must be positive (got {cell}; gauge pressure of the test)",
                    file=file,
                    line=no,
                    key=name,
                )
            if kind in ("height", "standoff") and not v > 0:
                raise InputError(f"must be positive (got {cell})", file=file, line=no, key=name)
            if kind == "force" and v < 0:
                raise InputError(f"must not be negative (got {cell})", file=file, line=no, key=name)
            if abs(v * scale) > _BENCH_MAX[kind][0]:
                raise InputError(
                    f"out of range (got {cell}, expected at most {_BENCH_MAX[kind][1]})",
                    file=file,
                    line=no,
                    key=name,
                )
            vals[kind] = v * scale
        pcol = next(c for c in header if _COLUMNS[c][0] == "pressure")
        if math.isnan(vals["pressure"]):
            raise InputError("missing (every row needs a pressure)", file=file, line=no, key=pcol)
        h = vals.get("height", math.nan)
        s = vals.get("standoff", math.nan)
        f = vals.get("force", math.nan)
        hcol = next((c for c in header if _COLUMNS[c][0] == "height"), "apex_height_mm")
        scol = next((c for c in header if _COLUMNS[c][0] == "standoff"), "standoff_mm")
        fcol = next((c for c in header if _COLUMNS[c][0] == "force"), "force_n")
        has_h, has_s, has_f = (not math.isnan(v) for v in (h, s, f))
        if has_h and (has_s or has_f):
            raise InputError(
                "a row holds either an apex height or a standoff and force, not both",
                file=file,
                line=no,
                key=hcol,
            )
        if has_s != has_f:
            raise InputError(
                "missing (a contact row needs both a standoff and a force)",
                file=file,
                line=no,
                key=fcol if has_s else scol,
            )
        if not (has_h or has_s):
            raise InputError(
                f"no measurement in this row (expected {hcol} or {scol} with {fcol})",
                file=file,
                line=no,
                key="row",
            )
        rows.append((vals["pressure"], h, s, f, no))
    if header_line is None:
        raise InputError(
            "no header line (expected e.g. pressure_kpa,apex_height_mm,standoff_mm,force_n)",
            file=file,
            line=1,
            key="header",
        )
    if not rows:
        raise InputError(
            "no measurement rows after the header", file=file, line=header_line, key="header"
        )
    a = np.array([r[:4] for r in rows], dtype=float)
    return BenchData(a[:, 0], a[:, 1], a[:, 2], a[:, 3], np.array([r[4] for r in rows]))
