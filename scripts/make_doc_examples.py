"""Regenerate (or check) the console examples in README.md and docs/*.md from real runs.

An example block in a Markdown file looks like this::

    <!-- example: iab analyze mechanisms/paper-8iab.yaml | keep 1-12,20- -->
    ```console
    $ iab analyze mechanisms/paper-8iab.yaml
    ...what the command printed...
    ```
    <!-- /example -->

The marker line holds one or more commands separated by `` ;; ``; after `` | `` come options:

- ``keep A-B,C-`` — the output lines to show (1-based, per command; omitted runs become ``...``);
- ``slow`` — the example takes long; the test suite skips it (``.ci/run`` checks every example);
- ``mask REGEX`` — replace matches (timings, paths of temporary folders) by ``…``.

Every command runs in a fresh temporary folder holding a link to the repository's ``mechanisms/``
(and ``tests/data``), so examples that write files write them there, never over tracked files.
``iab`` is run as ``python -m iabcli`` with the interpreter running this script.

Usage: ``python scripts/make_doc_examples.py`` rewrites the blocks; ``--check`` only compares and
exits 1 naming every stale block; ``--fast`` skips the ``slow`` examples.
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").rglob("*.md"))]
OPEN = re.compile(r"^<!-- example: (?P<spec>.*?) -->\s*$")
CLOSE = "<!-- /example -->"
LINK_DIRS = ("mechanisms", "tests")


@dataclass(frozen=True)
class Example:
    commands: tuple[str, ...]
    keep: str | None
    slow: bool
    mask: str | None


def parse_spec(spec: str) -> Example:
    cmd_part, _, opt_part = spec.partition(" | ")
    commands = tuple(c.strip() for c in cmd_part.split(";;") if c.strip())
    keep = mask = None
    slow = False
    for opt in (o.strip() for o in opt_part.split(" | ") if o.strip()):
        word, _, arg = opt.partition(" ")
        if word == "keep":
            keep = arg.strip()
        elif word == "slow":
            slow = True
        elif word == "mask":
            mask = arg.strip()
        else:
            raise SystemExit(f"unknown example option {word!r} in: {spec}")
    return Example(commands, keep, slow, mask)


def _ranges(keep: str, n: int) -> list[tuple[int, int]]:
    out = []
    for part in keep.split(","):
        a, _, b = part.partition("-")
        lo = int(a)
        hi = n if (b == "" and "-" in part) else int(b or a)
        out.append((lo, min(hi, n)))
    return out


def select(lines: list[str], keep: str | None) -> list[str]:
    if keep is None:
        return lines
    shown: list[str] = []
    last = 0
    for lo, hi in _ranges(keep, len(lines)):
        if lo > last + 1:
            shown.append("...")
        shown.extend(lines[lo - 1 : hi])
        last = hi
    if last < len(lines):
        shown.append("...")
    return shown


def run(command: str, workdir: Path, env: dict[str, str]) -> list[str]:
    argv = shlex.split(command)
    if argv[0] != "iab":
        raise SystemExit(f"examples run iab commands only, got: {command}")
    proc = subprocess.run(
        [sys.executable, "-m", "iabcli", *argv[1:]],
        cwd=workdir,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    text = proc.stdout + proc.stderr
    lines = [ln.rstrip() for ln in text.splitlines()]
    if proc.returncode not in (0, 1, 2, 3):
        raise SystemExit(f"{command}: crashed with exit {proc.returncode}:\n{text}")
    if proc.returncode:
        lines.append(f"[exit {proc.returncode}]")
    return lines


def render(example: Example, cache_dir: Path) -> list[str]:
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="100", IAB_CACHE_DIR=str(cache_dir))
    env.pop("IAB_DEBUG", None)
    body: list[str] = []
    with tempfile.TemporaryDirectory(prefix="iab-example-") as tmp:
        work = Path(tmp)
        for name in LINK_DIRS:
            (work / name).symlink_to(ROOT / name, target_is_directory=True)
        for command in example.commands:
            out = select(run(command, work, env), example.keep)
            if example.mask:
                out = [re.sub(example.mask, "…", ln) for ln in out]
            out = [ln.replace(tmp, "…") for ln in out]
            body.append(f"$ {command}")
            body.extend(out)
    return ["```console", *body, "```"]


def process(path: Path, *, check: bool, fast: bool, cache_dir: Path) -> list[str]:
    """Regenerate the blocks of ``path``; return the names of stale blocks."""
    lines = path.read_text(encoding="utf-8").splitlines()
    out: list[str] = []
    stale: list[str] = []
    i = 0
    while i < len(lines):
        m = OPEN.match(lines[i])
        out.append(lines[i])
        if not m:
            i += 1
            continue
        example = parse_spec(m.group("spec"))
        try:
            end = lines.index(CLOSE, i + 1)
        except ValueError:
            raise SystemExit(f"{path}:{i + 1}: example block has no {CLOSE}") from None
        old = lines[i + 1 : end]
        if fast and example.slow:
            new = old
        else:
            new = render(example, cache_dir)
            if new != old:
                stale.append(f"{path.relative_to(ROOT)}:{i + 1}: {example.commands[0]}")
                if check:
                    # CI shows what changed, so a timing-dependent line can be masked.
                    diff = difflib.unified_diff(old, new, "docs", "now", lineterm="", n=0)
                    print("\n".join(diff), file=sys.stderr)
        out.extend(new)
        out.append(CLOSE)
        i = end + 1
    if not check and stale:
        path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return stale


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare only; exit 1 if stale")
    ap.add_argument("--fast", action="store_true", help="skip examples marked slow")
    ap.add_argument("files", nargs="*", help="Markdown files (default: README.md and docs/)")
    args = ap.parse_args(argv)
    stale: list[str] = []
    with tempfile.TemporaryDirectory(prefix="iab-example-cache-") as cache:
        for name in args.files or FILES:
            stale += process(ROOT / name, check=args.check, fast=args.fast, cache_dir=Path(cache))
    for s in stale:
        print(("stale: " if args.check else "updated: ") + s)
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    raise SystemExit(main())
