"""Regenerate docs/cli.md from the commands' --help. Run: python scripts/make_cli_docs.py"""

from pathlib import Path

from iabcli.cli import app
from iabcli.cli._docs import cli_markdown

if __name__ == "__main__":
    path = Path(__file__).resolve().parent.parent / "docs" / "cli.md"
    path.write_text(cli_markdown(app))
    print(f"wrote {path}")
