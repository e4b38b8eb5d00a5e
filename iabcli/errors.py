"""Errors that cross the boundary between the library and the command line.

Every error a user can cause by bad input is an :class:`InputError`; it renders as the one line
``FILE:LINE: key.path: what is wrong (got X, expected Y)`` and the CLI exits with code 2.
Runtime faults (a solver failure, a lost rig) are :class:`RuntimeFault` (exit 1) and
:class:`RigFault` (exit 3, raised only after the rig has been vented). The numeric core raises
:class:`DomainError` (no location); the boundary attaches file, line and key. Every class here
derives from :class:`IabError`, which the CLI turns into its line(s) and exit code.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "EXIT_INPUT",
    "EXIT_OK",
    "EXIT_RIG_FAULT",
    "EXIT_RUNTIME",
    "DomainError",
    "IabError",
    "InputError",
    "InputErrors",
    "RigError",
    "RigFault",
    "RuntimeFault",
    "raise_all",
    "sorted_errors",
]

EXIT_OK = 0
EXIT_RUNTIME = 1
EXIT_INPUT = 2
EXIT_RIG_FAULT = 3


class IabError(Exception):
    """Base of every error ``iab`` reports without a traceback."""

    exit_code = EXIT_RUNTIME

    def one_line(self) -> str:
        return str(self)

    def lines(self) -> list[str]:
        """What the CLI prints: one line, or one per problem for :class:`InputErrors`."""
        return [self.one_line()]


class InputError(IabError, ValueError):
    """Bad input: a file, a key, a value or an option the user supplied.

    Parameters
    ----------
    message
        What is wrong, ideally ``"... (got X, expected Y)"``.
    file
        The file the value came from, or ``None`` for a command-line option.
    line
        1-based line in ``file``, or ``None`` when unknown.
    key
        Dotted key path (``iabs[3].axis``) or option name (``--pressure``).
    """

    exit_code = EXIT_INPUT

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        key: str | None = None,
    ):
        self.message = message
        self.file = file
        self.line = line
        self.key = key
        super().__init__(self.one_line())

    def one_line(self) -> str:
        parts = []
        if self.file is not None:
            parts.append(f"{self.file}:{self.line}" if self.line is not None else str(self.file))
        if self.key:
            parts.append(self.key)
        parts.append(self.message)
        return ": ".join(parts)

    def located(
        self, *, file: str | None = None, line: int | None = None, key: str | None = None
    ) -> InputError:
        """A copy with missing location fields filled in (existing ones win)."""
        return InputError(
            self.message,
            file=self.file or file,
            line=self.line if self.line is not None else line,
            key=self.key or key,
        )


class InputErrors(InputError):
    """Several problems of one input, reported together, one line each.

    Behaves as its first error (``one_line``, ``file``, ``line``, ``key``) for callers that want
    one line; :meth:`lines` lists up to :attr:`MAX_SHOWN` of them and a count line.
    """

    MAX_SHOWN = 20

    def __init__(self, errors: Sequence[InputError]):
        if not errors:
            raise ValueError("InputErrors needs at least one error")
        self.errors: tuple[InputError, ...] = tuple(errors)
        first = self.errors[0]
        super().__init__(first.message, file=first.file, line=first.line, key=first.key)

    @classmethod
    def of(cls, errors: Sequence[InputError]) -> InputError:
        """The single error itself, or all of them as one :class:`InputErrors`."""
        flat: list[InputError] = []
        for e in errors:
            flat.extend(e.errors if isinstance(e, InputErrors) else (e,))
        return flat[0] if len(flat) == 1 else cls(flat)

    def lines(self) -> list[str]:
        n = len(self.errors)
        out = [e.one_line() for e in self.errors[: self.MAX_SHOWN]]
        where = f"{self.file}: " if self.file is not None else ""
        shown = f" (first {self.MAX_SHOWN} shown)" if n > self.MAX_SHOWN else ""
        out.append(f"{where}{n} errors{shown}")
        return out


def sorted_errors(errors: Sequence[InputError]) -> list[InputError]:
    """``errors`` flattened and in file order (line, then key)."""
    flat: list[InputError] = []
    for e in errors:
        flat.extend(e.errors if isinstance(e, InputErrors) else (e,))
    return sorted(flat, key=lambda e: (e.line or 0, e.key or ""))


def raise_all(errors: Sequence[InputError]) -> None:
    """Raise the collected ``errors`` in file order (one, or all together); none: do nothing."""
    if errors:
        raise InputErrors.of(sorted_errors(errors))


class DomainError(IabError, ValueError):
    """A value the numeric core cannot use, raised without any file, line, key or option.

    The core knows no file keys: it raises this (or a subclass) with what is wrong; the boundary
    (``layout/``, ``cli/``) turns it into an :class:`InputError` naming where the value came from
    (``InputError(str(exc), file=..., line=..., key=...)``). Uncaught, it is bad input (exit 2).
    """

    exit_code = EXIT_INPUT


class RuntimeFault(IabError):
    """A fault at run time that is not the user's input: solver failure, I/O failure."""

    exit_code = EXIT_RUNTIME


class RigFault(IabError):
    """A rig fault; raised after all channels have been vented (exit code 3)."""

    exit_code = EXIT_RIG_FAULT


class RigError(RuntimeFault):
    """A failed exchange with the valve rig: the link, a frame, the protocol or the peer.

    Raised by ``iabcli.rig`` without file or option names; the runner vents the rig and turns it
    into a :class:`RigFault` (exit 3). Met before anything was sent it is a runtime failure.
    """
