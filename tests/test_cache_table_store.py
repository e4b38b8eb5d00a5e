"""``iabcli.cache.table_store``: the on-disk store of actuator tables: identical results,
corrupt entries rebuilt, concurrent writers, a folder per code version, the environment."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from iabcli.cache import table_store
from iabcli.cache.table_store import (
    DiskTableStore,
    cache_directory,
    code_version,
    default_store,
    install_default_store,
)
from iabcli.mechanics import table_cache
from iabcli.mechanics.actuator import TabulatedActuator
from iabcli.mechanics.energies import make_energy
from iabcli.units import PSI_PA

A, H = 0.0275, 0.0025
ENERGY = make_energy("yeoh", {"c10": 3.6e4, "c20": 250.0, "c30": 23.0})
SMALL = {"n_pressure": 6, "n_standoff": 16}
P = np.geomspace(1.0, 15.0, 9) * PSI_PA


def _build(store):
    return TabulatedActuator.build(ENERGY, A, H, 1.0e6, store=store, **SMALL)


def _evaluate(t):
    h = t.apex_height_m(P)
    s = np.outer(h, np.linspace(0.7, 1.1, 7))
    pp = np.broadcast_to(P[:, None], s.shape)
    return np.stack(
        [
            t.normal_force_n(pp, s),
            t.force_gain_n_per_pa(pp, s),
            t.normal_stiffness_n_per_m(pp, s),
            t.volume_m3(pp, s),
            t.gas_volume(pp, s).dvolume_dpressure_m3_per_pa,
        ]
    )


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """One table solved with a store (the only real solve of this file): (table, folder)."""
    folder = tmp_path_factory.mktemp("tables")
    return _build(DiskTableStore(folder)), folder


@pytest.fixture
def store(solved, tmp_path):
    """A private copy of the store holding the solved table."""
    (src,) = solved[1].glob("*.npz")
    (tmp_path / src.name).write_bytes(src.read_bytes())
    return DiskTableStore(tmp_path)


@pytest.fixture
def counted_solve(monkeypatch, solved):
    """Replace the grid solve by the stored arrays of the solved table, counting calls."""
    from iabcli.mechanics import actuator

    (src,) = solved[1].glob("*.npz")
    arrays = DiskTableStore(solved[1]).load(src.stem)
    calls = []

    def solve(*a, **k):
        calls.append(1)
        return arrays

    monkeypatch.setattr(actuator, "_solve_table", solve)
    return calls


def test_cached_table_is_identical_to_a_fresh_one(solved, store, counted_solve):
    fresh = solved[0]
    again = _build(store)  # loads
    assert counted_solve == []  # nothing solved
    assert np.array_equal(_evaluate(again), _evaluate(fresh))
    assert again.u_min == fresh.u_min and again.p_max_pa == fresh.p_max_pa
    assert again.equilibrium_rel_error == fresh.equilibrium_rel_error
    for k, v in fresh.grid.items():
        assert np.array_equal(again.grid[k], v), k


@pytest.mark.parametrize("garbage", [b"", b"not a zip file", b"PK\x03\x04 truncated"])
def test_corrupt_entry_is_ignored(store, garbage):
    (path,) = store.folder.glob("*.npz")
    path.write_bytes(garbage)
    assert store.load(path.stem) is None


def test_corrupt_entry_is_rebuilt(solved, store, counted_solve):
    (path,) = store.folder.glob("*.npz")
    path.write_bytes(path.read_bytes()[:100])  # truncated by a crash
    t = _build(store)
    assert counted_solve == [1]
    assert np.array_equal(_evaluate(t), _evaluate(solved[0]))
    assert store.load(path.stem) is not None  # rewritten with a valid entry
    _build(store)
    assert counted_solve == [1]  # and used from then on


def test_entry_missing_arrays_is_rebuilt(store, counted_solve):
    (path,) = store.folder.glob("*.npz")
    store.save(path.stem, {"force": np.zeros(3)})
    _build(store)
    assert counted_solve == [1]


def test_two_processes_writing_concurrently_leave_a_valid_entry(tmp_path):
    script = textwrap.dedent(
        f"""
        import numpy as np
        from iabcli.cache.table_store import DiskTableStore
        store = DiskTableStore({str(tmp_path)!r})
        rng = np.random.default_rng(0)
        arrays = {{"a": rng.normal(size=20000), "b": np.arange(5.0)}}
        for _ in range(40):
            store.save("k" * 64, arrays)
        """
    )
    procs = [subprocess.Popen([sys.executable, "-c", script]) for _ in range(2)]
    assert all(p.wait(timeout=120) == 0 for p in procs)
    got = DiskTableStore(tmp_path).load("k" * 64)
    rng = np.random.default_rng(0)
    assert got is not None and np.array_equal(got["a"], rng.normal(size=20000))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k" * 64 + ".npz"]  # no temp files


def test_unwritable_cache_costs_only_the_speed(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    store = DiskTableStore(blocker / "tables")  # a folder under a regular file: cannot exist
    store.save("k", {"a": np.zeros(2)})
    assert store.load("k") is None
    assert blocker.read_text() == "x"


def test_code_version_depends_on_package_and_source(monkeypatch):
    v = code_version()
    assert v == code_version() and len(v) == 24
    monkeypatch.setattr(table_store, "_package_version", lambda: "999")
    assert code_version() != v
    monkeypatch.undo()
    assert code_version() == v
    monkeypatch.setattr(table_store, "_source_digest", lambda: "edited solver")
    assert code_version() != v  # edited table code never reads an old table


def test_source_digest_covers_the_table_code():
    names = {p.name for p in table_store.TABLE_SOURCES}
    assert {"actuator.py", "membrane.py", "numerics.py", "table_cache.py"} <= names
    assert all(p.is_file() for p in table_store.TABLE_SOURCES)  # a rename would go unnoticed


def test_cache_directory_honours_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path))
    assert cache_directory() == tmp_path
    store = default_store()
    assert isinstance(store, DiskTableStore) and store.folder == tmp_path / code_version()
    monkeypatch.setenv("IAB_CACHE_DIR", "off")
    assert cache_directory() is None and default_store() is None
    monkeypatch.setenv("IAB_CACHE_DIR", " ")
    assert cache_directory() is None
    monkeypatch.delenv("IAB_CACHE_DIR")
    import platformdirs

    assert (
        cache_directory()
        == __import__("pathlib").Path(platformdirs.user_cache_dir("iab")) / "tables"
    )


def test_installed_store_follows_the_environment_of_each_build(monkeypatch, tmp_path):
    monkeypatch.setattr(table_cache, "_provider", None)  # restored after the test
    assert table_cache.active_store() is None
    install_default_store()
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path / "a"))
    store = table_cache.active_store()
    assert isinstance(store, DiskTableStore) and store.folder.parent == tmp_path / "a"
    monkeypatch.setenv("IAB_CACHE_DIR", "off")
    assert table_cache.active_store() is None


def test_layout_readers_install_the_disk_store(monkeypatch):
    from types import SimpleNamespace

    from iabcli.layout.materials import actuator_for_type, library_material

    monkeypatch.setattr(table_cache, "_provider", None)  # restored after the test
    iab = SimpleNamespace(radius_m=0.0275, thickness_m=0.0025, ring_c4_pa=1.0e6)
    actuator_for_type(iab, library_material("dragon-skin-10"), full=True)  # solves nothing yet
    assert table_cache._provider is default_store


def test_builds_started_together_solve_a_table_once(tmp_path, solved):
    # two processes build the same table in an empty store at the same moment: the second
    # waits for the first one's lock and loads its entry (one solve, both tables identical)
    script = textwrap.dedent(
        f"""
        import sys, time
        import numpy as np
        from iabcli.cache.table_store import DiskTableStore
        from iabcli.mechanics import actuator
        from iabcli.mechanics.actuator import TabulatedActuator
        from iabcli.mechanics.energies import make_energy

        solved = DiskTableStore({str(solved[1])!r})
        (key,) = [p.stem for p in solved.folder.glob("*.npz")]
        arrays = solved.load(key)

        def slow_solve(*a, **k):  # a solve that takes long enough to overlap
            print("solved", flush=True)
            time.sleep(1.0)
            return arrays

        actuator._solve_table = slow_solve
        start = float(sys.argv[1])
        while time.time() < start:
            time.sleep(0.001)
        t = TabulatedActuator.build(
            make_energy("yeoh", {{"c10": 3.6e4, "c20": 250.0, "c30": 23.0}}),
            {A}, {H}, 1.0e6, store=DiskTableStore({str(tmp_path)!r}),
            n_pressure={SMALL["n_pressure"]}, n_standoff={SMALL["n_standoff"]},
        )
        print(repr(float(t.normal_force_n(5e4, 0.5 * float(t.apex_height_m(5e4))))))
        """
    )
    import time

    start = str(time.time() + 2.0)  # both past their imports
    procs = [
        subprocess.Popen([sys.executable, "-c", script, start], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=120)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert sum(o.count("solved") for o in outs) == 1  # one solve between them
    assert outs[0][-1] == outs[1][-1]  # the same table


def test_the_build_lock_is_exclusive_and_released_and_optional(tmp_path):
    import contextlib
    import fcntl
    import os

    from iabcli.mechanics.table_cache import MemoryTableStore, build_lock

    # a store without build_lock (and no store): builds do not wait
    assert isinstance(build_lock(MemoryTableStore(), "k"), contextlib.nullcontext)
    assert isinstance(build_lock(None, "k"), contextlib.nullcontext)
    store = DiskTableStore(tmp_path)

    def try_lock() -> bool:  # another open file description, as another process has
        fd = os.open(tmp_path / ".k.lock", os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            return False
        finally:
            os.close(fd)

    with build_lock(store, "k"):
        assert not try_lock()  # held: another builder waits
    assert try_lock()  # released at the end of the block
