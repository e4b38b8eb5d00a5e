"""``iab synth``: type, number and size synthesis of IAB layouts from a candidates file.

Loads and validates the candidates file, builds the synthesis problem, runs
:func:`iabcli.synthesis.synthesize` on the chosen executor with a progress bar on stderr, and
writes the report folder ``reports/synth-<name>/`` (HTML, Markdown, JSON, figures) with the
ranked layouts as YAML files that ``iab analyze`` loads unchanged.
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError, RuntimeFault
from ._app import app, print_json, to_json
from ._options_common import FORCE_OPTION

#: The columns of the synthesis progress: one line per phase, with its count and an ETA.
SYNTH_COLUMNS = ("{task.description:<26}", "bar", "count", "elapsed", "ETA", "remaining")


@app.command()
def synth(
    candidates: Path | None = typer.Argument(
        None, help="candidates file (.yaml); default: the bundled head-24 set"
    ),
    workers: int | None = typer.Option(
        None, "--workers", "-j", help="local worker processes (default: all cores; 1 = in-process)"
    ),
    dask: str | None = typer.Option(
        None, "--dask", help="run the chunks on the Dask scheduler at ADDRESS (tcp://HOST:PORT)"
    ),
    output: Path | None = typer.Option(
        None, "--output", "-o", help="report folder (default: reports/synth-<name>)"
    ),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
    seed: int = typer.Option(0, "--seed", help="seed of the size-synthesis optimiser"),
    size_top: int | None = typer.Option(
        None, "--size-top", help="size-synthesise the best N layouts (default: 3; 0 = none)"
    ),
    size_evaluations: int = typer.Option(
        400, "--size-evaluations", help="size-synthesis objective evaluations per start"
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
    force: bool = FORCE_OPTION,
) -> None:
    """Type, number and size synthesis of IAB layouts from candidate sites.

    Writes the report folder (index.html, report.md, metrics.json, figures) and the ranked
    layouts as YAML files (layouts/*.yaml) that `iab analyze` loads unchanged.
    """
    from ..workflow import synthesize_candidates
    from .progress import ProgressDisplay

    loaded = _checked_input(candidates, workers, size_top, size_evaluations, output, force)
    executor = _executor(workers, dask)
    try:
        with ProgressDisplay(SYNTH_COLUMNS, enabled=not quiet) as bar:
            run = synthesize_candidates(
                loaded,
                executor,
                lambda label, done, total: bar.update(label, done, max(total, 1)),
                3 if size_top is None else size_top,
                seed,
                output,
                size_evaluations=size_evaluations,
            )
    finally:
        executor.close()
    doc = _write_report(run, force)
    if json_out:
        print_json(doc)
        return
    _print_summary(run.result, doc, run.out_dir)


MAX_WORKERS = 256
MAX_EVALUATIONS = 100_000


def _checked_input(candidates, workers, size_top, size_evaluations, output, force):
    """The options checked and the candidates file read and validated: all before minutes of
    work, and before the progress display opens (a bad file is one line on stderr)."""
    from ..bundled import default_candidates
    from ..layout.candidates import load_candidates
    from ..report.writer import check_report_dir

    # bounded above too: -j 100000 would start a hundred thousand processes
    for value, most, option in (
        (workers, MAX_WORKERS, "--workers"),
        (size_evaluations, MAX_EVALUATIONS, "--size-evaluations"),
    ):
        if value is not None and value < 1:
            raise InputError(f"must be at least 1 (got {value})", key=option)
        if value is not None and value > most:
            raise InputError(f"must be at most {most:,} (got {value})", key=option)
    if size_top is not None and size_top < 0:
        raise InputError(f"must not be negative (got {size_top})", key="--size-top")
    if output is not None:
        check_report_dir(output, force=force)
    return load_candidates(candidates if candidates is not None else default_candidates())


def _executor(workers, dask):
    from ..synthesis import make_executor

    try:
        return make_executor(workers, dask)
    except ValueError as exc:  # an address dask cannot parse ('garbage', no port)
        raise InputError(f"{exc} (expected tcp://HOST:PORT)", key="--dask") from None
    except (OSError, TimeoutError, RuntimeError) as exc:
        raise RuntimeFault(f"cannot reach the Dask scheduler at {dask}: {exc}") from None


def _write_report(run, force: bool = False) -> dict:
    """Write the run's report folder; return its JSON record."""
    from ..report.synthesis_report import synthesis_report
    from ..report.writer import write_report

    doc = run.as_record()
    verts, faces = run.head_surface()
    extra = {rel: text.encode() for rel, text in run.layout_files}
    ids = list(run.result.problem.sites.ids)
    report = synthesis_report(
        run.result, ids, doc, verts, faces, extra, str(run.loaded.path), to_json(doc)
    )
    write_report(report, run.out_dir, force=force)
    return doc


def objective_text(objective: str, score: float) -> str:
    """The objective value in words (scores are larger-is-better; peak pressure is −Pa)."""
    from ..report.synthesis_report import objective_text as value

    return f"{objective.replace('_', ' ')} {value(objective, score)}"


def _print_summary(result, doc, out_dir) -> None:
    num = result.number
    echo = typer.echo
    echo(
        f"candidates {result.problem.name}: {result.problem.n} sites, objective "
        f"{result.problem.objective}; {doc['evaluated']} layouts evaluated in "
        f"{doc['elapsed_s']:.1f} s ({result.executor})"
    )
    echo(num.certificate.statement)
    for b in doc["best"]:
        m = b["metrics"]
        echo(
            f"  rank {b['rank']}: {', '.join(b['sites'])}  "
            f"{objective_text(result.problem.objective, m['score'])}, smallest semi-axes "
            f"{m['sigma_trans_mm']:.3g} mm / {m['sigma_rot_deg']:.3g} deg"
            f"  -> {b['file']}"
        )
    req = doc.get("requirements")
    if req is not None:
        echo("clinical requirements (box fraction, peak skin pressure, squeeze, sigma_min):")
        for d in req["designs"]:
            sig = "—" if d["sigma_min"] is None else f"{d['sigma_min']:.3g}"
            echo(
                f"  {d['label']:<14}{'pass' if d['meets_requirements'] else 'FAIL'}  box "
                f"{d['box_fraction']:.3g}, skin {d['peak_skin_pressure_kpa']:.3g} kPa, squeeze "
                f"{d['squeeze_ratio']:.3g} x, sigma_min {sig}"
            )
        for note in req["on_bounds"]:
            echo(f"  on a bound: {note}")
        echo(req["statement"])
    echo(f"report: {out_dir}/index.html")


__all__ = ["synth"]
