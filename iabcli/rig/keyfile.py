"""The shared rig key on disk: 64 hex digits and a newline, in a file only its owner can read.

The default path, ``$XDG_CONFIG_HOME/iab/rig.key`` (else ``~/.config/iab/rig.key``), is shared by
``iab rig serve`` (which creates the key if it is missing) and the host commands (which refuse a
missing, malformed or group/world-accessible key). ``docs/rig-protocol.md`` §3.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
from pathlib import Path

from ..errors import InputError
from .auth import KEY_BYTES

_KEY_RE = re.compile(r"[0-9A-Fa-f]{64}")


class KeyFileError(InputError):
    """A key file that cannot be used (missing, unreadable, malformed, too open)."""


def default_key_path() -> Path:
    """``$XDG_CONFIG_HOME/iab/rig.key``, or ``~/.config/iab/rig.key``."""
    base = os.environ.get("XDG_CONFIG_HOME") or ""
    root = Path(base) if base else Path.home() / ".config"
    return root / "iab" / "rig.key"


def _check_directory(path: Path) -> None:
    """Refuse a key whose directory someone else could write: they could swap the file for a
    key of their own (a sticky directory, like /tmp, only lets its owner replace it)."""
    try:
        st = os.stat(path.parent)
    except OSError as exc:
        raise KeyFileError(
            f"cannot inspect the key's directory ({exc.strerror})", file=str(path)
        ) from None
    if st.st_uid not in (os.geteuid(), 0):
        raise KeyFileError(
            f"the key's directory {path.parent} is owned by uid {st.st_uid}, not by you",
            file=str(path),
        )
    if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
        raise KeyFileError(
            f"the key's directory {path.parent} is writable by group or others "
            f"(mode {stat.S_IMODE(st.st_mode):04o})",
            file=str(path),
        )


def load_key(path: Path | None = None) -> bytes:
    """Read the 32-byte key from ``path`` (default: :func:`default_key_path`).

    Raises
    ------
    KeyFileError
        Naming the file: missing, unreadable, accessible by group or others, or not 64 hex
        digits.
    """
    path = default_key_path() if path is None else Path(path)
    try:
        # O_NOFOLLOW: a symbolic link is refused; O_NONBLOCK: a FIFO cannot hang the open
        fd = os.open(
            path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
        )
    except FileNotFoundError:
        raise KeyFileError(
            "rig key file not found (run the rig once to create it, or pass the key file)",
            file=str(path),
        ) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise KeyFileError(
                "rig key is a symbolic link (refused: give the file itself)", file=str(path)
            ) from None
        raise KeyFileError(f"cannot read the rig key ({exc.strerror})", file=str(path)) from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError("rig key is not a regular file", file=str(path))
        if st.st_uid != os.geteuid():
            raise KeyFileError(
                f"rig key is owned by uid {st.st_uid}, not by you (uid {os.geteuid()})",
                file=str(path),
            )
        if st.st_mode & 0o077:
            raise KeyFileError(
                f"rig key is accessible by group or others (mode {stat.S_IMODE(st.st_mode):04o}, "
                "expected 0600)",
                file=str(path),
            )
        data = fh.read(256)
    _check_directory(path)
    try:
        text = data.decode("ascii").strip()
    except UnicodeDecodeError:
        text = ""
    if not _KEY_RE.fullmatch(text):
        raise KeyFileError(
            f"rig key must be {2 * KEY_BYTES} hex digits and a newline", file=str(path), line=1
        )
    return bytes.fromhex(text)


def create_key(path: Path | None = None) -> tuple[bytes, bool]:
    """Load the key at ``path``, creating it (mode 0600, directory 0700) if it does not exist.

    Returns the key and whether it was created. An existing file is never replaced.

    Raises
    ------
    KeyFileError
        As :func:`load_key`, or if the file cannot be created.
    """
    path = default_key_path() if path is None else Path(path)
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        raise KeyFileError(f"cannot create the rig key ({exc.strerror})", file=str(path)) from None
    if os.path.lexists(path):
        return load_key(path), False
    _check_directory(path)
    key = os.urandom(KEY_BYTES)
    # Written whole under a temporary name, then linked into place: a host starting at the same
    # moment never reads a half-written key, and link() (unlike rename) never replaces a file
    # that appeared meanwhile.
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    try:
        fd = os.open(
            tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600
        )
    except OSError as exc:
        raise KeyFileError(f"cannot create the rig key ({exc.strerror})", file=str(path)) from None
    try:
        try:
            os.fchmod(fd, 0o600)  # whatever the umask
            os.write(fd, key.hex().encode("ascii") + b"\n")
            os.fsync(fd)
        finally:
            os.close(fd)
        os.link(tmp, path)
    except FileExistsError:
        return load_key(path), False  # another process created it first: use theirs
    except OSError as exc:
        raise KeyFileError(f"cannot write the rig key ({exc.strerror})", file=str(path)) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()  # our own temporary file
    return key, True
