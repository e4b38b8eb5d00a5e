"""The one bounded reader behind every input file ``iab`` reads.

Every input (layouts, candidate sets, trajectories, schedules, bench and tensile CSVs, material
libraries, head meshes) is read through :func:`read_input_bytes` / :func:`read_input_text`:

- only regular files: a folder, a named pipe (FIFO), a device or a socket is refused with a line
  saying what the path is. The path is ``stat``-ed first and opened with ``O_NONBLOCK``, and the
  open descriptor is checked again, so a FIFO swapped in between is never blocked on;
- a size cap per kind of file (:data:`SIZE_CAPS`), checked before reading and while reading;
- text must be UTF-8; a UTF-8 byte-order mark is accepted (and dropped) for every kind; UTF-16/32
  byte-order marks and NUL bytes are refused, naming the line.
"""

from __future__ import annotations

import csv
import enum
import errno
import os
import stat

from ..errors import InputError

__all__ = [
    "SIZE_CAPS",
    "InputKind",
    "csv_cells",
    "describe_non_regular",
    "read_input_bytes",
    "read_input_text",
    "read_text_file",
]


class InputKind(enum.StrEnum):
    """The kinds of input file; the value is the name records use, :attr:`label` what messages say."""

    LAYOUT = "layout"
    CANDIDATES = "candidates"
    TRAJECTORY = "trajectory"
    SCHEDULE = "schedule"
    BENCH_CSV = "bench-csv"
    TENSILE_CSV = "tensile-csv"
    MATERIALS = "materials"
    MESH = "mesh"
    TEXT = "text"

    @property
    def label(self) -> str:
        """``"candidate set"``, ``"bench CSV"``: the kind in words."""
        return _LABELS[self]

    @property
    def article(self) -> str:
        """``"a layout"``, ``"a tensile CSV"``."""
        return f"a {self.label}"


_LABELS = {
    InputKind.LAYOUT: "layout",
    InputKind.CANDIDATES: "candidate set",
    InputKind.TRAJECTORY: "trajectory",
    InputKind.SCHEDULE: "schedule",
    InputKind.BENCH_CSV: "bench CSV",
    InputKind.TENSILE_CSV: "tensile CSV",
    InputKind.MATERIALS: "material library",
    InputKind.MESH: "head mesh",
    InputKind.TEXT: "text file",
}

_MiB = 1 << 20

#: Largest file accepted per kind, in bytes. A real layout is a few kB; the caps leave room for
#: generous hand-written files while bounding time and memory (a 1,000,000-row schedule of 8 IABs
#: is about 30 MB; the reader keeps values in flat 8-byte arrays).
SIZE_CAPS: dict[InputKind, int] = {
    InputKind.LAYOUT: 1 * _MiB,
    InputKind.CANDIDATES: 1 * _MiB,
    InputKind.MATERIALS: 1 * _MiB,
    InputKind.TRAJECTORY: 64 * _MiB,
    InputKind.SCHEDULE: 64 * _MiB,
    InputKind.BENCH_CSV: 16 * _MiB,
    InputKind.TENSILE_CSV: 16 * _MiB,
    # trimesh takes about 1 KB of memory a triangle while it loads and checks a mesh: 32 MiB is a
    # binary STL of 670,000 triangles (about 650 MB), far more than a head scan needs
    InputKind.MESH: 32 * _MiB,
    InputKind.TEXT: 16 * _MiB,
}

_BAD_BOMS = (
    (b"\xff\xfe\x00\x00", "UTF-32"),
    (b"\x00\x00\xfe\xff", "UTF-32"),
    (b"\xff\xfe", "UTF-16"),
    (b"\xfe\xff", "UTF-16"),
)


def _size(n: int) -> str:
    if n >= _MiB:
        return f"{n / _MiB:.1f} MiB"
    if n >= 1024:
        return f"{n / 1024:.1f} KiB"
    return f"{n} bytes"


