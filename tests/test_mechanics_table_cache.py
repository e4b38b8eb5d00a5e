"""``iabcli.mechanics.table_cache``: the pure seam of the actuator-table cache: exact keys, the
in-memory store, and the store every build asks for (none until the boundary installs one)."""

from __future__ import annotations

import numpy as np
import pytest

from iabcli.mechanics import actuator, table_cache
from iabcli.mechanics.energies import make_energy
from iabcli.mechanics.table_cache import MemoryTableStore, active_store, install_store, table_key


def test_key_depends_on_exact_parameters_and_format(monkeypatch):
    base = {"radius_m": 0.0275, "head_radius_m": float("inf")}
    k = table_key(base)
    assert k == table_key(dict(reversed(list(base.items())))) and len(k) == 64  # order-free
    assert table_key({**base, "radius_m": 0.0275 * (1 + 1e-15)}) != k  # exact floats
    assert table_key({**base, "extra": 1}) != k
    monkeypatch.setattr(table_cache, "TABLE_FORMAT_VERSION", table_cache.TABLE_FORMAT_VERSION + 1)
    assert table_key(base) != k
    monkeypatch.undo()
    assert table_key(base) == k


def test_memory_store_keeps_copies():
    store = MemoryTableStore()
    assert store.load("k") is None and len(store) == 0
    arrays = {"a": np.arange(3.0)}
    store.save("k", arrays)
    arrays["a"][0] = 99.0  # the caller's array changes: the stored one does not
    got = store.load("k")
    assert got is not None and np.array_equal(got["a"], [0.0, 1.0, 2.0])
    got["a"][1] = -1.0  # nor does a loaded copy change the store
    again = store.load("k")
    assert again is not None and np.array_equal(again["a"], [0.0, 1.0, 2.0])
    assert len(store) == 1


@pytest.fixture
def no_provider(monkeypatch):
    monkeypatch.setattr(table_cache, "_provider", None)  # restored after the test


def test_no_store_until_one_is_installed(no_provider):
    assert active_store() is None
    store = MemoryTableStore()
    install_store(lambda: store)
    assert active_store() is store
    install_store(None)
    assert active_store() is None


class _Stop(Exception):
    pass


def test_builds_ask_the_installed_store_first(no_provider, monkeypatch):
    # a table build looks its key up in the installed store before it solves anything: once,
    # and again under the store's build lock (another process may have solved it meanwhile)
    asked = []

    class Recording(MemoryTableStore):
        def load(self, key):
            asked.append(key)
            return None

    def solve(*a, **k):
        raise _Stop

    install_store(Recording)
    monkeypatch.setattr(actuator, "_solve_table", solve)
    energy = make_energy("neo-hookean", {"mu": 7.2e4})
    with pytest.raises(_Stop):
        actuator.tabulated_actuator.__wrapped__(energy, 0.0275, 0.0025)
    assert len(asked) == 2 and asked[0] == asked[1] and len(asked[0]) == 64
