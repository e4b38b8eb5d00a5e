"""The CLI's last line of defence (iabcli/cli/_app.py): every failure is one line with its exit
code, never a traceback; --version; one-line usage errors; shell completion offered."""

from __future__ import annotations

import re

import numpy as np
import pytest
import typer
from conftest import REPO
from typer.testing import CliRunner

from iabcli import __version__
from iabcli.cli import app
from iabcli.cli._app import IabGroup
from iabcli.errors import InputError, InputErrors, RigFault, RuntimeFault

runner = CliRunner()


def _app_raising(exc: BaseException) -> typer.Typer:
    """A two-command app on the real group class whose command raises ``exc``."""
    t = typer.Typer(cls=IabGroup, add_completion=False, pretty_exceptions_enable=False)

    @t.command()
    def boom() -> None:
        raise exc

    @t.command()
    def other() -> None:
        """Unused: makes ``boom`` a subcommand."""

    return t


def _solver_error():
    import cvxpy

    return cvxpy.error.SolverError("Solver 'CLARABEL' failed. Try another solver.")


def _arpack_error():
    from scipy.sparse.linalg import ArpackNoConvergence

    return ArpackNoConvergence("ARPACK error -1: No convergence", np.zeros(0), np.zeros((0, 0)))


def _scipy_error():
    from scipy.optimize import OptimizeWarning

    return OptimizeWarning("Covariance of the parameters could not be estimated")


CASES = [
    (
        _solver_error,
        1,
        "iab: the convex solver failed: Solver 'CLARABEL' failed. Try another solver.",
    ),
    (
        lambda: np.linalg.LinAlgError("Singular matrix"),
        1,
        "iab: a linear-algebra step failed: Singular matrix",
    ),
    (
        _arpack_error,
        1,
        "iab: an eigenvalue solver did not converge: ARPACK error -1: ARPACK error -1: No convergence",
    ),
    (
        _scipy_error,
        1,
        "iab: a numerical solver failed: Covariance of the parameters could not be estimated",
    ),
    (
        lambda: RuntimeError("collocation did not\nconverge"),
        1,
        "iab: a numerical step failed: collocation did not converge",
    ),
    (lambda: FloatingPointError("overflow"), 1, "iab: a numerical step failed: overflow"),
    (
        lambda: RecursionError("maximum recursion depth exceeded"),
        1,
        "iab: internal error: RecursionError: maximum recursion depth exceeded (set IAB_DEBUG=1 for the traceback)",
    ),
    (
        lambda: KeyError("x"),
        1,
        "iab: internal error: KeyError: 'x' (set IAB_DEBUG=1 for the traceback)",
    ),
    (MemoryError, 1, "iab: out of memory"),
    (lambda: RuntimeFault("the rig did not answer"), 1, "iab: the rig did not answer"),
    (lambda: RigFault("vented after a fault"), 3, "iab: vented after a fault"),
    (lambda: InputError("bad", file="f.yaml", line=3, key="k"), 2, "f.yaml:3: k: bad"),
]


@pytest.mark.parametrize(("make", "code", "line"), CASES, ids=[c[2][:40] for c in CASES])
def test_failure_is_one_line(make, code, line, monkeypatch):
    monkeypatch.delenv("IAB_DEBUG", raising=False)
    res = runner.invoke(_app_raising(make()), ["boom"])
    assert res.exit_code == code
    assert res.stderr == line + "\n"
    assert res.stdout == ""


def test_several_input_errors_are_listed_with_a_count():
    errors = [InputError(f"bad {i}", file="f.yaml", line=i, key=f"k{i}") for i in range(1, 26)]
    res = runner.invoke(_app_raising(InputErrors(errors)), ["boom"])
    assert res.exit_code == 2
    lines = res.stderr.splitlines()
    assert lines[:2] == ["f.yaml:1: k1: bad 1", "f.yaml:2: k2: bad 2"]
    assert len(lines) == 21
    assert lines[-1] == "f.yaml: 25 errors (first 20 shown)"


def test_debug_shows_the_traceback(monkeypatch):
    monkeypatch.setenv("IAB_DEBUG", "1")
    res = runner.invoke(_app_raising(KeyError("x")), ["boom"])
    assert isinstance(res.exception, KeyError)


def test_a_long_message_is_shortened():
    res = runner.invoke(_app_raising(RuntimeError("x" * 1000)), ["boom"])
    assert len(res.stderr.strip()) < 400 and res.stderr.strip().endswith("...")


