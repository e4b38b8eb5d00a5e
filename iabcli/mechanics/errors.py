"""Errors of the mechanics core (no file, key or option names: the boundary attaches those).

- :class:`MechanicsError` -- base of every mechanics error; an :class:`~iabcli.errors.IabError`
  (so the CLI prints it as one line) and a ``ValueError`` (callers that guard numeric input with
  ``except ValueError`` keep working).
- :class:`InflationDomainError` -- a request outside a model's domain (a pressure above the
  limit point, a stretch below 1, a non-positive size); the boundary turns it into an
  :class:`~iabcli.errors.InputError` naming the option or key.
- :class:`SolverError` -- a solver did not converge for a request inside the domain (a runtime
  fault: one line, exit 1). Also a ``RuntimeError``, not a ``ValueError``, so input guards do
  not swallow it.
"""

from __future__ import annotations

from ..errors import EXIT_RUNTIME, IabError

__all__ = ["InflationDomainError", "MechanicsError", "SolverError"]


class MechanicsError(IabError, ValueError):
    """Base of the mechanics core's domain errors."""

    exit_code = EXIT_RUNTIME


class InflationDomainError(MechanicsError):
    """A request outside the inflation model's domain (see the raising method's docstring)."""


class SolverError(IabError, RuntimeError):
    """A mechanics solver failed to converge (a runtime fault, exit code 1)."""

    exit_code = EXIT_RUNTIME
