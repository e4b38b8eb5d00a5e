"""The progress display of ``iab run-schedule``: rich, on stderr (imported only when running)."""

from __future__ import annotations

from typing import Any


class RunProgress:
    """rich progress on stderr (time, bar, status line from the runner)."""

    def __init__(self, total_s: float, enabled: bool, console: Any = None):
        self.progress: Any = None
        if enabled:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            cols = (
                TextColumn("{task.fields[t]}"),
                BarColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[status]}"),
            )
            self.progress = Progress(
                *cols, console=console or Console(stderr=True), auto_refresh=False
            )
            self.task = self.progress.add_task(
                "run", total=max(total_s, 1e-9), t="", status="handshake"
            )
            self.progress.start()

    def __call__(self, snap: dict[str, Any]) -> None:
        from ..rig.runner import progress_text

        if self.progress is not None:
            t = f"{snap['t_s']:7.2f}/{snap['total_s']:.2f} s"
            self.progress.update(self.task, completed=snap["t_s"], t=t, status=progress_text(snap))
            self.progress.refresh()

    def stop(self) -> None:
        if self.progress is not None:
            self.progress.stop()