def describe_non_regular(mode: int) -> str | None:
    """What a path of this ``st_mode`` is when it is not a regular file, else ``None``."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _refuse_non_regular(file: str, what: str, mode: int) -> None:
    kind = describe_non_regular(mode)
    if kind is not None:
        raise InputError(f"is {kind}, not a regular file (expected {what})", file=file)


def read_input_bytes(
    path: str | os.PathLike[str], kind: InputKind, what: str | None = None
) -> bytes:
    """The bytes of an input file, bounded by :data:`SIZE_CAPS`.

    Parameters
    ----------
    path
        The file (symbolic links are followed).
    kind
        What the file should be: sets the size cap and the wording of messages.
    what
        How messages name the expected file (default ``kind.article``).

    Raises
    ------
    InputError
        Missing, not a regular file, unreadable, or larger than the cap for ``kind``.
    """
    file = str(path)
    what = what or kind.article
    cap = SIZE_CAPS[kind]
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError("file not found", file=file) from None
    except OSError as exc:
        raise InputError(
            f"cannot read file ({exc.strerror or type(exc).__name__})", file=file
        ) from None
    _refuse_non_regular(file, what, st.st_mode)
    if st.st_size > cap:
        raise InputError(
            f"file too large (got {_size(st.st_size)}, expected at most {_size(cap)} for {what})",
            file=file,
        )
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    flags |= getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ENOENT:
            raise InputError("file not found", file=file) from None
        raise InputError(
            f"cannot read file ({exc.strerror or type(exc).__name__})", file=file
        ) from None
    try:
        # the path may have been replaced between stat and open: check what was opened
        _refuse_non_regular(file, what, os.fstat(fd).st_mode)
        chunks: list[bytes] = []
        total = 0
        while True:
            chunk = os.read(fd, min(1 << 20, cap + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > cap:
                raise InputError(
                    f"file too large (more than {_size(cap)}, expected at most {_size(cap)} "
                    f"for {what})",
                    file=file,
                )
    except OSError as exc:
        raise InputError(
            f"cannot read file ({exc.strerror or type(exc).__name__})", file=file
        ) from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def decode_text(raw: bytes, file: str, what: str) -> str:
    """UTF-8 text of ``raw``; a UTF-8 BOM is dropped, NUL bytes and UTF-16/32 are refused."""
    for bom, name in _BAD_BOMS:
        if raw.startswith(bom):
            raise InputError(
                f"{name} text is not supported (expected {what} in UTF-8)", file=file, line=1
            )
    nul = raw.find(b"\x00")
    if nul >= 0:
        line = raw[:nul].count(b"\n") + 1
        raise InputError(
            f"contains a NUL byte: a binary file, not text (expected {what})", file=file, line=line
        )
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(f"not UTF-8 text (expected {what})", file=file, line=line) from None


def read_input_text(path: str | os.PathLike[str], kind: InputKind, what: str | None = None) -> str:
    """The UTF-8 text of an input file, bounded and checked (see the module docstring).

    ``what`` names the expected file in messages (default ``kind.article``).
    """
    what = what or kind.article
    return decode_text(read_input_bytes(path, kind, what), str(path), what)


_CSV_KINDS = (
    InputKind.TRAJECTORY,
    InputKind.SCHEDULE,
    InputKind.BENCH_CSV,
    InputKind.TENSILE_CSV,
)
_KIND_OF_WHAT = {k.article: k for k in InputKind}
_KIND_OF_WHAT.update(
    {
        "a YAML file": InputKind.LAYOUT,
        "a schedule CSV": InputKind.SCHEDULE,
        "a trajectory CSV": InputKind.TRAJECTORY,
    }
)


def read_text_file(path: str | os.PathLike[str], what: str) -> str:
    """UTF-8 text of an input file, for callers that name the kind in words (``"a bench CSV"``).

    Same checks and caps as :func:`read_input_text`; an unknown ``what`` gets the cap of
    :attr:`InputKind.TEXT` and is named as written. A CSV recognised as another kind than
    ``what`` is refused, naming both (``this is a schedule, not a bench CSV``).
    """
    kind = _KIND_OF_WHAT.get(what, InputKind.TEXT)
    text = decode_text(read_input_bytes(path, kind, what), str(path), what)
    if kind in _CSV_KINDS:
        from .kinds import expect_kind, sniff_csv

        expect_kind(sniff_csv(text), kind, str(path))
    return text


def csv_cells(line: str, file: str, line_no: int, delimiter: str = ",") -> list[str]:
    """The cells of one CSV line, or one :class:`InputError` naming the line.

    :mod:`csv` raises its own error for a cell longer than its field limit (128 KiB) or a stray
    quote; neither is a traceback here.
    """
    try:
        return next(csv.reader([line], delimiter=delimiter))
    except csv.Error as exc:
        raise InputError(f"unreadable CSV line ({exc})", file=file, line=line_no) from None
    except StopIteration:
        return []
