"""The hostile-input corpus (scripts/make_hostile_corpus.py): every case ends as the exact
one-line refusal (or the listed lines), with the file and key named, exit code 2, no traceback,
in bounded time and memory.

The corpus is generated into a temporary folder. Its cases run in two worker processes (in
parallel), each under RLIMIT_AS = 1.5 GB and a per-case alarm; a few cases also run as real
``iab`` processes with the same limits.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
import tempfile
from dataclasses import asdict

import pytest
from conftest import REPO

SCRIPT = REPO / "scripts" / "make_hostile_corpus.py"
MEMORY_LIMIT = 1536 * (1 << 20)
WORKERS = 2
CASE_TIMEOUT_S = 30.0


def _load_script():
    spec = importlib.util.spec_from_file_location("make_hostile_corpus", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_hostile_corpus"] = mod
    spec.loader.exec_module(mod)
    return mod


corpus = _load_script()


# runs ``iab ARGS`` under the memory limit (set in the child itself: no preexec_fn)
IAB_LIMITED = (
    "import resource, sys; "
    f"resource.setrlimit(resource.RLIMIT_AS, ({MEMORY_LIMIT}, {MEMORY_LIMIT})); "
    "from iabcli.cli import main; sys.argv[0] = 'iab'; main()"
)


def _env():
    env = dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("IAB_DEBUG", None)
    return env


@pytest.fixture(scope="module")
def corpus_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    cases = corpus.make_corpus(root)
    manifest = root / "manifest.json"
    manifest.write_text(json.dumps({"root": str(root), "cases": [asdict(c) for c in cases]}))
    # alternate cases between workers so the slow ones (analyze imports) are shared
    procs = []
    for w in range(WORKERS):
        only = ",".join(str(i) for i in range(w, len(cases), WORKERS))
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    str(SCRIPT),
                    "--run",
                    str(manifest),
                    "--only",
                    only,
                    "--timeout",
                    str(CASE_TIMEOUT_S),
                    "--max-memory-mb",
                    str(MEMORY_LIMIT >> 20),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=_env(),
                cwd=root,
            )
        )
    results = {}
    for p in procs:
        out, err = p.communicate(timeout=240)
        assert p.returncode == 0, err[-2000:]
        doc = json.loads(out)
        assert doc["max_rss_kb"] * 1024 < MEMORY_LIMIT
        for r in doc["results"]:
            results[r["name"]] = r
    return root, {c.name: c for c in cases}, results


def _case_names() -> list[str]:
    with tempfile.TemporaryDirectory() as d:
        return [c.name for c in corpus.make_corpus(d)]


NAMES = _case_names()


def test_corpus_is_large_enough():
    assert len(NAMES) >= 60


@pytest.mark.parametrize("name", NAMES)
def test_hostile_case(corpus_run, name):
    _root, cases, results = corpus_run
    case, res = cases[name], results[name]
    assert res["exception"] is None, res["exception"]
    assert res["exit_code"] == case.exit_code, res
    assert "Traceback" not in res["stderr"]
    lines = res["stderr"].splitlines()
    assert len(lines) == case.lines, lines
    assert re.match(case.first_line, lines[0]), (case.first_line, lines[0])
    for text in case.contains:
        assert text in lines[0], (text, lines[0])
    if case.lines > 1:
        assert re.fullmatch(r".+: \d+ errors( \(first 20 shown\))?", lines[-1]), lines[-1]
    assert res["stdout"] == ""  # no partial output


REAL = ["fifo-layout", "dev-zero-analyze", "alias-bomb-analyze", "20MB-layout-analyze"]


def test_real_processes(corpus_run):
    """A few cases as real ``iab`` processes: exit code, one line, no traceback, bounded."""
    root, cases, _ = corpus_run
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-c", IAB_LIMITED, *cases[name].resolved(root)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
        )
        for name in REAL
    }
    for name, p in procs.items():
        out, err = p.communicate(timeout=60)
        assert p.returncode == 2, (name, err)
        assert out == ""
        assert len(err.splitlines()) == 1, err
        assert re.match(cases[name].first_line, err), (name, err)
