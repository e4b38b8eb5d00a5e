"""docs/cli.md is generated from --help and must not go stale."""

from conftest import REPO

from iabcli.cli import app
from iabcli.cli._docs import cli_markdown


def test_cli_md_is_current():
    expected = cli_markdown(app)
    actual = (REPO / "docs" / "cli.md").read_text()
    assert actual == expected, "docs/cli.md is stale: run python scripts/make_cli_docs.py"


def test_every_command_documented():
    text = cli_markdown(app)
    for name in ("check", "schema"):
        assert f"## `iab {name}`" in text
