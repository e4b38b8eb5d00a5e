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
BOUNDARY_LAYERS = {"cache", "cli", "layout", "report", "rig", "workflow"}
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


# The file system: modules and calls that read, write or find files. The numeric core below
# FILE_FREE touches none of them (the actuator-table cache reaches it only as a store object
# installed by the boundary, iabcli/cache/); geometry/ reads head meshes and synthesis/ sizes
# its worker pool, so the check covers the packages that have no reason to.
FILE_FREE = ("mechanics", "grasp", "control", "mechanism.py", "analysis.py")
FILE_MODULES = {"os", "pathlib", "tempfile", "shutil", "zipfile", "glob", "platformdirs", "io"}
FILE_MODULES |= {"importlib.metadata", "importlib.resources", "pickle", "sqlite3"}
# methods that only ever touch files, and numpy's file functions (``np.load``, ``np.savez``)
FILE_METHODS = {"read_bytes", "read_text", "write_bytes", "write_text", "mkdir", "unlink"}
FILE_METHODS |= {"rmtree", "mkstemp", "fdopen", "iterdir", "glob"}
NUMPY_FILE_CALLS = {"load", "save", "savez", "savez_compressed", "loadtxt", "savetxt"}
NUMPY_FILE_CALLS |= {"genfromtxt", "fromfile", "memmap"}


def _file_system_uses(path: Path) -> list[str]:
    rel = path.relative_to(PACKAGE)
    bad = [
        f"{rel}:{line}: imports {name}"
        for line, name in _imports(path)
        if name in FILE_MODULES or name.split(".")[0] in FILE_MODULES - {"importlib"}
    ]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            owner = node.func.value
            on_numpy = isinstance(owner, ast.Name) and owner.id in ("np", "numpy")
            if node.func.attr in FILE_METHODS or (on_numpy and node.func.attr in NUMPY_FILE_CALLS):
                bad.append(f"{rel}:{node.lineno}: calls .{node.func.attr}()")
    return bad


@pytest.mark.parametrize(
    "path",
    [f for part in FILE_FREE for f in _modules(part)],
    ids=lambda p: str(p.relative_to(PACKAGE)),
)
def test_core_touches_no_file_system(path):
    assert _file_system_uses(path) == []


def _probe(relpath: str, text: str, check):
    """What ``check`` finds in a throw-away module ``relpath`` of the package holding ``text``
    (the checkers must be able to fail)."""
    fake = PACKAGE / relpath
    assert not fake.exists()
    fake.write_text(text, encoding="utf-8")
    try:
        return check(fake)
    finally:
        fake.unlink()


def test_the_file_system_check_catches_the_old_cache():
    text = "import os\nfrom pathlib import Path\nimport numpy as np\nnp.savez('x', a=1)\n"
    found = _probe("mechanics/_file_probe.py", text, _file_system_uses)
    assert found == [
        "mechanics/_file_probe.py:1: imports os",
        "mechanics/_file_probe.py:2: imports pathlib",
        "mechanics/_file_probe.py:4: calls .savez()",
    ]


def test_core_files_exist():
    # guards against the check passing vacuously after a rename
    assert len(_core_files()) > 20


@pytest.mark.parametrize("path", _core_files(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_core_imports_no_io_and_no_boundary_layer(path):
    assert _violations(path) == []


def test_the_check_catches_a_violation():
    # a core-like module that imports yaml and the CLI and prints
    text = "import yaml\nfrom ..cli import app\nfrom . import matrix\nprint('x')\n"
    found = _probe("grasp/_layering_probe.py", text, _violations)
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


# -- the CLI is a thin shell: modules <= 200 lines, command functions <= 60 lines --------------

CLI_DIR = PACKAGE / "cli"
MAX_CLI_MODULE_LINES = 200
MAX_COMMAND_LINES = 60


def _command_functions() -> list[tuple[str, int]]:
    """``(module::function, lines from def to its last line)`` of every function decorated
    ``@<typer app>.command(...)`` or ``@<typer app>.callback(...)`` in the CLI."""
    out = []
    for path in sorted(CLI_DIR.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for deco in node.decorator_list:
                func = deco.func if isinstance(deco, ast.Call) else deco
                if isinstance(func, ast.Attribute) and func.attr in ("command", "callback"):
                    assert node.end_lineno is not None
                    out.append((f"{path.name}::{node.name}", node.end_lineno - node.lineno + 1))
    return out


def test_the_size_check_sees_every_command():
    names = {name for name, _ in _command_functions()}
    # guards against the check passing vacuously (a decorator spelled another way)
    assert {"analyze.py::analyze", "synth.py::synth", "rig.py::serve"} <= names
    assert len(names) >= 12


@pytest.mark.parametrize(
    "name,lines",
    _command_functions(),
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_command_functions_are_short(name, lines):
    assert lines <= MAX_COMMAND_LINES, f"{name} is {lines} lines (at most {MAX_COMMAND_LINES})"


@pytest.mark.parametrize("path", sorted(CLI_DIR.glob("*.py")), ids=lambda p: p.name)
def test_cli_modules_are_short(path):
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_CLI_MODULE_LINES, f"cli/{path.name} is {lines} lines"