def test_inflate_collocation_failure_is_one_line():
    """The issue's reproduction: the default 1 MPa ring on a very soft disc."""
    res = runner.invoke(
        app,
        [
            "inflate",
            "membrane",
            "--radius",
            "1",
            "--thickness",
            "0.01",
            "--c10",
            "0.5",
            "--pole-stretch",
            "1.2",
        ],
    )
    assert res.exit_code == 1, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert len(res.stderr.splitlines()) == 1
    assert res.stderr.startswith("iab: ")
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize(
    "failure", [_solver_error, lambda: np.linalg.LinAlgError("Singular matrix")]
)
def test_analyze_solver_failure_is_one_line(monkeypatch, failure):
    """A solver failing inside a real command (the build is skipped: only the mapping matters)."""
    import iabcli.analysis
    import iabcli.layout.model
    import iabcli.workflow.analyze  # imported before the patch: it binds the real function

    def fail(*args, **kwargs):
        raise failure()

    monkeypatch.setattr(iabcli.layout.model, "build_mechanism", lambda loaded: None)
    # patched where the command looks it up (and at its source); both restored after the test
    monkeypatch.setattr(iabcli.workflow.analyze, "analyze_mechanism", fail)
    monkeypatch.setattr(iabcli.analysis, "analyze_mechanism", fail)
    res = runner.invoke(app, ["analyze", "--json"])
    assert res.exit_code == 1
    assert len(res.stderr.splitlines()) == 1 and res.stderr.startswith("iab: ")
    assert res.stdout == ""


def test_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0
    assert res.stdout == f"iab {__version__}\n"
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", __version__)


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["--bogus"], "iab: No such option: --bogus (see 'iab --help')"),
        (["nosuch"], "iab: No such command 'nosuch'. (see 'iab --help')"),
        (["analyze", "--bogus"], "iab analyze: No such option: --bogus (see 'iab analyze --help')"),
        (["check"], "iab check: Missing argument 'files'. (see 'iab check --help')"),
        (
            ["run-schedule", "x.csv"],
            "iab run-schedule: Missing option '--layout'. (see 'iab run-schedule --help')",
        ),
        (
            ["inflate", "membrane", "--radius"],
            "iab inflate membrane: Option '--radius' requires an argument. (see 'iab inflate membrane --help')",
        ),
    ],
)
def test_usage_error_is_one_line(argv, line):
    res = runner.invoke(app, argv)
    assert res.exit_code == 2
    assert res.stderr == line + "\n"


@pytest.mark.parametrize("argv", [[], ["inflate"], ["manipulability"]])
def test_a_group_without_a_command_shows_its_help(argv):
    res = runner.invoke(app, argv)
    assert res.exit_code == 2  # click's convention for a missing command
    assert "Usage: iab" in res.output and "Commands:" in res.output


def test_shell_completion_is_offered():
    res = runner.invoke(app, ["--help"])
    assert "--install-completion" in res.stdout and "--show-completion" in res.stdout


@pytest.mark.parametrize(
    ("name", "text", "argv", "line"),
    [
        # a tensile curve with no stretch to speak of: the least-squares normal matrix is singular
        (
            "flat.csv",
            "stretch,nominal_stress_kpa\n1,0\n1.0000001,1e-300\n1.0000002,0\n",
            ["calibrate", "--tensile", "{file}", "--model", "neo-hookean"],
            "iab: a linear-algebra step failed: Singular matrix",
        ),
    ],
    ids=["tensile-fit-singular"],
)
def test_solvers_driven_to_failure_end_in_one_line(tmp_path, name, text, argv, line):
    """Real inputs that drive a solver to failure (no monkeypatching): one line, exit 1."""
    path = tmp_path / name
    path.write_text(text)
    res = runner.invoke(app, [a.replace("{file}", str(path)) for a in argv])
    assert res.exit_code == 1, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert len(res.stderr.splitlines()) == 1 and res.stderr.startswith(line), res.stderr
    assert res.stdout == ""


@pytest.mark.parametrize("command", ["check", "analyze"])
def test_a_file_name_with_a_newline_or_an_escape_is_one_line(tmp_path, command):
    """A newline or a terminal escape in a file name is shown escaped: still one plain line."""
    path = tmp_path / "bad\nname\x1b[31m.yaml"
    layout = (REPO / "mechanisms" / "paper-8iab.yaml").read_text()
    path.write_text(layout.replace("mass: 5 kg", "mass: 0 kg"))
    res = runner.invoke(app, [command, str(path)])
    assert res.exit_code == 2
    shown = str(path).replace("\n", "\\n").replace("\x1b", "\\x1b")
    assert (
        res.stderr == f"{shown}:9: head.mass: must be positive (got '0 kg', expected a mass > 0)\n"
    )
