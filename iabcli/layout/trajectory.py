"""Trajectory CSV files: the desired head-pose correction over time.

``t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg`` — a translation and a rotation vector of the head from
its nominal pose. Each header names its unit: time in ``s`` or ``ms``, translations in ``m``,
``cm`` or ``mm``, rotations in ``rad`` or ``deg``. Lines starting with ``#`` are comments.

Times are compared in integer microseconds (as schedules are). A correction is small: a
translation beyond :data:`MAX_TRANSLATION_M` or a rotation beyond :data:`MAX_ROTATION_RAD` is bad
input (most often millimetres written under an ``_m`` header), refused with the row's line rather
than handed to the schedule solver.
"""

from __future__ import annotations

import array
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..fileio import atomic_write_text
from .kinds import expect_kind, sniff_csv
from .textfile import InputKind, csv_cells, read_input_text
from .units import parse_time_us

AXES = ("t", "x", "y", "z", "rx", "ry", "rz")
_UNITS = {
    "t": {"s": 1.0, "ms": 1e-3},
    "x": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "rx": {"rad": 1.0, "deg": math.pi / 180.0},
}
_UNITS["y"] = _UNITS["z"] = _UNITS["x"]
_UNITS["ry"] = _UNITS["rz"] = _UNITS["rx"]
CANONICAL_HEADER = "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg"
#: Largest head translation a trajectory may ask for on any axis (a head correction is mm-sized).
MAX_TRANSLATION_M = 0.1
#: Largest rotation-vector component a trajectory may ask for.
MAX_ROTATION_RAD = math.radians(90.0)
_UNIT_US = {"s": 1_000_000, "ms": 1000}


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


def _parse_header(fields: list[str], file: str, line: int) -> list[tuple[int, float]]:
    """(column index, factor to SI) of each axis of :data:`AXES`, in that order."""
    names = [f.strip() for f in fields]
    scale: dict[str, tuple[int, float]] = {}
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
    text = read_input_text(path, InputKind.TRAJECTORY)
    expect_kind(sniff_csv(text), InputKind.TRAJECTORY, file)
    header: list[tuple[int, float]] | None = None
    names: list[str] = []
    # flat 8-byte arrays: a file at the size cap stays well within memory
    flat = array.array("d")
    times_us = array.array("q")
    for lineno, fields in _rows(text, file):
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
        t_col = header[0][0]
        t_unit = names[t_col].rpartition("_")[2]
        try:
            t_us = parse_time_us(fields[t_col], _UNIT_US[t_unit])
        except InputError as exc:
            raise exc.located(file=file, line=lineno, key=names[t_col]) from None
        values = [t_us / 1e6]
        for (col, factor), axis in zip(header[1:], AXES[1:], strict=True):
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
            _check_range(v * factor, axis, raw, file, lineno, names[col])
            values.append(v * factor)
        if times_us and t_us <= times_us[-1]:
            before = times_us[-1] / 1e6 / header[0][1]
            # times are whole microseconds: a later time less than 1 us on is the same time
            same = (
                " (times are compared to the microsecond)" if float(fields[t_col]) > before else ""
            )
            raise InputError(
                f"time not increasing (got {fields[t_col].strip()} after {before:g}){same}",
                file=file,
                line=lineno,
                key=names[t_col],
            )
        times_us.append(t_us)
        flat.extend(values)
    if header is None:
        raise InputError(f"empty file (expected a header {CANONICAL_HEADER})", file=file, line=1)
    if not times_us:
        raise InputError("no poses after the header (expected at least one row)", file=file)
    arr = np.frombuffer(flat, dtype=float).reshape(len(times_us), len(AXES)).copy()
    return Trajectory(t_s=arr[:, 0], pose=arr[:, 1:], path=path)


def _check_range(value: float, axis: str, raw: str, file: str, line: int, key: str) -> None:
    if axis in ("x", "y", "z") and abs(value) > MAX_TRANSLATION_M:
        raise InputError(
            f"translation out of range (got {raw} = {value:g} m, expected |{axis}| <= "
            f"{1000 * MAX_TRANSLATION_M:g} mm"
            + ("; millimetres need an _mm header)" if key.endswith("_m") else ")"),
            file=file,
            line=line,
            key=key,
        )
    if axis in ("rx", "ry", "rz") and abs(value) > MAX_ROTATION_RAD:
        raise InputError(
            f"rotation out of range (got {raw} = {math.degrees(value):.4g} deg, expected "
            f"|{axis}| <= {math.degrees(MAX_ROTATION_RAD):g} deg"
            + ("; degrees need a _deg header)" if key.endswith("_rad") else ")"),
            file=file,
            line=line,
            key=key,
        )


def _rows(text: str, file: str) -> Iterator[tuple[int, list[str]]]:
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        yield lineno, csv_cells(line, file, lineno)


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
