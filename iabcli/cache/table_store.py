"""The on-disk store of solved actuator tables (the :class:`~iabcli.mechanics.table_cache.
TableStore` the command-line tool and the layout readers install).

Where: ``$IAB_CACHE_DIR`` (``off`` or empty: no cache), else the user's cache folder
(``platformdirs.user_cache_dir("iab")/tables``); inside it one subfolder per
:func:`code_version` and one ``<key>.npz`` per table (numpy arrays only, no pickles; the key is
:func:`~iabcli.mechanics.table_cache.table_key`). The code version hashes the package version
and the source of the modules that compute a table, so an edited solver never reads a table the
old code solved, even before the package version changes.

Safety: entries are written to a unique temporary file in the same folder and moved into place
with an atomic ``os.replace``, so concurrent runs never see a partial entry (the last writer
wins; both wrote the same table). A build holds an exclusive ``flock`` on ``.<key>.lock`` in the
folder (POSIX; elsewhere, or where the lock file cannot be made, builds just do not wait), so
runs started together solve a table once and the others load it; the kernel releases the lock
of a process that dies. An entry that cannot be read or has the wrong contents is
ignored and rebuilt; a cache folder that cannot be written only costs the speed-up.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

__all__ = [
    "DiskTableStore",
    "cache_directory",
    "code_version",
    "default_store",
    "install_default_store",
]

ENV = "IAB_CACHE_DIR"

_MECHANICS = Path(__file__).resolve().parents[1] / "mechanics"
#: The files whose code determines a solved table (the code version changes when any does).
TABLE_SOURCES = (
    _MECHANICS / "actuator.py",
    _MECHANICS / "membrane.py",
    _MECHANICS / "numerics.py",
    _MECHANICS / "energies.py",
    _MECHANICS / "table_cache.py",
    Path(__file__).resolve(),
)


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("iab")
    except PackageNotFoundError:
        return "unknown"


def _source_digest() -> str:
    """SHA-256 of the table-computing modules' source bytes (read once per process)."""
    global _SOURCE_DIGEST  # noqa: PLW0603 - a per-process memo of immutable source bytes
    if _SOURCE_DIGEST is None:
        h = hashlib.sha256()
        for path in TABLE_SOURCES:
            try:
                h.update(path.name.encode() + b"\0" + path.read_bytes())
            except OSError:
                h.update(path.name.encode() + b"\0missing")
        _SOURCE_DIGEST = h.hexdigest()
    return _SOURCE_DIGEST


_SOURCE_DIGEST: str | None = None


def code_version() -> str:
    """24 hex digits of SHA-256(package version, source digest of :data:`TABLE_SOURCES`)."""
    doc = f"{_package_version()}\0{_source_digest()}".encode()
    return hashlib.sha256(doc).hexdigest()[:24]


def cache_directory() -> Path | None:
    """``$IAB_CACHE_DIR`` (``off`` or empty: no cache) or the user cache folder ``iab/tables``."""
    env = os.environ.get(ENV)
    if env is not None:
        return None if env.strip().lower() in ("", "off") else Path(env)
    import platformdirs

    return Path(platformdirs.user_cache_dir("iab")) / "tables"


class DiskTableStore:
    """Tables as ``<folder>/<key>.npz`` (see the module docstring for the guarantees)."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.npz"

    def load(self, key: str) -> dict[str, NDArray[np.float64]] | None:
        import numpy as np

        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                out = {k: np.asarray(z[k], dtype=float) for k in z.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
            return None  # unreadable or corrupt: the caller rebuilds and overwrites it
        return out

    @contextlib.contextmanager
    def build_lock(self, key: str) -> Iterator[None]:
        """Exclusive lock for solving ``key`` (module docs); a no-op where it cannot be had."""
        try:
            import fcntl
        except ImportError:  # not POSIX: concurrent builds solve the table each
            yield
            return
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.folder / f".{key}.lock", os.O_RDWR | os.O_CREAT, 0o600)
        except OSError:
            yield  # cannot write the cache: run without it (and without waiting)
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)  # releases the lock

    def save(self, key: str, arrays: Mapping[str, NDArray[np.float64]]) -> None:
        import numpy as np

        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{key}.", suffix=".npz.tmp", dir=self.folder)
        except OSError:
            return  # cannot write the cache: run without it
        try:
            with os.fdopen(fd, "wb") as fh:
                data: dict[str, Any] = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
                np.savez(fh, **data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path(key))
        except OSError:
            pass
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


def default_store() -> DiskTableStore | None:
    """The store in :func:`cache_directory` for this :func:`code_version` (``None``: cache off).

    Reads ``$IAB_CACHE_DIR`` at each call: the store follows the environment of the moment."""
    folder = cache_directory()
    return None if folder is None else DiskTableStore(folder / code_version())


def install_default_store() -> None:
    """Make every table build use :func:`default_store` (idempotent)."""
    from ..mechanics import table_cache

    table_cache.install_store(default_store)
