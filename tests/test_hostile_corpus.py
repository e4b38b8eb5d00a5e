"""The hostile-input corpus (scripts/make_hostile_corpus.py): every case ends as the exact
one-line refusal (or the listed lines), with the file and key named, exit code 2, no traceback,
in bounded time and memory.

The corpus is generated into a temporary folder. Its cases run in-process (typer's CliRunner) in
one worker process under RLIMIT_AS = 1.5 GB and a per-case alarm (one worker: the cases take
about 5 s of CPU, less than a second worker's imports would add); a few cases also run as real
``iab`` processes with the same limits. The corpus runs once per test session (one test checks
every case and lists all failures), so it costs the same under pytest-xdist.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from dataclasses import asdict

import pytest
from conftest import REPO

SCRIPT = REPO / "scripts" / "make_hostile_corpus.py"
MEMORY_LIMIT = 1536 * (1 << 20)
WORKERS = 1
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
    # (with more workers, cases alternate between them so the slow ones are shared)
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


def _failures(case, res) -> list[str]:
    """What is wrong with one case's answer (empty: it answered as it must)."""
    if res["exception"] is not None:
        return [f"raised {res['exception']}"]
    bad = []
    if res["exit_code"] != case.exit_code:
        bad.append(f"exit {res['exit_code']}, expected {case.exit_code}")
    if "Traceback" in res["stderr"]:
        bad.append("traceback on stderr")
    if res["stdout"] != "":
        bad.append(f"partial output on stdout: {res['stdout'][:80]!r}")
    lines = res["stderr"].splitlines()
    if len(lines) != case.lines:
        bad.append(f"{len(lines)} stderr lines, expected {case.lines}: {lines[:3]}")
    if not lines:
        return bad
    if not re.match(case.first_line, lines[0]):
        bad.append(f"first line {lines[0]!r} does not match {case.first_line!r}")
    bad += [f"{text!r} not named in {lines[0]!r}" for text in case.contains if text not in lines[0]]
    if case.lines > 1 and not re.fullmatch(r".+: \d+ errors( \(first 20 shown\))?", lines[-1]):
        bad.append(f"no count line: {lines[-1]!r}")
    return bad


def test_every_case_is_refused_with_its_line(corpus_run):
    """One test for the whole corpus (run once, in two limited workers), every failure listed."""
    _root, cases, results = corpus_run
    assert len(cases) >= 150
    assert set(results) == set(cases)
    failures = {name: _failures(cases[name], results[name]) for name in cases}
    failures = {k: v for k, v in failures.items() if v}
    assert not failures, "\n".join(f"{k}: {'; '.join(v)}" for k, v in failures.items())
    slowest = max(r["seconds"] for r in results.values())
    assert slowest < CASE_TIMEOUT_S


# a FIFO (would block), an alias bomb (memory), a 20 MB file (size cap), through check: it reads
# every input through the commands' bounded reader and imports no solver (0.2 s a process); the
# commands' own paths run in the limited worker above
REAL = ["fifo-layout", "alias-bomb", "20MB-layout"]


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
