"""The report folder writer never deletes or replaces a file it did not write."""

from __future__ import annotations

import json
import os

import pytest

from iabcli.errors import InputError
from iabcli.fileio import atomic_write_text
from iabcli.report.writer import (
    MARKER,
    Report,
    Section,
    check_report_dir,
    is_report_dir,
    write_report,
)


def _report(extra: dict[str, bytes] | None = None, title: str = "T") -> Report:
    return Report(
        title=title,
        subtitle="s",
        sections=(Section("h", paragraphs=("p",)),),
        metrics_json='{"a": 1}',
        extra_files=extra or {},
    )


def test_new_folder_gets_report_and_marker(tmp_path):
    out = write_report(_report(), tmp_path / "r")
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([MARKER, "index.html", "metrics.json", "report.md"])
    stamp = json.loads((out / MARKER).read_text())
    assert stamp["tool"] == "iab"
    assert stamp["files"] == ["index.html", "metrics.json", "report.md"]
    assert is_report_dir(out)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp folder left


def test_empty_existing_folder_is_used(tmp_path):
    (tmp_path / "r").mkdir()
    write_report(_report(), tmp_path / "r")
    assert (tmp_path / "r" / "index.html").is_file()


def test_foreign_folder_refused_and_untouched(tmp_path):
    d = tmp_path / "mydocs"
    d.mkdir()
    (d / "thesis.txt").write_text("thesis")
    with pytest.raises(InputError) as exc:
        write_report(_report(), d)
    assert exc.value.one_line() == (
        f"{d}: folder exists and is not a report iab wrote (no {MARKER} marker); choose a new "
        f"or empty folder, or pass --force to add the report's files to it"
    )
    assert sorted(p.name for p in d.iterdir()) == ["thesis.txt"]


def test_force_adds_files_and_keeps_others(tmp_path):
    d = tmp_path / "mydocs"
    d.mkdir()
    (d / "thesis.txt").write_text("thesis")
    write_report(_report(), d, force=True)
    assert (d / "thesis.txt").read_text() == "thesis"
    assert (d / "index.html").is_file()
    # now a report folder: a second report replaces only what the first wrote
    write_report(_report(title="second"), d)
    assert (d / "thesis.txt").read_text() == "thesis"
    assert "second" in (d / "index.html").read_text()


def test_rewrite_removes_only_files_of_the_previous_report(tmp_path):
    d = tmp_path / "r"
    write_report(_report({"old.png": b"1", "keep/x.txt": b"2"}), d)
    (d / "notes.txt").write_text("mine")
    write_report(_report({"keep/x.txt": b"3"}), d)
    assert not (d / "old.png").exists()
    assert (d / "keep" / "x.txt").read_bytes() == b"3"
    assert (d / "notes.txt").read_text() == "mine"
    assert json.loads((d / MARKER).read_text())["files"] == [
        "index.html",
        "keep/x.txt",
        "metrics.json",
        "report.md",
    ]


def test_file_in_the_way_refused_even_with_force(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    for force in (False, True):
        with pytest.raises(InputError) as exc:
            write_report(_report(), f, force=force)
        assert exc.value.one_line() == (
            f"{f}: is a file, not a folder (expected a report folder to create; choose another "
            f"path)"
        )
    assert f.read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_fake_marker_is_not_trusted(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    (d / MARKER).write_text('{"tool": "other"}')
    (d / "x").write_text("x")
    with pytest.raises(InputError):
        check_report_dir(d)


def test_hostile_marker_is_not_trusted(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    (d / MARKER).write_text("[" * 100_000 + "]" * 100_000)
    (d / "x").write_text("x")
    with pytest.raises(InputError):
        check_report_dir(d)


def test_marker_cannot_delete_outside_the_folder(tmp_path):
    d = tmp_path / "r"
    write_report(_report(), d)
    victim = tmp_path / "victim.txt"
    victim.write_text("v")
    stamp = json.loads((d / MARKER).read_text())
    stamp["files"] += ["../victim.txt", str(victim)]
    (d / MARKER).write_text(json.dumps(stamp))
    write_report(_report(), d)
    assert victim.read_text() == "v"


def test_bad_report_file_names_are_a_programming_error(tmp_path):
    with pytest.raises(ValueError):
        write_report(_report({"../x": b""}), tmp_path / "r")


def test_atomic_write_refuses_a_folder_and_a_fifo(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError) as exc:
        atomic_write_text(tmp_path / "d", "x")
    assert exc.value.one_line() == (
        f"{tmp_path / 'd'}: is a folder, not a file (expected an output file path)"
    )
    fifo = tmp_path / "p"
    os.mkfifo(fifo)
    with pytest.raises(InputError) as exc:
        atomic_write_text(fifo, "x")
    assert "named pipe (FIFO)" in exc.value.one_line()
    atomic_write_text(tmp_path / "f.txt", "a")
    atomic_write_text(tmp_path / "f.txt", "b")
    assert (tmp_path / "f.txt").read_text() == "b"


def test_a_symlink_in_a_report_folder_is_refused_before_any_write(tmp_path):
    """Writing through the link would replace a file outside the folder; replacing the link
    would delete what iab did not make: refused, and no report file changes (all or nothing)."""
    out = tmp_path / "r"
    write_report(_report(title="first"), out)
    outside = tmp_path / "thesis.txt"
    outside.write_text("my thesis")
    (out / "report.md").unlink()
    (out / "report.md").symlink_to(outside)
    before = (out / "index.html").read_bytes()
    with pytest.raises(InputError, match=r"is a symbolic link where the report writes report\.md"):
        write_report(_report(title="second"), out)
    assert outside.read_text() == "my thesis"
    assert (out / "report.md").is_symlink()
    assert (out / "index.html").read_bytes() == before
