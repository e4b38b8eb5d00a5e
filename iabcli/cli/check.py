"""``iab check`` and ``iab schema``: validate input files; print the JSON Schema."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError
from ._app import app, print_json
from ._failures import printable


@app.command()
def check(
    files: list[Path] = typer.Argument(
        ..., help="layout / candidates (.yaml), trajectory / schedule (.csv) files"
    ),
    layout: Path | None = typer.Option(None, "--layout", help="layout to check schedules against"),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
) -> None:
    """Validate input files exactly as the commands that read them would.

    Layouts, candidate sets, trajectories, schedules, bench and tensile CSVs (recognised from
    their content). Every problem is one line FILE:LINE: key: message on stderr; the exit code
    is 2 if any file is invalid.
    """
    from ..layout.files import check_file

    results, failed = [], False
    for path in files:
        try:
            res = check_file(path, layout_path=layout)
        except InputError as exc:
            failed = True
            lines = [printable(line) for line in exc.lines()]
            typer.echo("\n".join(lines), err=True)
            results.append(
                {"file": str(path), "ok": False, "error": exc.one_line(), "errors": lines}
            )
            continue
        results.append(res.as_record())
        if not json_out:
            typer.echo(printable(f"{path}: ok ({res.summary})"))
    if json_out:
        print_json(results)
    if failed:
        raise typer.Exit(2)


@app.command()
def schema(
    kind: str = typer.Argument("layout", help="layout or candidates"),
) -> None:
    """Print the JSON Schema of a file kind (for editors that validate YAML)."""
    if kind == "layout":
        from ..layout.schema import layout_json_schema

        print_json(layout_json_schema())
    elif kind == "candidates":
        from ..layout.candidates import candidates_json_schema

        print_json(candidates_json_schema())
    else:
        raise InputError(f"unknown schema {kind!r} (expected layout or candidates)", key="KIND")
