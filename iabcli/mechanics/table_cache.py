"""The seam through which solved actuator tables (:meth:`TabulatedActuator.build`) are kept
between builds: a key, a store protocol, an in-memory store, and the store the builds use.

Building a membrane actuator table solves the contact problem on a grid (seconds); every
``iab analyze`` of a layout needs the same few tables. A table is a pure function of its
parameters, so a store keeps its solved grid under

    key = sha256(canonical parameters, TABLE_FORMAT_VERSION)

(floats by ``repr``: exact). A store returns ``None`` for a missing or unusable entry and the
table is solved again; a stored grid rebuilds the splines exactly as a fresh solve does, so a
stored table evaluates bit-identically to a fresh one.

This module does no I/O. The on-disk store (``$IAB_CACHE_DIR`` or the user's cache folder,
keyed in addition by the package version and the table code) is a boundary concern:
:mod:`iabcli.cache` defines it and installs it with :func:`install_store`; until something is
installed, :func:`active_store` is ``None`` and every table is solved.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    Arrays = dict[str, NDArray[np.float64]]

__all__ = [
    "TABLE_FORMAT_VERSION",
    "MemoryTableStore",
    "StoreProvider",
    "TableStore",
    "active_store",
    "build_lock",
    "install_store",
    "table_key",
]

#: Version of the stored table layout; bump it when the arrays or their meaning change.
TABLE_FORMAT_VERSION = 2


class TableStore(Protocol):
    """Where solved tables are kept: ``load`` returns ``None`` for a missing or bad entry;
    ``save`` may silently keep nothing (a store only ever costs or saves time)."""

    def load(self, key: str) -> Arrays | None: ...

    def save(self, key: str, arrays: Mapping[str, NDArray[np.float64]]) -> None: ...


def build_lock(store: TableStore | None, key: str) -> contextlib.AbstractContextManager[object]:
    """Held while ``key`` is solved and saved, so that one builder at a time solves a table.

    A store may offer ``build_lock(key)`` (the on-disk store locks across processes: runs
    started together wait for the first one's table instead of each solving it); otherwise,
    and without a store, this is a no-op. A builder that got the lock loads the entry again
    before solving: it may have been written meanwhile.
    """
    lock = getattr(store, "build_lock", None)
    if lock is None:
        return contextlib.nullcontext()
    out: contextlib.AbstractContextManager[object] = lock(key)
    return out


#: A function returning the store to use now (or ``None``: solve every table).
StoreProvider = Callable[[], "TableStore | None"]


def table_key(params: Mapping[str, object]) -> str:
    """Hex SHA-256 of the canonical parameters (floats by ``repr``: exact) and
    :data:`TABLE_FORMAT_VERSION`."""
    canon = {k: repr(v) for k, v in sorted(params.items())}
    doc = {"params": canon, "format": TABLE_FORMAT_VERSION}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


class MemoryTableStore:
    """Tables kept in this process (copies in and out: a caller cannot alter a stored grid)."""

    def __init__(self) -> None:
        self._tables: dict[str, Arrays] = {}

    def load(self, key: str) -> Arrays | None:
        import numpy as np

        got = self._tables.get(key)
        return None if got is None else {k: np.array(v, dtype=float) for k, v in got.items()}

    def save(self, key: str, arrays: Mapping[str, NDArray[np.float64]]) -> None:
        import numpy as np

        self._tables[key] = {k: np.array(v, dtype=float) for k, v in arrays.items()}

    def __len__(self) -> int:
        return len(self._tables)


_provider: StoreProvider | None = None


def install_store(provider: StoreProvider | None) -> None:
    """Use ``provider()`` as the store of every table build from now on (``None``: no store).

    A provider rather than a store, so that the boundary can decide per build (for instance
    from an environment variable read at that moment)."""
    global _provider  # noqa: PLW0603 - the one process-wide seam
    _provider = provider


def active_store() -> TableStore | None:
    """The store the installed provider gives now (``None`` when none is installed)."""
    return None if _provider is None else _provider()
