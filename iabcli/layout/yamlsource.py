"""YAML loading that remembers where every value came from.

:func:`load_yaml` returns plain Python data plus a :class:`SourceMap` from dotted key paths
(``iabs[2].axis``) to 1-based line numbers, so validation errors can name ``FILE:LINE``.
Duplicate mapping keys are refused (PyYAML silently keeps the last one). The file is read through
the bounded reader (:mod:`iabcli.layout.textfile`) and built from the parser's events without
recursion, with the number of values (aliases expanded) and the nesting depth bounded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError
from .textfile import InputKind, read_input_text


def key_path(parts: tuple[str | int, ...] | list[str | int]) -> str:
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


#: Bounds a file cannot drive the loader past: values after alias expansion, and nesting depth.
MAX_NODES = 100_000
MAX_DEPTH = 64

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


@dataclass
class _Frame:
    """A mapping or sequence being built."""

    value: dict[str, Any] | list[Any]
    parts: tuple[str | int, ...]
    line: int
    anchor: str | None
    nodes_at_start: int
    height: int = 1
    key: str | None = None
    merging: bool = False  # the pending value is a merge key's (``<<: *base``)
    merges: list[tuple[dict[str, Any], int]] = field(default_factory=list)


@dataclass(frozen=True)
class _Anchored:
    value: Any
    nodes: int
    height: int


class _Builder:
    """Plain data and line numbers from a YAML event stream, without recursion.

    PyYAML's composer and constructor recurse once per nesting level and expand aliases without
    limit; this builder keeps an explicit stack, counts every value including those an alias
    repeats (:data:`MAX_NODES`) and bounds the nesting depth (:data:`MAX_DEPTH`), so neither an
    alias bomb nor a deeply nested file can exhaust memory or the interpreter's stack.
    """

    def __init__(self, file: str):
        self.file = file
        self.lines: dict[str, int] = {}
        self.anchors: dict[str, _Anchored] = {}
        self.stack: list[_Frame] = []
        self.nodes = 0
        self.root: Any = None
        self.done = False
        self._resolver = yaml.resolver.Resolver()
        self._scalars = yaml.SafeLoader("")

    def _error(self, message: str, line: int | None) -> InputError:
        return InputError(message, file=self.file, line=line)

    def _count(self, n: int, line: int) -> None:
        self.nodes += n
        if self.nodes > MAX_NODES:
            raise self._error(
                f"too many values (more than {MAX_NODES:,} after expanding aliases; "
                f"expected a small hand-written file)",
                line,
            )

    def _child_parts(self, line: int) -> tuple[str | int, ...]:
        """Key path of the value about to be added to the innermost container."""
        if not self.stack:
            return ()
        top = self.stack[-1]
        if isinstance(top.value, list):
            return (*top.parts, len(top.value))
        if top.merging:
            return (*top.parts, "<<")
        assert top.key is not None
        return (*top.parts, top.key)

    def _add(self, value: Any, height: int, line: int) -> None:
        if self.done:
            raise self._error("expected a single YAML document", line)
        if not self.stack:
            self.root = value
            self.done = True
            return
        top = self.stack[-1]
        top.height = max(top.height, height + 1)
        if top.merging:
            self._merge_value(top, value, line)
        elif isinstance(top.value, list):
            top.value.append(value)
        else:
            assert top.key is not None
            top.value[top.key] = value
            top.key = None

    def _wants_key(self) -> bool:
        return (
            bool(self.stack)
            and isinstance(self.stack[-1].value, dict)
            and self.stack[-1].key is None
            and not self.stack[-1].merging
        )

    def _set_key(self, event: Any, line: int) -> None:
        top = self.stack[-1]
        if not isinstance(event, yaml.ScalarEvent):
            raise InputError(
                "mapping keys must be plain names",
                file=self.file,
                line=line,
                key=key_path(top.parts) or None,
            )
        key = event.value
        assert isinstance(top.value, dict)
        if key == "<<" and not event.style and event.implicit[0]:
            top.merging = True  # a YAML merge key (plain '<<'; a quoted '<<' is a plain key)
            return
        if key in top.value:
            raise InputError(
                f"duplicate key {key!r}", file=self.file, line=line, key=key_path((*top.parts, key))
            )
        top.key = key
        self.lines[key_path((*top.parts, key))] = line

    def _merge_value(self, top: _Frame, value: Any, line: int) -> None:
        """Keep the mapping(s) of ``<<: *base`` (or ``<<: [*a, *b]``) to merge when ``top`` closes."""
        top.merging = False
        sources = value if isinstance(value, list) else [value]
        if not sources or not all(isinstance(v, dict) for v in sources):
            raise InputError(
                "a merge key '<<' needs a mapping or a list of mappings (e.g. <<: *base)",
                file=self.file,
                line=line,
                key=key_path((*top.parts, "<<")),
            )
        top.merges.extend((v, line) for v in sources)

    def _open(self, event: Any, container: dict[str, Any] | list[Any], line: int) -> None:
        if event.tag not in (
            None,
            "!",
            yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
            yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG,
        ):
            raise self._error(f"invalid YAML value: unsupported tag {event.tag!r}", line)
        self._count(1, line)
        if len(self.stack) >= MAX_DEPTH:
            raise self._error(f"nested too deeply (more than {MAX_DEPTH} levels)", line)
        parts = self._child_parts(line)
        self.lines.setdefault(key_path(parts), line)
        self.stack.append(_Frame(container, parts, line, event.anchor, self.nodes - 1))

    def _close(self, line: int) -> None:
        frame = self.stack.pop()
        if frame.merging:  # '<<' with no value
            raise InputError(
                "a merge key '<<' needs a mapping (e.g. <<: *base)",
                file=self.file,
                line=line,
                key=key_path((*frame.parts, "<<")),
            )
        if frame.merges:
            # YAML merge: the mapping's own keys win, then earlier merged mappings over later ones
            assert isinstance(frame.value, dict)
            for source, at in frame.merges:
                for k, v in source.items():
                    if k not in frame.value:
                        frame.value[k] = v
                        self.lines.setdefault(key_path((*frame.parts, k)), at)
        if frame.anchor is not None:
            self.anchors[frame.anchor] = _Anchored(
                frame.value, self.nodes - frame.nodes_at_start, frame.height
            )
        self._add(frame.value, frame.height, frame.line)

    def _scalar(self, event: Any, line: int) -> None:
        self._count(1, line)
        self.lines.setdefault(key_path(self._child_parts(line)), line)
        tag = event.tag
        if tag is None or tag == "!":
            tag = self._resolver.resolve(yaml.ScalarNode, event.value, event.implicit)
        node = yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark, event.style)
        try:
            value = self._scalars.construct_object(node, deep=True)
        except yaml.constructor.ConstructorError as exc:
            raise self._error(f"invalid YAML value: {exc.problem}", line) from None
        except ValueError as exc:  # an impossible timestamp, an integer of 5000 digits
            raise self._error(f"invalid YAML value: {str(exc).split(';')[0]}", line) from None
        if event.anchor is not None:
            self.anchors[event.anchor] = _Anchored(value, 1, 0)
        self._add(value, 0, line)

    def _alias(self, event: Any, line: int) -> None:
        target = self.anchors.get(event.anchor)
        if target is None:
            raise self._error(f"invalid YAML: found undefined alias {event.anchor!r}", line)
        self._count(target.nodes, line)
        if len(self.stack) + target.height > MAX_DEPTH:
            raise self._error(f"nested too deeply (more than {MAX_DEPTH} levels)", line)
        self.lines.setdefault(key_path(self._child_parts(line)), line)
        self._add(target.value, target.height, line)

    def feed(self, event: Any) -> None:
        line = event.start_mark.line + 1 if event.start_mark is not None else 1
        if isinstance(
            event,
            (
                yaml.StreamStartEvent,
                yaml.StreamEndEvent,
                yaml.DocumentStartEvent,
                yaml.DocumentEndEvent,
            ),
        ):
            if isinstance(event, yaml.DocumentStartEvent) and self.done:
                raise self._error("expected a single YAML document", line)
            return
        if isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            self._close(line)
            return
        if self._wants_key():
            self._set_key(event, line)
            return
        if isinstance(event, yaml.ScalarEvent):
            self._scalar(event, line)
        elif isinstance(event, yaml.AliasEvent):
            self._alias(event, line)
        elif isinstance(event, yaml.MappingStartEvent):
            self._open(event, {}, line)
        elif isinstance(event, yaml.SequenceStartEvent):
            self._open(event, [], line)


def _build(text: str, file: str) -> tuple[Any, dict[str, int]]:
    builder = _Builder(file)
    loader = _Loader(text)
    try:
        while loader.check_event():
            builder.feed(loader.get_event())
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        what = (exc.problem or exc.context or "syntax error").strip()
        raise InputError(f"invalid YAML: {what}", file=file, line=line) from None
    except yaml.YAMLError as exc:
        raise InputError(f"invalid YAML: {str(exc).splitlines()[0]}", file=file) from None
    finally:
        loader.dispose()
    return builder.root, builder.lines


def load_yaml(
    path: str | Path, *, text: str | None = None, kind: InputKind = InputKind.LAYOUT
) -> tuple[dict[str, Any], SourceMap]:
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
        text = read_input_text(path, kind)
    data, lines = _build(text, file)
    if data is None:
        raise InputError("empty document (expected a YAML mapping)", file=file, line=1)
    if not isinstance(data, dict):
        raise InputError(
            f"expected a YAML mapping at the top level, got {type(data).__name__}",
            file=file,
            line=1,
        )
    if kind in (InputKind.LAYOUT, InputKind.CANDIDATES):
        from .kinds import expect_kind, sniff_yaml

        expect_kind(sniff_yaml(data), kind, file)
    return data, SourceMap(file=file, lines=lines)
