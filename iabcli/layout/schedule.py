"""Schedule CSV files: the gauge pressure of every IAB over time.

::

    # layout: paper-8iab sha256:3f9c...e1
    t_s,neck-L,neck-R,...
    0.0,20.7,20.7,...
    0.01,20.9,20.6,...

The first line ties the schedule to the exact bytes of its layout file (SHA-256). The header
names ``t_s`` and then one column per IAB id of that layout, each exactly once. Values are
seconds and gauge kPa. Blank lines and later lines starting with ``#`` are ignored.

Reading against a layout checks, in file order, everything ``iab run-schedule`` needs before it
may touch a rig: the hash, the columns, strictly increasing finite times, finite pressures within
the layout's ``pressure.min``/``pressure.max``, and every ramp between consecutive rows within
``pressure.max_rate``. The first violation is one :class:`~iabcli.errors.InputError` naming the
file, line, column and row.

Times are read as decimals and held in integer microseconds (``Schedule.t_us``), so that "time
increases" and the runner's "rows at least 1 ms apart" can be exact comparisons: a row written as
``128.004`` after ``128.003`` is 1000 us later, not 0.99999999998 ms. Times finer than 1 us are
rounded to it.
"""

from __future__ import annotations

import array
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..fileio import atomic_write_text
from .kinds import expect_kind, sniff_csv
from .textfile import InputKind, read_input_text
from .units import parse_time_us

if TYPE_CHECKING:
    from .loader import LoadedLayout

HEADER_RE = re.compile(r"#\s*layout:\s*(?P<name>\S+)\s+sha256:(?P<hash>[0-9a-fA-F]{64})\s*")
ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")
# Relative slack on the rate and limit checks, so that a schedule written at exactly the limit
# (then printed in decimal and read back) is not refused for a rounding error.
REL_SLACK = 1e-9


@dataclass(frozen=True)
class Schedule:
    """A pressure schedule, in SI.

    Attributes
    ----------
    layout_name, layout_sha256
        The layout the schedule was made for (from its first line).
    ids : (k,) IAB ids, in column order
    t_s : (n,) strictly increasing times, s
    pressures_pa : (n, k) gauge pressures, Pa
    lines : (n,) 1-based file line of each row (for error messages)
    path : the file it came from, if any
    t_us : (n,) the same times in integer microseconds, int64 (exact, for interval checks)
    """

    layout_name: str
    layout_sha256: str
    ids: tuple[str, ...]
    t_s: np.ndarray
    pressures_pa: np.ndarray
    lines: tuple[int, ...]
    path: Path | None = None
    t_us: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0


def _fmt_kpa(pa: float) -> str:
    return f"{pa / 1000:.4g} kPa"


def _layout_limits(layout: LoadedLayout) -> tuple[float, float, float]:
    p = layout.layout.pressure
    return float(p.min_pa), float(p.max_pa), float(p.max_rate_pa_s)


