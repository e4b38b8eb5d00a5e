"""Shared test set-up: headless plotting, one actuator-table cache per run, bundled paths.

The suite runs on pytest-xdist workers by default (``addopts`` in pyproject.toml: ``-n auto
--dist loadfile``: whole files per worker, so a module's fixtures are computed once; ``auto`` is
one worker per core plus one, below); ``-n 0`` runs it in one process. Everything here must
hold in both cases.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

# One BLAS (OpenMP) thread per process, set before numpy is first imported (nothing imports it
# before this file, in the controller or in a worker): the suite already runs one process per
# core (pytest-xdist), and the library's matrices are small (6 to a few hundred rows), where
# extra BLAS threads only spin and take CPU from the other workers (about 12 % of the suite's
# CPU time on 2 cores). The `iab` subprocesses the tests start inherit it. A value the
# developer exported is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

# One fresh actuator-table cache for the whole run, shared by the pytest-xdist workers and the
# `iab` subprocesses the tests start (they inherit the environment): a table is solved once per
# run, never read from or written to a developer's own cache (even one named by an exported
# IAB_CACHE_DIR), and removed by the process that made the folder. The marker variable tells a
# worker that the controller already made the run's folder.
_RUN_CACHE_MARKER = "IAB_TEST_RUN_CACHE"
_inherited = os.environ.get(_RUN_CACHE_MARKER)
if not _inherited or os.environ.get("IAB_CACHE_DIR") != _inherited:
    _cache = tempfile.mkdtemp(prefix="iab-test-cache-")
    os.environ["IAB_CACHE_DIR"] = os.environ[_RUN_CACHE_MARKER] = _cache
    atexit.register(shutil.rmtree, _cache, True)


def _build_the_cli_command_once() -> None:
    """typer's ``CliRunner.invoke`` rebuilds the whole click command tree from the Typer app on
    every call (``typer.main.get_command``: every command's signature inspected and its string
    annotations evaluated): about 8 ms a call, some 640 calls a run (building it once took the
    suite from 186 s to 176 s of CPU on 2 cores, the garbage of the rebuilt trees included). The
    tree of ``iabcli.cli.app`` is the same on every call (its commands and callbacks never change
    in a run; a callback looks its module's names up when it runs, so monkeypatching still
    works), so each process builds it once. Any other app (test_hostile_cli builds its own) is
    built per call as before; a typer without this seam is left as it is."""
    import typer.testing

    build = getattr(typer.testing, "_get_command", None)
    if build is None:
        return
    from iabcli.cli import app

    built: dict[str, object] = {}

    def get_command(typer_app):  # type: ignore[no-untyped-def]
        if typer_app is not app:
            return build(typer_app)
        if "app" not in built:
            built["app"] = build(app)
        return built["app"]

    typer.testing._get_command = get_command


_build_the_cli_command_once()


@pytest.hookimpl(optionalhook=True)  # a pytest-xdist hook: unknown when xdist is not loaded
def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    """``-n auto``: one worker per usable core plus one. The rig and firmware tests spend
    about 40 s of a run waiting on real timers and subprocesses (watchdogs, link losses, signal
    delivery); the extra worker computes meanwhile. ``PYTEST_XDIST_AUTO_NUM_WORKERS`` still
    decides when set (pytest-xdist's own hook reads it)."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None  # pytest-xdist's own hook reads it
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return cores + 1


REPO = Path(__file__).resolve().parent.parent
MECHANISMS = REPO / "mechanisms"


@pytest.fixture
def repo() -> Path:
    return REPO


@pytest.fixture
def mechanisms() -> Path:
    return MECHANISMS
