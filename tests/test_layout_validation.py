"""Schema errors: every problem of a file, one located line each, and typos named."""

from __future__ import annotations

import pytest
from conftest import MECHANISMS

from iabcli.errors import InputError, InputErrors
from iabcli.layout import load_layout

BASE = (MECHANISMS / "paper-8iab.yaml").read_text()


def _line(text, marker):
    return text[: text.index(marker)].count("\n") + 1


def _errors(tmp_path, text):
    path = tmp_path / "l.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        load_layout(path)
    return path, exc.value


def test_misspelled_required_key_is_named_and_its_missing_error_dropped(tmp_path):
    text = BASE.replace("thickness: 2.5 mm", "thicknes: 2.5 mm", 1)
    path, err = _errors(tmp_path, text)
    assert err.lines() == [
        f"{path}:{_line(text, 'thicknes:')}: iab_types.dome-275.thicknes: unknown key; "
        f"did you mean thickness?"
    ]


def test_misspelled_optional_key_gets_a_suggestion_and_the_keys(tmp_path):
    text = BASE.replace("  friction: 0.5", "  frictoin: 0.5", 1)
    path, err = _errors(tmp_path, text)
    assert err.one_line() == (
        f"{path}:{_line(text, 'frictoin')}: contact.frictoin: unknown key; did you mean "
        f"friction? (expected one of: model, friction, torsional_friction)"
    )


def test_every_error_listed_in_file_order(tmp_path):
    text = BASE.replace("mass: 5 kg", "mass: -5 kg").replace("valve: 3\n", "valve: x\n")
    text = text.replace("max_rate: 10 psi/s", "max_rate: 0 psi/s")
    path, err = _errors(tmp_path, text)
    assert isinstance(err, InputErrors)
    assert [e.key for e in err.errors] == ["head.mass", "pressure.max_rate", "iabs[3].valve"]
    assert [e.line for e in err.errors] == sorted(e.line for e in err.errors)
    assert err.lines()[-1] == f"{path}: 3 errors"
    # as one line it is its first error
    assert err.one_line() == err.errors[0].one_line()


def test_cross_checks_are_all_listed(tmp_path):
    text = BASE.replace("valve: 1\n", "valve: 0\n").replace("id: chin-R", "id: chin-L")
    text = text.replace("material: dragon-skin-10", "material: unobtainium", 1)
    _path, err = _errors(tmp_path, text)
    keys = [e.key for e in err.errors]
    assert keys == ["iab_types.dome-275.material", "iabs[1].valve", "iabs[7].id"]


def test_many_errors_are_capped_with_a_count(tmp_path):
    text = BASE
    for v in range(8):
        text = text.replace(f"valve: {v}\n", f"valve: v{v}\n")
    text = text.replace("axis: [", "axis: [x, ")
    text = text.replace("mass: 5 kg", "mass: x").replace("friction: 0.5", "friction: x")
    text = text.replace("min: 3 psi", "min: x").replace("time_constant: 50 ms", "time_constant: x")
    _path, err = _errors(tmp_path, text)
    assert len(err.errors) == 20
    lines = err.lines()
    assert len(lines) == InputErrors.MAX_SHOWN + 1
    assert lines[-1].endswith(": 20 errors")
    text = text.replace("max_rate: 10 psi/s", "max_rate: x")
    _path, err = _errors(tmp_path, text)
    assert err.lines()[-1].endswith(": 21 errors (first 20 shown)")
    assert len(err.lines()) == 21