def read_schedule(path: str | Path, layout: LoadedLayout | None = None) -> Schedule:
    """Read a schedule CSV; with ``layout`` (a loaded layout) validate it completely against it.

    Parameters
    ----------
    path
        The CSV file.
    layout
        A :class:`~iabcli.layout.LoadedLayout` (``sha256``, ``path``, ``layout.name``,
        ``layout.pressure``, ``layout.iabs``), or ``None`` to check only the file's own
        consistency (header, finite values, increasing time, non-negative pressures).

    Raises
    ------
    InputError
        ``FILE:LINE: column: row R: what is wrong (got X, expected Y)`` for the first problem.
    """
    path = Path(path)
    file = str(path)
    text = read_input_text(path, InputKind.SCHEDULE)
    lines = text.splitlines()
    if not lines:
        raise InputError(
            "empty file (expected '# layout: NAME sha256:HASH' then a t_s,... header)",
            file=file,
            line=1,
            key="layout",
        )
    m = HEADER_RE.fullmatch(lines[0].strip())
    if not m:
        expect_kind(sniff_csv(text), InputKind.SCHEDULE, file)
        raise InputError(
            f"first line must be '# layout: NAME sha256:HASH' (got {lines[0][:60]!r})",
            file=file,
            line=1,
            key="layout",
        )
    name, digest = m["name"], m["hash"].lower()
    if layout is not None:
        lname = layout.layout.name
        if digest != layout.sha256.lower():
            raise InputError(
                f"schedule was made for layout {name!r} sha256:{digest[:12]}..., but "
                f"{layout.path} ({lname!r}) has sha256:{layout.sha256[:12]}... (expected "
                f"the hash of the layout it was made for; regenerate the schedule)",
                file=file,
                line=1,
                key="layout",
            )
        if name != lname:
            raise InputError(
                f"schedule names layout {name!r} but the layout file is {lname!r}",
                file=file,
                line=1,
                key="layout",
            )

    # header: the first non-blank, non-comment line after line 1
    idx = 1
    while idx < len(lines) and (not lines[idx].strip() or lines[idx].lstrip().startswith("#")):
        idx += 1
    if idx >= len(lines):
        raise InputError(
            "no header (expected 't_s,<iab id>,...')", file=file, line=idx + 1, key="t_s"
        )
    header_line = idx + 1
    cols = [c.strip() for c in lines[idx].split(",")]
    if cols[0] != "t_s":
        raise InputError(
            f"first column must be 't_s' (got {cols[0]!r})",
            file=file,
            line=header_line,
            key=cols[0] or "column 1",
        )
    ids = cols[1:]
    if not ids:
        raise InputError(
            "no IAB columns (expected 't_s,<iab id>,...')", file=file, line=header_line, key="t_s"
        )
    known = [iab.id for iab in layout.layout.iabs] if layout is not None else None
    seen: set[str] = set()
    for c, col in enumerate(ids, start=2):
        if not ID_RE.fullmatch(col):
            raise InputError(
                f"bad column name {col!r} (expected an IAB id)",
                file=file,
                line=header_line,
                key=col or f"column {c}",
            )
        if col in seen:
            raise InputError(
                f"duplicate column {col!r} (expected each IAB once)",
                file=file,
                line=header_line,
                key=col,
            )
        seen.add(col)
        if known is not None and col not in known:
            raise InputError(
                f"unknown IAB column {col!r} (expected one of: {', '.join(known)})",
                file=file,
                line=header_line,
                key=col,
            )
    if known is not None and layout is not None:
        for k in known:
            if k not in seen:
                raise InputError(
                    f"no column for IAB {k!r} (expected one per IAB of layout "
                    f"{layout.layout.name!r})",
                    file=file,
                    line=header_line,
                    key=k,
                )

    if layout is not None:
        p_min, p_max, rate = _layout_limits(layout)
    else:
        p_min, p_max, rate = 0.0, math.inf, math.inf
    n_cols = len(ids) + 1
    # flat typed arrays: 8 bytes a value, so a file at the size cap stays within memory
    times_us = array.array("q")
    flat = array.array("d")
    prev: list[float] = []
    row_lines = array.array("q")
    for i in range(idx + 1, len(lines)):
        raw = lines[i].strip()
        if not raw or raw.startswith("#"):
            continue
        lineno = i + 1
        r = len(row_lines) + 1
        fields = [f.strip() for f in raw.split(",")]
        if len(fields) != n_cols:
            key = cols[len(fields)] if len(fields) < n_cols else f"column {n_cols + 1}"
            raise InputError(
                f"row {r}: expected {n_cols} values (t_s and {len(ids)} IABs), got {len(fields)}",
                file=file,
                line=lineno,
                key=key,
            )
        t_us = _time_us(fields[0], r, file, lineno)
        values = []
        for col, f in zip(cols, fields, strict=False):
            try:
                v = float(f)
            except ValueError:
                what = "a time in s" if col == "t_s" else "a gauge pressure in kPa"
                raise InputError(
                    f"row {r}: not a number (got {f!r}, expected {what})",
                    file=file,
                    line=lineno,
                    key=col,
                ) from None
            if not math.isfinite(v):
                raise InputError(
                    f"row {r}: not finite (got {f!r})", file=file, line=lineno, key=col
                )
            values.append(v)
        p = [1000.0 * v for v in values[1:]]
        if times_us and not t_us > times_us[-1]:
            raise InputError(
                f"row {r}: time does not increase (got t_s={fields[0]} after t_s="
                f"{times_us[-1] / 1e6:g} on line {row_lines[-1]}, expected > "
                f"{times_us[-1] / 1e6:g})",
                file=file,
                line=lineno,
                key="t_s",
            )
        for col, v in zip(ids, p, strict=False):
            if v < p_min - REL_SLACK * max(1.0, abs(p_min)):
                bound = "the layout's minimum" if layout is not None else "0 (gauge)"
                raise InputError(
                    f"row {r}: pressure below {bound} (got {_fmt_kpa(v)}, expected >= "
                    f"{_fmt_kpa(p_min)})",
                    file=file,
                    line=lineno,
                    key=col,
                )
            if v > p_max * (1 + REL_SLACK):
                raise InputError(
                    f"row {r}: pressure above the layout's maximum (got {_fmt_kpa(v)}, "
                    f"expected <= {_fmt_kpa(p_max)})",
                    file=file,
                    line=lineno,
                    key=col,
                )
        if prev and math.isfinite(rate):
            dt = (t_us - times_us[-1]) / 1e6
            for col, v, v0 in zip(ids, p, prev, strict=False):
                r_pa_s = abs(v - v0) / dt
                if r_pa_s > rate * (1 + 1e-6):
                    raise InputError(
                        f"row {r}: ramp too steep from line {row_lines[-1]} (got "
                        f"{r_pa_s / 1000:.4g} kPa/s, expected <= {rate / 1000:.4g} kPa/s)",
                        file=file,
                        line=lineno,
                        key=col,
                    )
        times_us.append(t_us)
        flat.extend(p)
        prev = p
        row_lines.append(lineno)
    if not row_lines:
        raise InputError("no rows after the header", file=file, line=header_line, key="t_s")
    return Schedule(
        name,
        digest,
        tuple(ids),
        np.frombuffer(times_us, dtype=np.int64) / 1e6,
        np.frombuffer(flat, dtype=float).reshape(len(row_lines), len(ids)).copy(),
        tuple(row_lines),
        path,
        np.frombuffer(times_us, dtype=np.int64).copy(),
    )


