"""Turn pydantic validation errors into one ``FILE:LINE: key.path: message`` line."""

from __future__ import annotations

import difflib
import typing
from typing import Any, Protocol, TypeVar

from pydantic import BaseModel, ValidationError

from ..errors import InputError, InputErrors
from .yamlsource import key_path

#: Names and ids (layouts, IABs, supports, poses, sites): they become CSV columns, report labels
#: and file names, so they are short and plain.
NAME_MAX_CHARS = 64
NAME_PATTERN = rf"^[A-Za-z0-9][A-Za-z0-9_.+-]{{0,{NAME_MAX_CHARS - 1}}}$"

__all__ = ["NAME_MAX_CHARS", "NAME_PATTERN", "validate_model", "validation_errors"]

M = TypeVar("M", bound=BaseModel)


class Locator(Protocol):
    """Where keys are in a file: a :class:`~iabcli.layout.yamlsource.SourceMap` or a view of one."""

    @property
    def file(self) -> str: ...

    def line_of(self, path: str) -> int | None: ...


def _unwrap(annotation: Any) -> type[BaseModel] | None:
    """Model class inside Optional / list / dict annotations, or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _unwrap(arg)
        if found is not None:
            return found
    return None


def _model_at(root: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    model: type[BaseModel] | None = root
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


def _message(err: dict[str, Any], root: type[BaseModel]) -> str:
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
            f"invalid name (got {_short(got)}, expected at most {NAME_MAX_CHARS} letters, digits and _ . + - "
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


def _locate(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for err in errors:
        # union branches add tags such as 'function-before[...]' to the location
        loc = tuple(p for p in err["loc"] if isinstance(p, int) or "[" not in str(p))
        out.append({**err, "loc": loc})
    return out


def _typo_messages(errors: list[dict[str, Any]], root: type[BaseModel]) -> dict[int, str | None]:
    """Messages for unknown keys that look like typos, by error index (``None``: drop the error).

    An unknown key close to a missing required key beside it is named as its likely misspelling
    and the missing-key error is dropped; otherwise an unknown key close to an allowed key gets a
    suggestion.
    """
    missing: dict[tuple[Any, ...], dict[str, int]] = {}
    for i, err in enumerate(errors):
        if err["type"] == "missing" and err["loc"]:
            missing.setdefault(err["loc"][:-1], {})[str(err["loc"][-1])] = i
    out: dict[int, str | None] = {}
    for i, err in enumerate(errors):
        if err["type"] != "extra_forbidden" or not err["loc"]:
            continue
        parent, key = err["loc"][:-1], str(err["loc"][-1])
        candidates = missing.get(parent, {})
        close = difflib.get_close_matches(key, list(candidates), n=1, cutoff=0.6)
        if close:
            out[i] = f"unknown key; did you mean {close[0]}?"
            out[candidates.pop(close[0])] = None
            continue
        model = _model_at(root, parent)
        allowed = _allowed_keys(model) if model else []
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.75)
        if close:
            out[i] = (
                f"unknown key; did you mean {close[0]}? (expected one of: {', '.join(allowed)})"
            )
    return out


def validation_errors(
    exc: ValidationError, model: type[BaseModel], source: Locator
) -> list[InputError]:
    """Every problem pydantic found, as located one-line errors in file order."""
    errors = _locate([dict(e) for e in exc.errors(include_url=False)])
    typos = _typo_messages(errors, model)
    located: dict[tuple[int, str, str], InputError] = {}
    for i, err in enumerate(errors):
        if i in typos and typos[i] is None:
            continue
        message = typos.get(i) or _message(err, model)
        path = key_path(err["loc"])
        line = source.line_of(path)
        located.setdefault(
            (line or 0, path, message),
            InputError(message, file=source.file, line=line or None, key=path or None),
        )
    return [located[k] for k in sorted(located)]


def validate_model(model: type[M], data: Any, source: Locator) -> M:
    """Validate ``data`` against ``model``.

    Raises
    ------
    InputError
        Every problem, in file order (an :class:`~iabcli.errors.InputErrors` when there are
        several), each as ``FILE:LINE: key.path: message``.
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise InputErrors.of(validation_errors(exc, model, source)) from None
