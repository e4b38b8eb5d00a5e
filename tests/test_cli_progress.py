"""``iabcli.cli.progress``: the one progress display (drawn on a console, silent when off)."""

from __future__ import annotations

import io

from rich.console import Console

from iabcli.cli.progress import ProgressDisplay


def _console(buf: io.StringIO) -> Console:
    return Console(file=buf, force_terminal=True, width=120)


def test_draws_one_task_per_label_with_its_fields():
    buf = io.StringIO()
    cols = ("{task.description:<10}", "bar", "count", "{task.fields[note]}")
    with ProgressDisplay(cols, enabled=True, auto_refresh=False, console=_console(buf)) as show:
        show.update("types", 3, 4, note="first")
        show.update("sizes", 1, 2, note="second")
        show.update("types", 4, 4, note="done")
    text = buf.getvalue()
    assert "types" in text and "sizes" in text
    assert "4/4" in text and "1/2" in text and "done" in text and "second" in text


def test_disabled_display_writes_nothing_and_stops_twice():
    buf = io.StringIO()
    show = ProgressDisplay(("bar",), enabled=False, console=_console(buf)).__enter__()
    show.update("x", 1, 2)
    show.stop()
    show.__exit__(None, None, None)
    assert buf.getvalue() == ""


def test_transient_display_is_removed_when_it_stops():
    buf = io.StringIO()
    with ProgressDisplay(
        ("{task.description}", "bar"), enabled=True, transient=True, console=_console(buf)
    ) as show:
        show.update("simulate", 0.5, 1.0)
    # the last frame is erased: the output ends with the cursor-up / erase-line sequence
    assert buf.getvalue().rstrip("\n").endswith("\x1b[2K")
