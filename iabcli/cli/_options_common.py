"""Option definitions shared by several commands (declare once, reuse as a default)."""

from __future__ import annotations

import typer

__all__ = ["FORCE_OPTION"]

#: ``--force`` for commands that write a report folder: lets the report be written into an
#: existing folder that is not an ``iab`` report. Only the report's own files are added or
#: replaced; nothing else in the folder is removed.
FORCE_OPTION = typer.Option(
    False,
    "--force",
    help="write the report into an existing folder that iab did not create "
    "(only the report's files are added or replaced; nothing else is removed)",
)
