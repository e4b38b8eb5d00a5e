"""YAML with line numbers, built from the parser's events with values and depth bounded."""

from __future__ import annotations

import pytest

from iabcli.errors import InputError
from iabcli.layout.yamlsource import MAX_DEPTH, MAX_NODES, load_yaml


def _load(tmp_path, text):
    path = tmp_path / "f.yaml"
    path.write_text(text)
    return path, load_yaml(path)


def test_data_and_lines(tmp_path):
    _, (data, src) = _load(tmp_path, "a: 1\nb:\n  - x: 2.5\n    y: [1, 2]\n  - z\nc: '3'\n")
    assert data == {"a": 1, "b": [{"x": 2.5, "y": [1, 2]}, "z"], "c": "3"}
    assert src.line_of("a") == 1
    assert src.line_of("b[0].x") == 3
    assert src.line_of("b[0].y[1]") == 4
    assert src.line_of("b[1]") == 5
    assert src.line_of("b[0].missing") == 3  # nearest enclosing key


def test_small_aliases_are_expanded(tmp_path):
    _, (data, _src) = _load(tmp_path, "a: &v [1, 2]\nb: *v\nc: &s 7\nd: *s\n")
    assert data == {"a": [1, 2], "b": [1, 2], "c": 7, "d": 7}


def test_alias_bomb_refused_where_it_crosses_the_bound(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 8)]
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as exc:
        load_yaml(path)
    # 10 + 100 + 1000 + 10,000 values fit; line 5 (a4, 100,000 more) crosses the bound
    assert exc.value.line == 5
    assert exc.value.message.startswith(f"too many values (more than {MAX_NODES:,}")


def test_depth_bounded_in_block_and_through_aliases(tmp_path):
    deep = "".join(" " * i + f"k{i}:\n" for i in range(MAX_DEPTH + 5)) + " " * 70 + "v\n"
    path = tmp_path / "deep.yaml"
    path.write_text(deep)
    with pytest.raises(InputError) as exc:
        load_yaml(path)
    assert exc.value.message == f"nested too deeply (more than {MAX_DEPTH} levels)"
    assert exc.value.line == MAX_DEPTH + 1
    ok = "a: " + "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1) + "\n"
    _load(tmp_path, ok)
    half = MAX_DEPTH // 2 + 1
    via_alias = f"a: &a {'[' * half}1{']' * half}\nb: {'[' * half}*a{']' * half}\n"
    path.write_text(via_alias)
    with pytest.raises(InputError) as exc:
        load_yaml(path)
    assert exc.value.line == 2 and "nested too deeply" in exc.value.message


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("a: 1\na: 2\n", 2, "duplicate key 'a'"),
        ("a: 1\n---\nb: 2\n", 2, "expected a single YAML document"),
        ("a: !!python/object:os.system x\n", 1, "invalid YAML value"),
        ("a: !!set {x}\n", 1, "invalid YAML value: unsupported tag"),
        ("? [1, 2]\n: x\n", 1, "mapping keys must be plain names"),
        ("a: *nope\n", 1, "invalid YAML"),
        ("- 1\n", 1, "expected a YAML mapping at the top level, got list"),
        ("", 1, "empty document"),
        ("a: [1,\n", None, "invalid YAML"),
    ],
)
def test_refusals(tmp_path, text, line, message):
    path = tmp_path / "f.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        load_yaml(path)
    assert message in exc.value.message
    if line is not None:
        assert exc.value.line == line


def test_merge_keys_follow_yaml(tmp_path):
    """``<<: *base`` merges the mapping; the mapping's own keys win, earlier merges over later
    ones; a quoted '<<' is a plain key; merged keys get the line of their '<<'."""
    text = (
        "a: &base {p: 1, q: 2}\n"
        "b:\n  <<: *base\n  q: 3\n"
        "c:\n  <<: [*base, {q: 9, r: 4}]\n"
        "d: {'<<': 5}\n"
    )
    _, (data, src) = _load(tmp_path, text)
    assert data["b"] == {"p": 1, "q": 3}
    assert data["c"] == {"p": 1, "q": 2, "r": 4}
    assert data["d"] == {"<<": 5}
    assert src.line_of("b.p") == 3 and src.line_of("b.q") == 4
    assert src.line_of("c.r") == 6


def test_merge_bomb_is_bounded(tmp_path):
    lines = ["b0: &b0 {k0: [x, x, x, x, x, x, x, x, x]}"]
    lines += [
        f"b{i}: &b{i} {{<<: *b{i - 1}, k{i}: [" + ", ".join([f"*b{i - 1}"] * 9) + "]}"
        for i in range(1, 10)
    ]
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="too many values"):
        load_yaml(path)


@pytest.mark.parametrize(
    "text", ["a:\n  <<: 5\n", "a:\n  <<:\n", "x: &x [1]\na:\n  <<: *x\n", "a: {<<: [1, 2]}\n"]
)
def test_merge_of_a_non_mapping_is_refused(tmp_path, text):
    path = tmp_path / "f.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=r"a\.<<: a merge key '<<' needs a mapping"):
        load_yaml(path)
