"""The console examples in README.md and docs/ are what the commands print (scripts/make_doc_examples.py).

The fast examples are re-run here; ``.ci/run`` also checks the slow ones.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "make_doc_examples", ROOT / "scripts" / "make_doc_examples.py"
)
assert _spec is not None and _spec.loader is not None
docex = importlib.util.module_from_spec(_spec)
sys.modules["make_doc_examples"] = docex  # dataclasses look their module up there
_spec.loader.exec_module(docex)


def test_parse_spec_commands_and_options():
    ex = docex.parse_spec("iab a x ;; iab b | keep 1-3,7- | slow | mask \\d+ ms")
    assert ex.commands == ("iab a x", "iab b")
    assert ex.keep == "1-3,7-"
    assert ex.slow is True
    assert ex.mask == "\\d+ ms"


def test_select_marks_every_omitted_run():
    lines = [str(i) for i in range(1, 11)]
    assert docex.select(lines, "2-3,6-6,9-") == ["...", "2", "3", "...", "6", "...", "9", "10"]
    assert docex.select(lines, "1-2") == ["1", "2", "..."]
    assert docex.select(lines, None) == lines


def test_unknown_option_is_refused():
    with pytest.raises(SystemExit, match="unknown example option"):
        docex.parse_spec("iab x | kep 1-2")


def test_a_stale_block_is_detected_and_not_written(tmp_path, monkeypatch):
    doc = tmp_path / "doc.md"
    doc.write_text(
        "text\n<!-- example: iab --version -->\n```console\n$ iab --version\nwrong\n```\n"
        "<!-- /example -->\n",
        encoding="utf-8",
    )
    monkeypatch.setattr(docex, "ROOT", tmp_path)
    for name in docex.LINK_DIRS:
        (tmp_path / name).mkdir()
    before = doc.read_text(encoding="utf-8")
    stale = docex.process(doc, check=True, fast=False, cache_dir=tmp_path)
    assert stale == ["doc.md:2: iab --version"]
    assert doc.read_text(encoding="utf-8") == before


def test_every_fast_example_is_current(tmp_path):
    stale = []
    for name in docex.FILES:
        stale += docex.process(ROOT / name, check=True, fast=True, cache_dir=tmp_path)
    assert stale == [], "run: python scripts/make_doc_examples.py"
