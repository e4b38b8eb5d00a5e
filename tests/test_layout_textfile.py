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
