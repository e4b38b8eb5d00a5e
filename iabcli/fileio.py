"""Atomic output: every file ``iab`` writes appears whole or not at all (temp file + rename).

An output path must be a regular file or nothing: a folder, a FIFO or a device there is refused
(exit 2) rather than replaced; a failure to write is a one-line runtime fault (exit 1).
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from .errors import InputError, RuntimeFault

__all__ = ["atomic_write_bytes", "atomic_write_text", "check_output_file"]


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """Refuse an output path that exists and is not a regular file.

    Raises
    ------
    InputError
        A folder, FIFO, device or socket is at ``path``, or its parent is not a folder.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        parent = path.parent
        if parent.exists() and not parent.is_dir():
            raise InputError(
                f"{parent} is not a folder (expected an output file path)", file=str(path)
            ) from None
        return path
    except NotADirectoryError:
        raise InputError("a parent of this path is not a folder", file=str(path)) from None
    if not stat.S_ISREG(st.st_mode):
        from .layout.textfile import describe_non_regular

        raise InputError(
            f"is {describe_non_regular(st.st_mode)}, not a file (expected an output file path)",
            file=str(path),
        )
    return path


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and an atomic rename.

    Raises
    ------
    InputError
        ``path`` is a folder or another non-file (see :func:`check_output_file`).
    RuntimeFault
        The file system refused the write (permissions, a full disk).
    """
    path = check_output_file(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise RuntimeFault(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        # mkstemp makes the file private (0600); a written output should get the usual umask mode
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise RuntimeFault(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))
