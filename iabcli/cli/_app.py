"""The typer application and the few helpers every command shares.

Each command lives in a module of this package named for its concept (``check``, ``analyze``,
``inflate``, ``rig`` ...) and registers itself on :data:`app`. A command loads and validates its
input, makes one library call, and prints or writes the result. Errors the user can cause are
:class:`~iabcli.errors.InputError` and end as one line on stderr with exit code 2; every other
failure ends as one line too (see :class:`IabGroup`), never as a traceback. This module imports
no numerical library, so ``iab --help`` stays fast.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import typer
from typer.core import TyperGroup

try:  # recent typer vendors click as typer._click
    from typer._click.exceptions import ClickException, UsageError
except ImportError:  # pragma: no cover - older typer runs on click itself
    from click.exceptions import ClickException, UsageError  # type: ignore[assignment]

from ..errors import EXIT_RUNTIME, IabError, InputError
from ._failures import DEBUG_ENV, fail, one_line, printable, solver_failure, usage_error


class IabGroup(TyperGroup):
    """Top-level group: every error ends as one line on stderr with its exit code.

    - :class:`~iabcli.errors.IabError`: its line(s) (every problem of a bad file, one a line);
      exit 2 for bad input, 1 for runtime faults, 3 for rig faults;
    - a failure of a numerical library (cvxpy, numpy, scipy) or of our numerics
      (``RuntimeError``): ``iab: <what failed>: <message>``, exit 1;
    - anything else: ``iab: internal error: <type>: <message> (set IAB_DEBUG=1 for the
      traceback)``, exit 1; with ``IAB_DEBUG=1`` the exception propagates with its traceback;
    - a usage error: one line naming the command and pointing at its ``--help``, exit 2.
    """

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        ctx.meta["iab.args"] = list(args)
        try:
            return super().parse_args(ctx, args)
        except UsageError as exc:
            usage_error(exc, self, [])

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except (typer.Exit, typer.Abort):
            raise
        except UsageError as exc:
            usage_error(exc, self, ctx.meta.get("iab.args", []))
        except ClickException:
            raise
        except InputError as exc:
            fail("\n".join(map(printable, exc.lines())), exc.exit_code)
        except IabError as exc:
            fail("\n".join(f"iab: {printable(line)}" for line in exc.lines()), exc.exit_code)
        except Exception as exc:
            if os.environ.get(DEBUG_ENV):
                raise
            what = solver_failure(exc)
            detail = one_line(exc) or type(exc).__name__
            if what is not None:
                fail(f"iab: {what}: {detail}", EXIT_RUNTIME)
            if isinstance(exc, MemoryError):
                fail("iab: out of memory", EXIT_RUNTIME)
            fail(
                f"iab: internal error: {type(exc).__name__}: {detail} "
                f"(set {DEBUG_ENV}=1 for the traceback)",
                EXIT_RUNTIME,
            )


app = typer.Typer(
    cls=IabGroup,
    name="iab",
    help="Analysis, synthesis and safe control of in-parallel soft pneumatic head manipulators.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    # plain click help: stable text for docs/cli.md whatever the terminal
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def package_version() -> str:
    """The installed package's version (from its metadata)."""
    from .. import __version__

    return __version__


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"iab {package_version()}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False,
        "--version",
        callback=_print_version,
        is_eager=True,
        help="Print the version and exit.",
    ),
) -> None:
    """Analysis, synthesis and safe control of in-parallel soft pneumatic head manipulators."""


def _jsonable(obj: Any) -> Any:
    import numpy as np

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
    import numpy as np

    def clean(o: Any) -> Any:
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


def _maybe_number(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text
