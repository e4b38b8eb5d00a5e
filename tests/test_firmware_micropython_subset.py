"""The firmware's board code stays in the subset of Python that MicroPython runs.

Two independent checks: (1) an AST check of every file that goes onto the board against an
allow-list of modules and a deny-list of constructs, names and methods MicroPython lacks; (2) the
modules import under CPython while ``builtins.__import__`` refuses, for any importer inside the
firmware, every module outside the allow-list (so a lazy ``import re`` would fail here too)."""

import ast
import builtins
import importlib
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
FW = REPO / "firmware"
sys.path.append(str(FW))

BOARD_FILES = sorted((FW / "iabfw").glob("*.py")) + [
    FW / n for n in ("config.py", "boot.py", "main.py")
]

# modules MicroPython (rp2, esp32) provides, plus micropython-lib's usb-device-cdc
ALLOWED_MODULES = {
    "binascii", "hashlib", "os", "time", "struct", "errno", "gc", "sys", "select",
    "machine", "micropython", "usb.device", "usb.device.cdc", "config", "iabfw",
}  # fmt: skip
# CPython-only stdlib modules a port of this code could be tempted by
FORBIDDEN_MODULES = {
    "typing", "dataclasses", "enum", "abc", "asyncio", "re", "hmac", "secrets", "pathlib",
    "functools", "itertools", "contextlib", "collections", "threading", "__future__", "math",
}  # fmt: skip
MISSING_METHODS = {
    "removeprefix", "removesuffix", "casefold", "format_map", "zfill", "expandtabs", "ljust",
    "rjust", "center", "swapcase", "title", "istitle", "isidentifier", "isprintable",
    "maketrans", "translate", "fromhex", "hex", "to_bytes_signed", "bit_count", "copy",
}  # fmt: skip
MISSING_BUILTINS = {"breakpoint", "vars", "ascii", "aiter", "anext", "frozenset", "memoryview"}
SUPPORTED_DECORATORS = {"property", "staticmethod", "classmethod"}
FORBIDDEN_NODES = {
    ast.JoinedStr: "f-string (port-dependent in MicroPython; use % formatting)",
    ast.NamedExpr: "walrus operator",
    ast.Match: "match statement",
    ast.AsyncFunctionDef: "async def",
    ast.Await: "await",
    ast.TryStar: "except*",
    ast.AnnAssign: "variable annotation",
}


def _module_allowed(name):
    return any(name == m or name.startswith(m + ".") for m in ALLOWED_MODULES)


