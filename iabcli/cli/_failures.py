"""How a failure of a command becomes one line on stderr (used by :class:`._app.IabGroup`).

Imports no numerical library: a library's exception types are looked up in ``sys.modules``.
"""

from __future__ import annotations

import re
import sys
from typing import Any, NoReturn

import typer

try:  # recent typer vendors click as typer._click
    from typer._click.exceptions import UsageError
except ImportError:  # pragma: no cover - older typer runs on click itself
    from click.exceptions import UsageError  # type: ignore[assignment]

from ..errors import EXIT_INPUT

__all__ = ["DEBUG_ENV", "fail", "one_line", "printable", "solver_failure", "usage_error"]

DEBUG_ENV = "IAB_DEBUG"
_MAX_MESSAGE = 300


# control characters (a newline or an escape sequence in a file name) and Unicode line breaks
_CONTROL = re.compile("[\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]")


def printable(line: str) -> str:
    """``line`` with control characters escaped (``\\n``, ``\\x1b``): a file named with a
    newline or a terminal escape still gives one plain line."""
    return _CONTROL.sub(lambda m: repr(m.group())[1:-1], line)


def one_line(text: object) -> str:
    """``text`` on one line, shortened: messages from libraries may span many."""
    line = " ".join(str(text).split())
    return line if len(line) <= _MAX_MESSAGE else line[: _MAX_MESSAGE - 3] + "..."


def solver_failure(exc: BaseException) -> str | None:
    """What failed, for exceptions of the numerical libraries and our numerics; else ``None``.

    Modules are looked up in ``sys.modules`` rather than imported: an exception of a library
    that was never imported cannot be one of its exceptions, and ``iab --help`` stays fast.
    """
    cvxpy_error = getattr(sys.modules.get("cvxpy.error"), "SolverError", None)
    if cvxpy_error is not None and isinstance(exc, cvxpy_error):
        return "the convex solver failed"
    np_linalg = sys.modules.get("numpy.linalg")
    if np_linalg is not None and isinstance(exc, np_linalg.LinAlgError):
        return "a linear-algebra step failed"
    sp_arpack = sys.modules.get("scipy.sparse.linalg")
    arpack_error = getattr(sp_arpack, "ArpackNoConvergence", None)
    if arpack_error is not None and isinstance(exc, arpack_error):
        return "an eigenvalue solver did not converge"
    if isinstance(exc, RecursionError | NotImplementedError):
        return None
    module = type(exc).__module__ or ""
    if module.split(".")[0] in ("scipy", "cvxpy", "numpy", "osqp", "ecos", "clarabel", "scs"):
        return "a numerical solver failed"
    if isinstance(exc, RuntimeError | ArithmeticError):
        return "a numerical step failed"
    return None


def fail(message: str, code: int) -> NoReturn:
    typer.echo(message, err=True)
    raise typer.Exit(code)


def _command_path(root: Any, args: list[str]) -> str:
    """``iab inflate membrane`` from the words of a command line that name (sub)commands."""
    words, cmd = [root.name or "iab"], root
    for arg in args:
        sub = getattr(cmd, "commands", {}).get(arg)
        if sub is None:
            break
        words.append(arg)
        cmd = sub
    return " ".join(words)


def usage_error(exc: UsageError, root: Any = None, args: list[str] | None = None) -> NoReturn:
    """A usage error as one line and a pointer to ``--help`` (click prints usage text).

    A group called without a command shows its help, as click does (not an error line).
    """
    if type(exc).__name__ == "NoArgsIsHelpError":
        raise exc
    if exc.ctx is not None:
        path = exc.ctx.command_path
    elif root is not None:  # some parser errors carry no context: find it from the words
        path = _command_path(root, args or [])
    else:
        path = "iab"
    fail(f"{path}: {one_line(exc.format_message())} (see '{path} --help')", EXIT_INPUT)
