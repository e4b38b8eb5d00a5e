"""Reading a user's input file as text, with the one-line errors of the boundary."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError


def read_text_file(path: str | Path, what: str) -> str:
    """UTF-8 text of an input file (a leading BOM is dropped).

    Parameters
    ----------
    path
        The file.
    what
        What the file should be, for messages (``"a schedule CSV"``).

    Raises
    ------
    InputError
        Missing file, a directory, an unreadable file, or bytes that are not UTF-8 (with the line
        of the first bad byte).
    """
    file = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", file=file) from None
    except IsADirectoryError:
        raise InputError(f"is a directory (expected {what})", file=file) from None
    except OSError as exc:
        raise InputError(
            f"cannot read file ({exc.strerror or type(exc).__name__})", file=file
        ) from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(f"not UTF-8 text (expected {what})", file=file, line=line) from None
