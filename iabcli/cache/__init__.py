"""Caches on disk (a boundary package: the numeric core defines what is cached and the seam,
this package keeps it in files).

- :mod:`.table_store` -- :class:`DiskTableStore`: solved actuator tables as ``.npz`` files in
  ``$IAB_CACHE_DIR`` or the user's cache folder; :func:`install_default_store` makes every table
  build use it.
"""

from __future__ import annotations

from .table_store import (
    DiskTableStore,
    cache_directory,
    code_version,
    default_store,
    install_default_store,
)

__all__ = [
    "DiskTableStore",
    "cache_directory",
    "code_version",
    "default_store",
    "install_default_store",
]
