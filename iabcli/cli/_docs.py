"""Render every command's ``--help`` as Markdown: the source of docs/cli.md."""

from __future__ import annotations

import typer


def _walk(cmd, path: list[str], parent):
    ctx = cmd.context_class(
        cmd,
        info_name=path[-1],
        parent=parent,
        terminal_width=100,
        help_option_names=["-h", "--help"],
        max_content_width=100,
    )
    yield path, cmd, ctx
    if hasattr(cmd, "list_commands"):
        for name in cmd.list_commands(ctx):
            sub = cmd.get_command(ctx, name)
            if sub is not None and not getattr(sub, "hidden", False):
                yield from _walk(sub, [*path, name], ctx)


def cli_markdown(app: typer.Typer) -> str:
    """Markdown with the help text of ``iab`` and of every sub-command, in tree order."""
    root = typer.main.get_command(app)
    out = [
        "# `iab` command reference",
        "",
        "Generated from `--help` by `python scripts/make_cli_docs.py`; a test fails when it is stale.",
        "",
    ]
    for path, cmd, ctx in _walk(root, ["iab"], None):
        out.append(f"## `{' '.join(path)}`")
        out.append("")
        out.append("```text")
        out.append(cmd.get_help(ctx).rstrip())
        out.append("```")
        out.append("")
    return "\n".join(out)
