"""Caches on disk (a boundary package: the numeric core defines what is cached and the seam,
this package keeps it in files).

- :mod:`.table_store` -- :class:`DiskTableStore`: solved actuator tables as ``.npz`` files in
  ``$IAB_CACHE_DIR`` or the user's cache folder; :func:`install_default_store` makes every table
  build use it (also :func:`~.table_store.cache_directory`, :func:`~.table_store.code_version`).
"""

from __future__ import annotations

from .table_store import DiskTableStore, default_store, install_default_store

__all__ = ["DiskTableStore", "default_store", "install_default_store"]
