"""On-disk cache of solved actuator tables (:meth:`TabulatedActuator.build`), shared by runs.

Building a membrane actuator table solves the contact problem on a grid (seconds); every
``iab analyze`` of a layout needs the same few tables. A table is a pure function of its
parameters and of the code, so it is stored under a key hashing both:

    key = sha256(canonical parameters, package version, TABLE_FORMAT_VERSION, source digest)

where the source digest hashes the modules that compute a table (so an edited solver never
reads a table the old code solved, even before the package version changes);

in ``$IAB_CACHE_DIR`` or else the user's cache directory (``platformdirs.user_cache_dir("iab")``,
subfolder ``tables``), one ``<key>.npz`` per table (numpy arrays only, no pickles). Loading a
stored table rebuilds the splines from the stored arrays exactly as a fresh build does, so a
cached table evaluates bit-identically to a fresh one.

Safety: entries are written to a unique temporary file in the same folder and moved into place
with an atomic ``os.replace``, so concurrent runs never see a partial entry (the last writer
wins; both wrote the same table). An entry that cannot be read or has the wrong contents is
ignored and rebuilt; a cache folder that cannot be written only costs the speed-up. Set
``IAB_CACHE_DIR=off`` to disable the cache.

This is the mechanics package's one contact with the file system: a transparent memo of a pure
computation, with :class:`TableStore` as the seam (pass ``store=None`` to build without it).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "TABLE_FORMAT_VERSION",
    "DiskTableStore",
    "TableStore",
    "cache_directory",
    "default_store",
    "table_key",
]

#: Version of the stored table layout; bump it when the arrays or their meaning change.
TABLE_FORMAT_VERSION = 2

Arrays = dict[str, NDArray[np.float64]]


class TableStore(Protocol):
    """Where solved tables are kept: ``load`` returns ``None`` for a missing or bad entry."""

    def load(self, key: str) -> Arrays | None: ...

    def save(self, key: str, arrays: Mapping[str, NDArray[np.float64]]) -> None: ...


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("iab")
    except PackageNotFoundError:
        return "unknown"


#: The modules whose code determines a solved table (the key changes when any of them does).
_TABLE_SOURCES = ("actuator.py", "membrane.py", "numerics.py", "energies.py", "table_cache.py")


def _source_digest() -> str:
    """SHA-256 of the table-computing modules' source bytes (read once per process)."""
    global _SOURCE_DIGEST  # noqa: PLW0603 - a per-process memo of immutable source bytes
    if _SOURCE_DIGEST is None:
        h = hashlib.sha256()
        here = Path(__file__).resolve().parent
        for name in _TABLE_SOURCES:
            try:
                h.update(name.encode() + b"\0" + (here / name).read_bytes())
            except OSError:
                h.update(name.encode() + b"\0missing")
        _SOURCE_DIGEST = h.hexdigest()
    return _SOURCE_DIGEST


_SOURCE_DIGEST: str | None = None


def table_key(params: Mapping[str, object]) -> str:
    """Hex SHA-256 of the canonical parameters (floats by ``repr``: exact), the package version,
    :data:`TABLE_FORMAT_VERSION` and the digest of the table-computing source."""
    canon = {k: repr(v) for k, v in sorted(params.items())}
    doc = {
        "params": canon,
        "package": _package_version(),
        "format": TABLE_FORMAT_VERSION,
        "source": _source_digest(),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def cache_directory() -> Path | None:
    """``$IAB_CACHE_DIR`` (``off`` or empty: no cache) or the user cache folder ``iab/tables``."""
    env = os.environ.get("IAB_CACHE_DIR")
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

    def load(self, key: str) -> Arrays | None:
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                out = {k: np.asarray(z[k], dtype=float) for k in z.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
            return None  # unreadable or corrupt: the caller rebuilds and overwrites it
        return out

    def save(self, key: str, arrays: Mapping[str, NDArray[np.float64]]) -> None:
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{key}.", suffix=".npz.tmp", dir=self.folder)
        except OSError:
            return  # cannot write the cache: run without it
        try:
            with os.fdopen(fd, "wb") as fh:
                data = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
                np.savez(fh, **data)  # type: ignore[arg-type]
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path(key))
        except OSError:
            pass
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


def default_store() -> DiskTableStore | None:
    """The store of :func:`cache_directory`, or ``None`` when the cache is off."""
    folder = cache_directory()
    return None if folder is None else DiskTableStore(folder)
