"""The progress display of ``iab run-schedule`` (imported only when running): the run's time,
a bar, the elapsed time and the runner's status line, on the CLI's one
:class:`~.progress.ProgressDisplay`."""

from __future__ import annotations

from typing import Any

from .progress import ProgressDisplay

__all__ = ["RunProgress"]

COLUMNS = ("{task.fields[t]}", "bar", "elapsed", "{task.fields[status]}")


class RunProgress:
    """The runner's ``progress(snapshot)`` callback, drawn on stderr; :meth:`stop` ends it."""

    def __init__(self, total_s: float, enabled: bool, console: Any = None):
        self.total_s = max(total_s, 1e-9)
        self.display = ProgressDisplay(
            COLUMNS, enabled=enabled, auto_refresh=False, console=console
        ).__enter__()
        self.display.update("run", 0.0, self.total_s, t="", status="handshake")

    def __call__(self, snap: dict[str, Any]) -> None:
        from ..rig.runner import progress_text

        t = f"{snap['t_s']:7.2f}/{snap['total_s']:.2f} s"
        self.display.update("run", snap["t_s"], self.total_s, t=t, status=progress_text(snap))

    def stop(self) -> None:
        self.display.stop()
