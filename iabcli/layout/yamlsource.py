"""YAML loading that remembers where every value came from.

:func:`load_yaml` returns plain Python data plus a :class:`SourceMap` from dotted key paths
(``iabs[2].axis``) to 1-based line numbers, so validation errors can name ``FILE:LINE``.
Duplicate mapping keys are refused (PyYAML silently keeps the last one).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..errors import InputError
from .textfile import read_text_file


def key_path(parts) -> str:
    """``("iabs", 2, "axis")`` -> ``"iabs[2].axis"``."""
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


@dataclass(frozen=True)
class SourceMap:
    """Line numbers of the keys and values of a YAML document."""

    file: str
    lines: dict[str, int] = field(default_factory=dict)

    def line_of(self, path: str) -> int | None:
        """Line of ``path``, or of its nearest enclosing key when the path itself is absent."""
        while True:
            if path in self.lines:
                return self.lines[path]
            if not path:
                return self.lines.get("", 1)
            cut = max(path.rfind("."), path.rfind("["))
            path = path[:cut] if cut > 0 else ""

    def error(self, path: str, message: str) -> InputError:
        return InputError(message, file=self.file, line=self.line_of(path), key=path or None)


def _construct(node, parts, lines: dict[str, int], file: str):
    lines.setdefault(key_path(parts), node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        out = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise InputError(
                    "mapping keys must be plain names",
                    file=file,
                    line=knode.start_mark.line + 1,
                    key=key_path(parts) or None,
                )
            key = knode.value
            if key in out:
                raise InputError(
                    f"duplicate key {key!r}",
                    file=file,
                    line=knode.start_mark.line + 1,
                    key=key_path([*parts, key]),
                )
            lines[key_path([*parts, key])] = knode.start_mark.line + 1
            out[key] = _construct(vnode, [*parts, key], lines, file)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_construct(v, [*parts, i], lines, file) for i, v in enumerate(node.value)]
    # Scalars: let PyYAML's resolver decide int/float/bool/null/str.
    return _scalar(node)


_loader_for_scalars = None


def _scalar(node: yaml.ScalarNode):
    global _loader_for_scalars
    if _loader_for_scalars is None:
        _loader_for_scalars = yaml.SafeLoader("")
    return _loader_for_scalars.construct_object(node, deep=True)


def load_yaml(path: str | Path, *, text: str | None = None):
    """Parse one YAML document.

    Returns
    -------
    data, SourceMap
        The document as plain dicts/lists/scalars and the line of every key path.

    Raises
    ------
    InputError
        Unreadable file, YAML syntax error (with its line), duplicate key, or an empty document.
    """
    file = str(path)
    if text is None:
        text = read_text_file(path, "a YAML file")
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        what = (exc.problem or exc.context or "syntax error").strip()
        raise InputError(f"invalid YAML: {what}", file=file, line=line) from None
    except yaml.YAMLError as exc:
        raise InputError(f"invalid YAML: {exc}", file=file) from None
    if node is None:
        raise InputError("empty document (expected a YAML mapping)", file=file, line=1)
    lines: dict[str, int] = {}
    try:
        data = _construct(node, [], lines, file)
    except yaml.constructor.ConstructorError as exc:
        mark = exc.problem_mark
        raise InputError(
            f"invalid YAML value: {exc.problem}", file=file, line=mark.line + 1 if mark else None
        ) from None
    if not isinstance(data, dict):
        raise InputError(
            f"expected a YAML mapping at the top level, got {type(data).__name__}",
            file=file,
            line=1,
        )
    return data, SourceMap(file=file, lines=lines)
