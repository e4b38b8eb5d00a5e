"""The one progress display of the CLI: a rich progress on stderr, as a context manager.

``iab synth`` (one bar per phase), ``iab schedule`` / ``iab simulate`` (one transient bar) and
``iab run-schedule`` (time, bar and the runner's status line) all show their progress through
:class:`ProgressDisplay`; rich is imported only when the display is enabled (``iab --help``
stays fast). A disabled display does nothing, so callers pass ``enabled=stderr is a terminal``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["ProgressDisplay"]

#: Column names understood by :class:`ProgressDisplay`; any other text is a rich
#: ``TextColumn`` format (``"{task.description}"``, ``"{task.fields[status]}"``, ``"ETA"``).
NAMED_COLUMNS = ("bar", "count", "elapsed", "remaining")


def _columns(spec: Sequence[str]) -> list[Any]:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    named = {
        "bar": BarColumn,
        "count": MofNCompleteColumn,
        "elapsed": TimeElapsedColumn,
        "remaining": TimeRemainingColumn,
    }
    return [named[c]() if c in named else TextColumn(c) for c in spec]


class ProgressDisplay:
    """A rich progress display on stderr with one task per label.

    Parameters
    ----------
    columns
        The columns, left to right: names of :data:`NAMED_COLUMNS` or rich text formats.
    enabled
        ``False``: every call is a no-op (no terminal, ``--quiet`` or ``--json``).
    transient
        Remove the display when it stops (else its last state stays on the terminal).
    auto_refresh
        ``False``: redraw only on :meth:`update` (a caller that updates at its own rate).
    console
        A rich console (tests); default: a console on stderr.

    Use as ``with ProgressDisplay(...) as show: show.update(label, done, total)``; stopping
    twice (:meth:`stop` and then ``__exit__``) is harmless.
    """

    def __init__(
        self,
        columns: Sequence[str],
        *,
        enabled: bool,
        transient: bool = False,
        auto_refresh: bool = True,
        console: Any = None,
    ) -> None:
        self.columns, self.enabled = tuple(columns), enabled
        self.transient, self.auto_refresh, self.console = transient, auto_refresh, console
        self._progress: Any = None
        self._tasks: dict[str, Any] = {}

    def __enter__(self) -> ProgressDisplay:
        if self.enabled and self._progress is None:
            from rich.console import Console
            from rich.progress import Progress

            self._progress = Progress(
                *_columns(self.columns),
                console=self.console or Console(stderr=True),
                transient=self.transient,
                auto_refresh=self.auto_refresh,
            )
            self._progress.start()
        return self

    def update(self, label: str, completed: float, total: float, **fields: Any) -> None:
        """Show ``completed`` of ``total`` on the task ``label`` (added on first use);
        ``fields`` fill the ``{task.fields[...]}`` columns."""
        if self._progress is None:
            return
        if label not in self._tasks:
            self._tasks[label] = self._progress.add_task(label, total=total, **fields)
        self._progress.update(self._tasks[label], completed=completed, total=total, **fields)
        if not self.auto_refresh:
            self._progress.refresh()

    def stop(self) -> None:
        """Stop the display (idempotent)."""
        if self._progress is not None:
            self._progress.stop()
            self._progress = None

    def __exit__(self, *exc: object) -> None:
        self.stop()