def violations(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        where = f"{path.relative_to(REPO)}:{getattr(node, 'lineno', 0)}"
        for kind, what in FORBIDDEN_NODES.items():
            if isinstance(node, kind):
                out.append(f"{where}: {what}")
        if isinstance(node, ast.Import):
            for a in node.names:
                if not _module_allowed(a.name):
                    out.append(f"{where}: import {a.name}")
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and not _module_allowed(node.module or ""):
                out.append(f"{where}: from {node.module} import")
        elif isinstance(node, (ast.FunctionDef, ast.Lambda)):
            args = node.args
            if any(a.annotation for a in args.args + args.kwonlyargs + args.posonlyargs):
                out.append(f"{where}: annotated argument")
            if isinstance(node, ast.FunctionDef):
                if node.returns is not None:
                    out.append(f"{where}: return annotation")
                for dec in node.decorator_list:
                    if not (isinstance(dec, ast.Name) and dec.id in SUPPORTED_DECORATORS):
                        out.append(f"{where}: decorator")
            if args.posonlyargs:
                out.append(f"{where}: positional-only arguments")
        elif isinstance(node, ast.ClassDef) and node.decorator_list:
            out.append(f"{where}: class decorator (dataclass?)")
        elif isinstance(node, ast.Attribute) and node.attr in MISSING_METHODS:
            out.append(f"{where}: .{node.attr} (not in MicroPython)")
        elif isinstance(node, ast.Name) and node.id in MISSING_BUILTINS:
            out.append(f"{where}: builtin {node.id} (not in MicroPython)")
    return out


@pytest.mark.parametrize("path", BOARD_FILES, ids=lambda p: p.name)
def test_board_file_uses_only_the_micropython_subset(path):
    assert violations(path) == []


def test_the_checker_catches_what_it_claims(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import re\nfrom dataclasses import dataclass\nfrom typing import Any\nimport enum\n"
        "x = f'{1=}'\nif (y := 1):\n    pass\nmatch x:\n    case 1:\n        pass\n"
        "@dataclass\nclass A:\n    a: int = 1\n"
        "@functools.cache\ndef f(a: int) -> int:\n    return 'x'.removeprefix('a')\n"
        "async def g():\n    await g()\nvars()\n"
    )
    rel = bad.relative_to(tmp_path)
    globals()["REPO"], old = tmp_path, REPO
    try:
        found = violations(tmp_path / rel)
    finally:
        globals()["REPO"] = old
    text = "\n".join(found)
    for needle in (
        "import re", "from dataclasses", "from typing", "import enum", "f-string", "walrus",
        "match statement", "class decorator", "variable annotation", "annotated argument",
        "return annotation", ".removeprefix", "async def", "await", "builtin vars", "decorator",
    ):  # fmt: skip
        assert needle in text, needle


def test_forbidden_and_allowed_lists_do_not_overlap():
    assert not FORBIDDEN_MODULES & ALLOWED_MODULES


def test_firmware_modules_import_with_only_allowed_modules(monkeypatch):
    """Import every iabfw module afresh while imports from the firmware outside the
    allow-list raise ImportError (``micropython`` and ``machine`` are absent on CPython:
    the firmware must cope with ``micropython`` missing and import ``machine`` lazily)."""
    real_import = builtins.__import__
    refused = []

    def guarded(name, globals=None, locals=None, fromlist=(), level=0):
        importer = (globals or {}).get("__name__", "")
        if importer.startswith("iabfw") and level == 0 and name not in ("iabfw",):
            top = name.split(".")[0]
            if not _module_allowed(name) or top in FORBIDDEN_MODULES:
                refused.append((importer, name))
                raise ImportError(f"{name} is not available on MicroPython")
        return real_import(name, globals, locals, fromlist, level)

    for mod in [m for m in sys.modules if m == "iabfw" or m.startswith("iabfw.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setattr(builtins, "__import__", guarded)
    names = ["iabfw"] + [f"iabfw.{p.stem}" for p in sorted((FW / "iabfw").glob("*.py"))]
    names.remove("iabfw.__init__")
    for name in names:
        importlib.import_module(name)
    monkeypatch.setattr(builtins, "__import__", real_import)
    assert refused == []
    # the clock shim works without MicroPython's time.ticks_*
    from iabfw import compat

    assert compat.ON_BOARD is False and 0 <= compat.ticks_ms() <= compat.TICKS_MAX
    assert compat.ticks_diff(compat.ticks_add(compat.TICKS_MAX, 5), compat.TICKS_MAX) == 5
    assert compat.ticks_diff(3, compat.TICKS_MAX) == 4
    assert len(compat.urandom(16)) == 16


@pytest.mark.parametrize("path", BOARD_FILES, ids=lambda p: p.name)
def test_board_file_compiles_with_micropythons_own_compiler(path, tmp_path):
    """mpy-cross is MicroPython's compiler (the one that builds frozen modules): a construct
    MicroPython's grammar lacks is a SyntaxError here, whatever CPython accepts."""
    import subprocess

    pytest.importorskip("mpy_cross")
    out = tmp_path / (path.stem + ".mpy")
    run = subprocess.run(
        [sys.executable, "-m", "mpy_cross", "-o", str(out), str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert out.read_bytes()[:1] == b"M"  # an .mpy file's magic byte


def test_micropythons_compiler_rejects_what_it_lacks(tmp_path):
    import subprocess

    pytest.importorskip("mpy_cross")
    bad = tmp_path / "bad.py"
    bad.write_text("match 1:\n    case 1:\n        pass\n")
    run = subprocess.run(
        [sys.executable, "-m", "mpy_cross", "-o", str(tmp_path / "b.mpy"), str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode != 0 and "SyntaxError" in run.stderr