def _time_us(text: str, row: int, file: str, line: int) -> int:
    """A schedule time in integer microseconds, from its decimal text (exact, not via float)."""
    try:
        return parse_time_us(text)
    except InputError as exc:
        raise InputError(f"row {row}: {exc.message}", file=file, line=line, key="t_s") from None


def check_schedule_file(path: str | Path, layout_path: str | Path | None = None) -> str:
    """Validate a schedule file (against ``layout_path`` if given); a one-line summary."""
    layout = None
    if layout_path is not None:
        from .loader import load_layout

        layout = load_layout(layout_path)
    s = read_schedule(path, layout)
    if layout is not None:
        # what run-schedule checks beyond the file itself (row spacing the runner can pace,
        # channels and pressures the valve protocol carries): the same call, the same lines
        from ..rig.plan import build_plan

        build_plan(s, layout)
    peak = float(s.pressures_pa.max()) if s.pressures_pa.size else 0.0
    where = (
        f"checked against {layout_path}"
        if layout is not None
        else "not checked against a layout (pass --layout)"
    )
    return (
        f"schedule for {s.layout_name!r}: {len(s.t_s)} row{'s' * (len(s.t_s) != 1)} x "
        f"{len(s.ids)} IAB{'s' * (len(s.ids) != 1)} over "
        f"{s.duration_s:g} s, peak {peak / 1000:.4g} kPa; {where}"
    )


def _num(v: float) -> str:
    """Shortest decimal that reads back to the same float."""
    text = repr(float(v))
    return "0" if text in ("0.0", "-0.0") else text


def write_schedule(
    path: str | Path,
    layout_name: str,
    layout_sha256: str,
    times_s: Sequence[float],
    ids: Sequence[str],
    pressures_pa: Any,
) -> Path:
    """Write a schedule CSV atomically.

    Parameters
    ----------
    path
        Output file (written via a temporary file and a rename).
    layout_name, layout_sha256
        The layout the schedule belongs to (``LoadedLayout.layout.name`` and ``.sha256``).
    times_s : (n,) strictly increasing finite times, s
    ids : (k,) IAB ids, the column order
    pressures_pa : (n, k) finite gauge pressures, Pa (written in kPa)

    Raises
    ------
    ValueError
        If the arguments do not describe a valid schedule (a programming error, not user input).
    """
    t = np.asarray(times_s, dtype=float)
    p = np.asarray(pressures_pa, dtype=float)
    ids = [str(i) for i in ids]
    if not ID_RE.fullmatch(layout_name or ""):
        raise ValueError(f"bad layout name {layout_name!r}")
    if not re.fullmatch(r"[0-9a-fA-F]{64}", layout_sha256 or ""):
        raise ValueError("layout_sha256 must be 64 hex digits")
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"times_s must be a non-empty 1-D array (got shape {t.shape})")
    if p.shape != (t.size, len(ids)):
        raise ValueError(f"pressures_pa must have shape {(t.size, len(ids))} (got {p.shape})")
    if len(set(ids)) != len(ids) or not all(ID_RE.fullmatch(i) for i in ids) or not ids:
        raise ValueError(f"ids must be distinct IAB ids (got {ids})")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
        raise ValueError("times and pressures must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("times must be strictly increasing")
    out = [f"# layout: {layout_name} sha256:{layout_sha256.lower()}", ",".join(["t_s", *ids])]
    for ti, row in zip(t, p, strict=False):
        out.append(",".join([_num(ti), *(_num(v / 1000.0) for v in row)]))
    return atomic_write_text(path, "\n".join(out) + "\n")
