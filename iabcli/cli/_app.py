"""The typer application and the few helpers every command shares.

Each command lives in a module of this package named for its concept (``check``, ``analyze``,
``inflate``, ``rig`` ...) and registers itself on :data:`app`. A command loads and validates its
input, makes one library call, and prints or writes the result. Errors the user can cause are
:class:`~iabcli.errors.InputError` and end as one line on stderr with exit code 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import typer
from typer.core import TyperGroup

from ..errors import IabError, InputError


class IabGroup(TyperGroup):
    """Top-level group: turns every :class:`IabError` into one line on stderr and its exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except IabError as exc:
            typer.echo(
                f"iab: {exc.one_line()}" if not isinstance(exc, InputError) else exc.one_line(),
                err=True,
            )
            ctx.exit(exc.exit_code)


app = typer.Typer(
    cls=IabGroup,
    name="iab",
    help="Analysis, synthesis and safe control of in-parallel soft pneumatic head manipulators.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # plain click help: stable text for docs/cli.md whatever the terminal
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_json(obj: Any) -> str:
    """JSON text of ``obj`` (numpy arrays and scalars allowed); NaN/inf become ``null``."""

    def clean(o):
        if isinstance(o, float) and not np.isfinite(o):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        if isinstance(o, np.ndarray):
            return clean(o.tolist())
        if isinstance(o, np.floating):
            return clean(float(o))
        return o

    return json.dumps(clean(obj), indent=2, default=_jsonable, allow_nan=False)


def print_json(obj: Any) -> None:
    """Write ``obj`` as JSON on stdout and nothing else."""
    sys.stdout.write(to_json(obj) + "\n")


def option_quantity(value: str | None, kind: str, option: str) -> float | None:
    """Parse a command-line option that may carry units; errors name the option."""
    if value is None:
        return None
    from ..layout.units import parse_quantity

    try:
        return parse_quantity(_maybe_number(value), kind)
    except InputError as exc:
        raise exc.located(key=option) from None


def _maybe_number(text: str):
    try:
        return float(text)
    except ValueError:
        return text
