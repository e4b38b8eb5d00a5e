"""Atomic output: every file ``iab`` writes appears whole or not at all (temp file + rename).

An output path must be a regular file or nothing: a folder, a FIFO or a device there is refused
(exit 2) rather than replaced; a failure to write is a one-line runtime fault (exit 1). A
command's outputs are checked together before any work (:func:`check_output_files`): an output
that is one of the command's inputs, or two outputs on one file, are refused, so ``-o`` given
the trajectory's own path never replaces the trajectory. An output path that is a symbolic link
is written through: the file it points to is replaced and the link kept.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

from .errors import InputError, RuntimeFault

__all__ = ["atomic_write_bytes", "atomic_write_text", "check_output_file", "check_output_files"]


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


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one does not exist (yet): the same path once links are resolved
        return os.path.realpath(a) == os.path.realpath(b)


def check_output_files(
    outputs: Mapping[str, str | os.PathLike[str] | None],
    inputs: Iterable[str | os.PathLike[str] | None] = (),
) -> None:
    """Refuse a command's output paths before it does any work.

    Parameters
    ----------
    outputs
        Option name (``"--output"``, ``"--plot"``) -> path, or ``None`` when not given.
    inputs
        The files the command reads (``None`` entries are skipped).

    Raises
    ------
    InputError
        An output is not a file path (:func:`check_output_file`), is one of the inputs (writing
        it would replace the input), or is the same file as another output.
    """
    given = [Path(p) for p in inputs if p is not None]
    seen: dict[str, Path] = {}
    for option, raw in outputs.items():
        if raw is None:
            continue
        try:
            path = check_output_file(raw)
        except InputError as exc:
            raise exc.located(key=option) from None
        for other, earlier in seen.items():
            if _same_file(path, earlier):
                raise InputError(
                    f"is also given as {other} (expected a different file for each output)",
                    file=str(path),
                    key=option,
                )
        if any(_same_file(path, p) for p in given):
            raise InputError(
                "is also an input of this command: writing it would replace that input "
                "(choose another output path)",
                file=str(path),
                key=option,
            )
        seen[option] = path


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and an atomic rename.

    Raises
    ------
    InputError
        ``path`` is a folder or another non-file (see :func:`check_output_file`).
    RuntimeFault
        The file system refused the write (permissions, a full disk).
    """
    if os.path.islink(path):
        path = Path(os.path.realpath(path))  # write through the user's link, keep the link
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
