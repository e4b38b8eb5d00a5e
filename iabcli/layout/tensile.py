"""Reading uniaxial tensile curves (stretch against nominal stress) for :func:`fit_uniaxial`.

Two formats (docs/model/mechanics.md, "Tensile fits"):

(a) The Soft Robotics Materials Database export (Marechal et al., Soft Robotics 2020): ``;``-
    separated; a block of ``PARAMETER;INFO`` rows, a blank row, then the column header
    ``Time (s);True Strain;True Stress (MPa);Engineering Strain;Engineering Stress (MPa)`` and one
    row per sample. The engineering columns are used (stretch = 1 + strain; nominal stress).
(b) A plain CSV: optional ``#`` comment lines, a header of two columns -- the strain
    ``stretch | engineering_strain | engineering_strain_percent`` and the stress
    ``nominal_stress_<unit> | engineering_stress_<unit>`` with ``<unit>`` one of ``pa, kpa, mpa,
    psi`` -- then one point per row::

        stretch,nominal_stress_kpa
        1.0,0.0
        1.5,12.3

Bad files raise :class:`~iabcli.errors.InputError` as ``FILE:LINE: column: what is wrong``.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..units import PSI_PA
from .kinds import expect_kind, sniff_csv
from .textfile import InputKind, csv_cells, decode_text, read_input_bytes

__all__ = [
    "SRMD_STRAIN_COLUMN",
    "SRMD_STRESS_COLUMN",
    "STRAIN_COLUMNS",
    "STRESS_COLUMNS",
    "TensileCurve",
    "read_tensile_csv",
]

#: Plain-CSV strain columns: name -> (scale, offset) with ``stretch = offset + scale * value``.
STRAIN_COLUMNS = {
    "stretch": (1.0, 0.0),
    "engineering_strain": (1.0, 1.0),
    "engineering_strain_percent": (0.01, 1.0),
}
_STRESS_UNITS = {"pa": 1.0, "kpa": 1e3, "mpa": 1e6, "psi": PSI_PA}
#: Plain-CSV stress columns: name -> factor to Pa (nominal = engineering stress).
STRESS_COLUMNS = {
    f"{kind}_stress_{u}": f for kind in ("nominal", "engineering") for u, f in _STRESS_UNITS.items()
}

SRMD_FIRST_COLUMN = "Time (s)"
SRMD_STRAIN_COLUMN = "Engineering Strain"
SRMD_STRESS_COLUMN = "Engineering Stress (MPa)"


@dataclass(frozen=True)
class TensileCurve:
    """A uniaxial tensile curve as read from a file.

    Attributes
    ----------
    stretch : ndarray, shape (n,)
        Axial stretch ``1 + engineering strain`` (> 0).
    nominal_stress_pa : ndarray, shape (n,)
        Nominal (engineering) stress (Pa).
    line : ndarray of int, shape (n,)
        Source line of each point.
    path
        The file read.
    format
        ``"srmd"`` (Soft Robotics Materials Database) or ``"csv"``.
    sha256
        Hex digest of the file's bytes.
    metadata
        The ``PARAMETER;INFO`` block of an SRMD file (name -> value), else empty.
    columns
        ``(strain column, stress column)`` as named in the file.
    """

    stretch: np.ndarray
    nominal_stress_pa: np.ndarray
    line: np.ndarray
    path: str
    format: str
    sha256: str
    metadata: dict[str, str] = field(default_factory=dict)
    columns: tuple[str, ...] = ()


#: Largest stretch and |nominal stress| [Pa] a tensile curve may carry: beyond any elastomer
#: (a 100x stretch, 10 GPa), and where a least-squares fit stops being finite arithmetic.
STRETCH_MAX = 100.0
STRESS_MAX_PA = 1e10


def _in_range(value: float, limit: float, what: str, cell: str, file: str, no: int, key: str):
    if abs(value) > limit:
        raise InputError(
            f"out of range (got {cell.strip()}, expected {what})", file=file, line=no, key=key
        )
    return value


def _number(cell: str, file: str, no: int, key: str) -> float:
    text = cell.strip()
    if text == "":
        raise InputError("missing (empty cell)", file=file, line=no, key=key)
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"not a number (got {text!r})", file=file, line=no, key=key) from None
    if not math.isfinite(v):
        raise InputError(f"must be finite (got {text!r})", file=file, line=no, key=key)
    return v


def read_tensile_csv(path: str | Path) -> TensileCurve:
    """Read a tensile curve in the SRMD or the plain CSV format (detected from the file).

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    TensileCurve

    Raises
    ------
    InputError
        ``FILE:LINE: column: what is wrong`` for the first problem (missing or unreadable file,
        unknown or missing column, a cell that is not a finite number, a stretch <= 0, no data).
    """
    file = str(path)
    raw = read_input_bytes(path, InputKind.TENSILE_CSV)
    text = decode_text(raw, file, InputKind.TENSILE_CSV.article)
    expect_kind(sniff_csv(text), InputKind.TENSILE_CSV, file)
    lines = text.splitlines()
    first = next(
        (
            (no, ln)
            for no, ln in enumerate(lines, start=1)
            if ln.strip() and not ln.lstrip().startswith("#")
        ),
        None,
    )
    if first is None:
        raise InputError(
            "no header line (expected e.g. stretch,nominal_stress_kpa or the Soft "
            "Robotics Materials Database format)",
            file=file,
            line=1,
            key="header",
        )
    digest = hashlib.sha256(raw).hexdigest()
    if ";" in first[1]:
        lam, stress, nos, meta, cols = _read_srmd(lines, file)
        fmt = "srmd"
    else:
        lam, stress, nos, cols = _read_plain(lines, file)
        meta, fmt = {}, "csv"  # a plain CSV carries no metadata block
    return TensileCurve(
        np.asarray(lam, float),
        np.asarray(stress, float),
        np.asarray(nos, dtype=int),
        file,
        fmt,
        digest,
        meta,
        cols,
    )


def _read_srmd(
    lines: list[str], file: str
) -> tuple[list[float], list[float], list[int], dict[str, str], tuple[str, str]]:
    meta: dict[str, str] = {}
    header_no = None
    idx: dict[str, int] = {}
    lam: list[float] = []
    stress: list[float] = []
    nos: list[int] = []
    for no, ln in enumerate(lines, start=1):
        cells = [c.strip() for c in ln.split(";")]
        if header_no is None:
            if cells[0] == SRMD_FIRST_COLUMN:
                header_no = no
                for name in (SRMD_STRAIN_COLUMN, SRMD_STRESS_COLUMN):
                    if name not in cells:
                        raise InputError(
                            f"missing column {name!r} (got {';'.join(cells)!r})",
                            file=file,
                            line=no,
                            key="header",
                        )
                    idx[name] = cells.index(name)
            elif cells[0] and cells[0] != "PARAMETER":
                meta[cells[0]] = cells[1] if len(cells) > 1 else ""
            continue
        if not any(cells):
            continue
        width = max(idx.values()) + 1
        if len(cells) < width:
            raise InputError(
                f"expected at least {width} ';'-separated cells (got {len(cells)})",
                file=file,
                line=no,
                key="row",
            )
        strain = _number(cells[idx[SRMD_STRAIN_COLUMN]], file, no, SRMD_STRAIN_COLUMN)
        if not strain > -1.0:
            raise InputError(
                f"must be > -1 (got {strain:g}; stretch = 1 + strain must be positive)",
                file=file,
                line=no,
                key=SRMD_STRAIN_COLUMN,
            )
        s = _number(cells[idx[SRMD_STRESS_COLUMN]], file, no, SRMD_STRESS_COLUMN)
        key = SRMD_STRAIN_COLUMN
        lam.append(
            _in_range(1.0 + strain, STRETCH_MAX, "a strain <= 99", cells[idx[key]], file, no, key)
        )
        key = SRMD_STRESS_COLUMN
        stress.append(
            _in_range(s * 1e6, STRESS_MAX_PA, "|stress| <= 1e4 MPa", cells[idx[key]], file, no, key)
        )
        nos.append(no)
    if header_no is None:
        raise InputError(
            f"no column header line (expected a row starting "
            f"'{SRMD_FIRST_COLUMN};True Strain;...' with {SRMD_STRAIN_COLUMN!r} and "
            f"{SRMD_STRESS_COLUMN!r})",
            file=file,
            line=len(lines) or 1,
            key="header",
        )
    if not lam:
        raise InputError(
            "no data rows after the column header", file=file, line=header_no, key="header"
        )
    return lam, stress, nos, meta, (SRMD_STRAIN_COLUMN, SRMD_STRESS_COLUMN)


def _read_plain(
    lines: list[str], file: str
) -> tuple[list[float], list[float], list[int], tuple[str, str]]:
    header: list[str] | None = None
    header_no = None
    lam: list[float] = []
    stress: list[float] = []
    nos: list[int] = []
    for no, ln in enumerate(lines, start=1):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in csv_cells(ln, file, no)]
        if header is None:
            header_no = no
            header = [c.lower() for c in cells]
            strain_cols = [c for c in header if c in STRAIN_COLUMNS]
            stress_cols = [c for c in header if c in STRESS_COLUMNS]
            for c in header:
                if c not in STRAIN_COLUMNS and c not in STRESS_COLUMNS:
                    raise InputError(
                        f"unknown column (expected one of "
                        f"{', '.join(STRAIN_COLUMNS)} and one of "
                        f"nominal_stress_pa|kpa|mpa|psi or "
                        f"engineering_stress_pa|kpa|mpa|psi)",
                        file=file,
                        line=no,
                        key=c or "(empty)",
                    )
            if len(strain_cols) != 1:
                what = (
                    "missing a strain column" if not strain_cols else "more than one strain column"
                )
                raise InputError(
                    f"{what} (expected one of {', '.join(STRAIN_COLUMNS)})",
                    file=file,
                    line=no,
                    key="header",
                )
            if len(stress_cols) != 1:
                what = (
                    "missing a stress column" if not stress_cols else "more than one stress column"
                )
                raise InputError(
                    f"{what} (expected e.g. nominal_stress_kpa)", file=file, line=no, key="header"
                )
            i_strain, i_stress = header.index(strain_cols[0]), header.index(stress_cols[0])
            continue
        if len(cells) != len(header):
            raise InputError(
                f"expected {len(header)} cells (got {len(cells)})", file=file, line=no, key="row"
            )
        sname, pname = header[i_strain], header[i_stress]
        v = _number(cells[i_strain], file, no, sname)
        scale, offset = STRAIN_COLUMNS[sname]
        stretch = offset + scale * v
        if not stretch > 0:
            expect = (
                "positive"
                if sname == "stretch"
                else "> -1"
                if offset == 1 and scale == 1
                else "> -100"
            )
            raise InputError(
                f"must be {expect} (got {cells[i_strain]}; the stretch must be positive)",
                file=file,
                line=no,
                key=sname,
            )
        p = _number(cells[i_stress], file, no, pname)
        lam.append(
            _in_range(stretch, STRETCH_MAX, "a stretch <= 100", cells[i_strain], file, no, sname)
        )
        pa = p * STRESS_COLUMNS[pname]
        stress.append(
            _in_range(pa, STRESS_MAX_PA, "|stress| <= 10 GPa", cells[i_stress], file, no, pname)
        )
        nos.append(no)
    if not lam:
        raise InputError("no data rows after the header", file=file, line=header_no, key="header")
    assert header is not None  # rows were read, so the header was
    return lam, stress, nos, (header[i_strain], header[i_stress])
