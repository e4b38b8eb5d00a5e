"""The README's quick start and .ci/run stay in step, and its examples stay loadable."""

from __future__ import annotations

import re

import yaml
from conftest import REPO


def _shell_blocks(text: str) -> list[str]:
    return re.findall(r"```sh\n(.*?)```", text, flags=re.S)


def test_quick_start_has_exactly_two_commands_and_ci_runs_the_second():
    readme = (REPO / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = [b.strip() for b in _shell_blocks(quick)]
    assert len(blocks) == 2
    assert blocks[0] == "pip install . && iab synth"
    ci = (REPO / ".ci" / "run").read_text()
    assert blocks[1] in ci.splitlines()


def test_readme_layout_example_matches_the_bundled_layout():
    readme = (REPO / "README.md").read_text()
    block = readme.split("A layout file:", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    example = yaml.safe_load(block.replace("  # ...\n", ""))
    bundled = yaml.safe_load((REPO / "mechanisms" / "paper-8iab.yaml").read_text())
    assert example["iabs"][0] == bundled["iabs"][0]
    assert example["head"] == bundled["head"]
    assert example["iab_types"]["dome-275"] == bundled["iab_types"]["dome-275"]
