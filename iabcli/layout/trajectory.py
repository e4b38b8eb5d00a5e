"""Trajectory CSV files: the desired head-pose correction over time (DESIGN.md, "Files").

``t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg`` — a translation and a rotation vector of the head from
its nominal pose. Each header names its unit: time in ``s`` or ``ms``, translations in ``m``,
``cm`` or ``mm``, rotations in ``rad`` or ``deg``. Lines starting with ``#`` are comments.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..fileio import atomic_write_text
from .textfile import read_text_file

AXES = ("t", "x", "y", "z", "rx", "ry", "rz")
_UNITS = {
    "t": {"s": 1.0, "ms": 1e-3},
    "x": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "rx": {"rad": 1.0, "deg": math.pi / 180.0},
}
_UNITS["y"] = _UNITS["z"] = _UNITS["x"]
_UNITS["ry"] = _UNITS["rz"] = _UNITS["rx"]
CANONICAL_HEADER = "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg"


@dataclass(frozen=True)
class Trajectory:
    """A head-pose correction trajectory in SI.

    Attributes
    ----------
    t_s : (N,) strictly increasing times, s
    pose : (N, 6) translation (m) and rotation vector (rad) of the head from its nominal pose
    path : the file it came from, if any
    """

    t_s: np.ndarray
    pose: np.ndarray
    path: Path | None = None


def _parse_header(fields: list[str], file: str, line: int) -> list[float]:
    names = [f.strip() for f in fields]
    scale = {}
    for col, name in enumerate(names):
        axis, _, unit = name.rpartition("_")
        if axis not in _UNITS:
            raise InputError(
                f"unknown column {name!r} (expected {CANONICAL_HEADER}, with units "
                f"s|ms, m|cm|mm, rad|deg)",
                file=file,
                line=line,
                key=name or f"column {col + 1}",
            )
        if unit not in _UNITS[axis]:
            raise InputError(
                f"unknown unit {unit!r} for {axis} (expected one of: {', '.join(_UNITS[axis])})",
                file=file,
                line=line,
                key=name,
            )
        if axis in scale:
            raise InputError(f"duplicate column for {axis}", file=file, line=line, key=name)
        scale[axis] = (col, _UNITS[axis][unit])
    missing = [a for a in AXES if a not in scale]
    if missing:
        raise InputError(
            f"missing column(s) {', '.join(missing)} (expected {CANONICAL_HEADER})",
            file=file,
            line=line,
            key="header",
        )
    return [scale[a] for a in AXES]


def load_trajectory(path: str | Path) -> Trajectory:
    """Read and validate a trajectory CSV.

    Raises
    ------
    InputError
        ``FILE:LINE: column: message`` for a bad header, a non-number, a non-finite value, a short
        row, time not strictly increasing, or an empty file.
    """
    path = Path(path)
    file = str(path)
    text = read_text_file(path, "a trajectory CSV")
    header = None
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, fields in _rows(text):
        if header is None:
            header = _parse_header(fields, file, lineno)
            names = [f.strip() for f in fields]
            continue
        if len(fields) != len(names):
            raise InputError(
                f"expected {len(names)} values, got {len(fields)}",
                file=file,
                line=lineno,
                key="row",
            )
        values = []
        for (col, factor), axis in zip(header, AXES, strict=False):
            raw = fields[col].strip()
            try:
                v = float(raw)
            except ValueError:
                raise InputError(
                    f"not a number (got {raw!r})", file=file, line=lineno, key=names[col]
                ) from None
            if not math.isfinite(v):
                raise InputError(
                    f"not finite (got {raw!r})", file=file, line=lineno, key=names[col]
                )
            values.append(v * factor)
        if rows and values[0] <= rows[-1][0]:
            raise InputError(
                f"time not increasing (got {fields[header[0][0]].strip()} after "
                f"{rows[-1][0] / header[0][1]:g})",
                file=file,
                line=lineno,
                key=names[header[0][0]],
            )
        rows.append(values)
        lines.append(lineno)
    if header is None:
        raise InputError(f"empty file (expected a header {CANONICAL_HEADER})", file=file, line=1)
    if not rows:
        raise InputError("no poses after the header (expected at least one row)", file=file)
    arr = np.array(rows, dtype=float)
    return Trajectory(t_s=arr[:, 0], pose=arr[:, 1:], path=path)


def _rows(text: str):
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        yield lineno, next(csv.reader([line]))


def write_trajectory(
    path: str | Path, t_s: np.ndarray, pose: np.ndarray, comment: str | None = None
) -> Path:
    """Write a trajectory CSV in the canonical units (s, mm, deg), atomically."""
    t_s = np.asarray(t_s, float)
    pose = np.asarray(pose, float)
    lines = []
    if comment:
        lines += [f"# {c}" for c in comment.splitlines()]
    lines.append(CANONICAL_HEADER)
    for t, p in zip(t_s, pose, strict=False):
        mm = 1e3 * p[:3]
        deg = np.degrees(p[3:])
        lines.append(",".join([f"{t:.6f}"] + [f"{v:.6f}" for v in mm] + [f"{v:.6f}" for v in deg]))
    return atomic_write_text(path, "\n".join(lines) + "\n")
