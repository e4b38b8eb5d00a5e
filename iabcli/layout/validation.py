"""Turn pydantic validation errors into one ``FILE:LINE: key.path: message`` line."""

from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from ..errors import InputError
from .yamlsource import SourceMap, key_path


def _unwrap(annotation):
    """Model class inside Optional / list / dict annotations, or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _unwrap(arg)
        if found is not None:
            return found
    return None


def _model_at(root: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    model = root
    for part in loc:
        if isinstance(part, int) or model is None:
            continue
        field = None
        for name, info in model.model_fields.items():
            if part in (name, info.alias):
                field = info
                break
        if field is None:
            # a dict key (e.g. a material name): stay on the dict's value model
            continue
        model = _unwrap(field.annotation)
    return model


def _allowed_keys(model: type[BaseModel]) -> list[str]:
    return [info.alias or name for name, info in model.model_fields.items()]


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _message(err: dict, root: type[BaseModel]) -> str:
    kind = err["type"]
    loc = tuple(err["loc"])
    got = err.get("input")
    if kind == "extra_forbidden":
        parent = _model_at(root, loc[:-1])
        allowed = ", ".join(_allowed_keys(parent)) if parent else "?"
        return f"unknown key (expected one of: {allowed})"
    if kind == "missing":
        return "missing required key"
    if kind == "value_error":
        exc = err.get("ctx", {}).get("error")
        return str(exc) if exc is not None else err["msg"]
    if kind == "literal_error":
        expected = err.get("ctx", {}).get("expected", "")
        return f"unknown value (got {_short(got)}, expected {expected})"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected a whole number, got {_short(got)}"
    if kind in ("float_type", "float_parsing"):
        return f"expected a number, got {_short(got)}"
    if kind in ("string_type",):
        return f"expected a string, got {_short(got)}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false, got {_short(got)}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping, got {_short(got)}"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list, got {_short(got)}"
    if kind == "too_short":
        ctx = err.get("ctx", {})
        return f"too few items (got {ctx.get('actual_length')}, expected at least {ctx.get('min_length')})"
    if kind == "too_long":
        ctx = err.get("ctx", {})
        return f"too many items (got {ctx.get('actual_length')}, expected at most {ctx.get('max_length')})"
    if kind == "string_pattern_mismatch":
        return (
            f"invalid name (got {_short(got)}, expected letters, digits and _ . + - "
            f"starting with a letter or digit)"
        )
    if kind in ("greater_than_equal", "less_than_equal", "greater_than", "less_than"):
        ctx = err.get("ctx", {})
        bound = {
            "greater_than_equal": ">=",
            "less_than_equal": "<=",
            "greater_than": ">",
            "less_than": "<",
        }[kind]
        limit = next(iter(ctx.values()), "?")
        return f"out of range (got {_short(got)}, expected {bound} {limit})"
    return f"{err['msg']} (got {_short(got)})"


def validate_model(model: type[BaseModel], data: dict, source: SourceMap):
    """Validate ``data`` against ``model``; the first error (by line) becomes an InputError."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        located = []
        for err in errors:
            # union branches add tags such as 'function-before[...]' to the location
            loc = tuple(p for p in err["loc"] if isinstance(p, int) or "[" not in str(p))
            err = {**err, "loc": loc}
            path = key_path(loc)
            located.append((source.line_of(path) or 0, path, err))
        line, path, err = min(located, key=lambda t: (t[0], t[1]))
        raise InputError(
            _message(err, model), file=source.file, line=line or None, key=path or None
        ) from None
