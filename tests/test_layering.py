"""The layering rules of docs/architecture.md, checked on the import graph of the source (AST).

The numeric core does no I/O and imports neither the I/O libraries nor the boundary layers; every
package declares its public names in ``__all__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "iabcli"

CORE = ("geometry", "mechanics", "grasp", "synthesis", "control", "mechanism.py", "analysis.py")
# Libraries that do terminal, file-format, plotting or hardware I/O.
IO_LIBRARIES = {"typer", "click", "yaml", "matplotlib", "serial", "rich", "pint", "pydantic"}
# Layers above the core.
BOUNDARY_LAYERS = {"cli", "layout", "report", "rig"}
# Built-ins that do I/O.
IO_CALLS = {"open", "print", "input"}


def _modules(part: str) -> list[Path]:
    path = PACKAGE / part
    return [path] if path.is_file() else sorted(path.rglob("*.py"))


def _core_files() -> list[Path]:
    return [f for part in CORE for f in _modules(part)]


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every imported module of ``path`` as an absolute dotted name, with its line."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    package = list(rel.parts[:-1])  # a module and a package __init__ both live in their folder
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            out.append((node.lineno, name))
            # ``from . import layout`` names a sibling module through the alias
            if node.level and not node.module:
                out.extend((node.lineno, f"{name}.{alias.name}") for alias in node.names)
    return out


def _violations(path: Path) -> list[str]:
    bad = []
    for line, name in _imports(path):
        top = name.split(".")[0]
        if top in IO_LIBRARIES:
            bad.append(f"{path.relative_to(PACKAGE)}:{line}: imports {name}")
        parts = name.split(".")
        if parts[0] == "iabcli" and len(parts) > 1 and parts[1] in BOUNDARY_LAYERS:
            bad.append(f"{path.relative_to(PACKAGE)}:{line}: imports {name}")
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in IO_CALLS
        ):
            bad.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: calls {node.func.id}()")
    return bad


def test_core_files_exist():
    # guards against the check passing vacuously after a rename
    assert len(_core_files()) > 20


@pytest.mark.parametrize("path", _core_files(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_core_imports_no_io_and_no_boundary_layer(path):
    assert _violations(path) == []


def test_the_check_catches_a_violation(tmp_path):
    # the checker itself must be able to fail: a core-like module that imports yaml and the CLI
    fake = PACKAGE / "grasp" / "_layering_probe.py"
    assert not fake.exists()
    text = "import yaml\nfrom ..cli import app\nfrom . import matrix\nprint('x')\n"
    fake.write_text(text, encoding="utf-8")
    try:
        found = _violations(fake)
    finally:
        fake.unlink()
    assert found == [
        "grasp/_layering_probe.py:1: imports yaml",
        "grasp/_layering_probe.py:2: imports iabcli.cli",
        "grasp/_layering_probe.py:4: calls print()",
    ]


def _packages() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("__init__.py"))


@pytest.mark.parametrize(
    "init", _packages(), ids=lambda p: str(p.parent.relative_to(PACKAGE.parent))
)
def test_every_package_declares_all(init):
    tree = ast.parse(init.read_text(encoding="utf-8"))
    names = [
        t.id
        for node in tree.body
        if isinstance(node, (ast.Assign, ast.AnnAssign))
        for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
        if isinstance(t, ast.Name)
    ]
    assert "__all__" in names, f"{init.relative_to(PACKAGE.parent)} has no __all__"
