"""Errors of the mechanics core (no file, key or option names: the boundary attaches those).

- :class:`MechanicsError` -- base of every mechanics error; an :class:`~iabcli.errors.IabError`
  (so the CLI prints it as one line) and a ``ValueError`` (callers that guard numeric input with
  ``except ValueError`` keep working).
- :class:`InflationDomainError` -- a request outside a model's domain (a pressure above the
  limit point, a stretch below 1, a non-positive size); the boundary turns it into an
  :class:`~iabcli.errors.InputError` naming the option or key.
- :class:`CalibrationError` -- data or options a fit cannot use.
- :class:`SolverError` -- a solver did not converge for a request inside the domain (a runtime
  fault: one line, exit 1). Also a ``RuntimeError``, not a ``ValueError``, so input guards do
  not swallow it.
"""

from __future__ import annotations

from ..errors import EXIT_RUNTIME, IabError

__all__ = ["CalibrationError", "InflationDomainError", "MechanicsError", "SolverError"]


class MechanicsError(IabError, ValueError):
    """Base of the mechanics core's domain errors.

    Parameters
    ----------
    message
        What is wrong, in the core's words (no file, key or option names).
    quantity
        The request quantity at fault (``"pressure"``, ``"standoff"`` ...) when the raiser
        knows it, so the boundary can name the option or key that supplied it.
    """

    exit_code = EXIT_RUNTIME

    def __init__(self, message: str, *, quantity: str | None = None) -> None:
        super().__init__(message)
        self.quantity = quantity


class InflationDomainError(MechanicsError):
    """A request outside the inflation model's domain (see the raising method's docstring)."""


class CalibrationError(MechanicsError):
    """Data or options a fit cannot use (too few rows, unknown model, an unevaluable start)."""


class SolverError(IabError, RuntimeError):
    """A mechanics solver failed to converge (a runtime fault, exit code 1)."""

    exit_code = EXIT_RUNTIME
