"""Reading input files: missing, directory, non-UTF-8 (with the bad byte's line), BOM."""

import pytest

from iabcli.errors import InputError
from iabcli.layout.textfile import read_text_file


def test_text_bom_and_errors(tmp_path):
    f = tmp_path / "a.csv"
    f.write_bytes("\ufeffa,b\n1,2\n".encode("utf-8"))
    assert read_text_file(f, "a CSV") == "a,b\n1,2\n"
    with pytest.raises(InputError) as exc:
        read_text_file(tmp_path / "missing.csv", "a CSV")
    assert exc.value.one_line() == f"{tmp_path / 'missing.csv'}: file not found"
    with pytest.raises(InputError) as exc:
        read_text_file(tmp_path, "a CSV")
    assert exc.value.one_line() == f"{tmp_path}: is a folder, not a regular file (expected a CSV)"
    f.write_bytes(b"ok\nok\n\xff\xfe\n")
    with pytest.raises(InputError) as exc:
        read_text_file(f, "a CSV")
    assert exc.value.one_line() == f"{f}:3: not UTF-8 text (expected a CSV)"


def test_conventions_doc_states_the_code_bounds():
    """docs/conventions.md lists the size caps and YAML bounds the code enforces."""
    import re

    from conftest import REPO

    from iabcli.errors import InputErrors
    from iabcli.layout.textfile import SIZE_CAPS, InputKind
    from iabcli.layout.yamlsource import MAX_DEPTH, MAX_NODES

    doc = (REPO / "docs" / "conventions.md").read_text()
    table = dict(re.findall(r"^  \| ([A-Za-z ]+) \| (\d+) MiB \|$", doc, re.M))
    expected = {k.label: str(v >> 20) for k, v in SIZE_CAPS.items() if k != InputKind.TEXT}
    assert table == expected
    assert f"at most {MAX_NODES:,} values" in doc
    assert f"at most {MAX_DEPTH} levels" in doc
    assert f"at most {InputErrors.MAX_SHOWN}, then a count line" in doc
    # the work bounds
    from iabcli.cli._schedule_run import MAX_STEPS
    from iabcli.cli.synth import MAX_EVALUATIONS, MAX_WORKERS
    from iabcli.layout.candidates import MAX_SITES, MAX_SUBSETS
    from iabcli.layout.requirements import MAX_POSES
    from iabcli.layout.supports import MAX_SUPPORTS
    from iabcli.layout.validation import LAYOUT_NAME_MAX_CHARS, NAME_MAX_CHARS

    text = " ".join(doc.split())  # the paragraph's line breaks folded
    for phrase in (
        f"candidate sets at most {NAME_MAX_CHARS} characters",
        f"layout names at most {LAYOUT_NAME_MAX_CHARS}",
        f"at most {MAX_POSES} poses and {MAX_SUPPORTS} passive supports",
        f"at most {MAX_SITES} sites",
        f"at most {MAX_SUBSETS:,} subsets",
        f"at most {MAX_STEPS:,} steps",
        f"at most {MAX_WORKERS} workers",
        f"at most {MAX_EVALUATIONS:,}",
    ):
        assert phrase in text, phrase


def test_reader_refuses_what_is_not_a_regular_file(tmp_path):
    import os

    from iabcli.layout.textfile import InputKind, read_input_text

    fifo = tmp_path / "p.yaml"
    os.mkfifo(fifo)
    for path, what in (
        (fifo, "a named pipe (FIFO)"),
        (tmp_path, "a folder"),
        ("/dev/null", "a character device"),
    ):
        with pytest.raises(InputError) as exc:
            read_input_text(path, InputKind.LAYOUT)
        assert exc.value.one_line() == (
            f"{path}: is {what}, not a regular file (expected a layout)"
        )


def test_reader_caps_nul_and_boms(tmp_path):
    from iabcli.layout.textfile import SIZE_CAPS, InputKind, read_input_text

    big = tmp_path / "big.csv"
    with big.open("wb") as fh:
        fh.truncate(SIZE_CAPS[InputKind.TRAJECTORY] + 1)
    with pytest.raises(InputError) as exc:
        read_input_text(big, InputKind.TRAJECTORY)
    assert exc.value.one_line() == (
        f"{big}: file too large (got 64.0 MiB, expected at most 64.0 MiB for a trajectory)"
    )
    f = tmp_path / "f.csv"
    f.write_bytes(b"a\nb\x00\n")
    with pytest.raises(InputError) as exc:
        read_input_text(f, InputKind.SCHEDULE)
    assert exc.value.one_line() == (
        f"{f}:2: contains a NUL byte: a binary file, not text (expected a schedule)"
    )
    f.write_bytes("\ufeffa\n".encode())
    assert read_input_text(f, InputKind.SCHEDULE) == "a\n"
    f.write_bytes("a\n".encode("utf-16"))
    with pytest.raises(InputError) as exc:
        read_input_text(f, InputKind.SCHEDULE)
    assert exc.value.one_line() == (
        f"{f}:1: UTF-16 text is not supported (expected a schedule in UTF-8)"
    )
