"""``iab analyze``: the grasp analysis of one layout, as a summary or JSON."""

from __future__ import annotations

from pathlib import Path

import typer

from ._app import app, print_json
from ._options_common import FORCE_OPTION

PSI_PA = 6894.757293168361


def run_analysis(layout: Path | None):
    """Load, build and analyse a layout (the bundled default when ``layout`` is None).

    Returns the loaded layout, the :class:`~iabcli.analysis.LayoutAnalysis` and its JSON record
    (what ``iab analyze --json`` prints and the report stores as ``metrics.json``)."""
    from ..analysis import analysis_record, analyze_mechanism
    from ..bundled import default_layout
    from ..layout import load_layout
    from ..layout.model import build_mechanism

    loaded = load_layout(layout if layout is not None else default_layout())
    result = analyze_mechanism(build_mechanism(loaded))
    record = analysis_record(result)
    record["layout_file"] = str(loaded.path)
    record["layout_sha256"] = loaded.sha256
    return loaded, result, record


@app.command()
def analyze(
    layout: Path | None = typer.Argument(
        None, help="layout YAML (default: the bundled paper-8iab.yaml)"
    ),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
) -> None:
    """Contacts, grasp matrix, force closure, operating point, manipulability, internal forces,
    wrench capacity and workspace of a layout."""
    _, _, record = run_analysis(layout)
    if json_out:
        print_json(record)
        return
    typer.echo(summary_text(record))


def _fmt(x, spec=".3g"):
    return "—" if x is None else format(x, spec)


def summary_text(rec: dict) -> str:
    """The human summary of an analysis record."""
    lines = [f"layout {rec['layout']!r} ({rec['layout_file']})", ""]
    lines.append(
        f"{'IAB':<14}{'valve':>5}  {'contact point (mm)':<28}{'normal':<26}{'standoff':>9}"
    )
    for c in rec["contacts"]:
        p = ", ".join(f"{1e3 * v:6.1f}" for v in c["point_m"])
        n = ", ".join(f"{v:6.3f}" for v in c["normal"])
        lines.append(f"{c['id']:<14}{c['valve']:>5}  {p:<28}{n:<26}{1e3 * c['standoff_m']:7.1f} mm")
    lines.append("")
    lines.append(
        f"grasp matrix: rank {rec['rank_G']}, null space dim {rec['null_space_dim']}, "
        f"classes: {', '.join(rec['grasp_classes']) or 'none'}"
    )
    if rec["unresisted_dofs"]:
        lines.append(f"  unresisted: {'; '.join(rec['unresisted_dofs'])}")
    lines.append(
        f"force closure: {'yes' if rec['force_closure'] else 'no'} "
        f"(margin {_fmt(rec['force_closure_margin'])})"
    )
    op = rec["operating_point"]
    lines.append("")
    if op["feasible"]:
        lines.append(
            f"operating point (holds the {rec['limits']['head_mass_kg']:g} kg head against gravity):"
        )
        for name, kpa in op["pressures_kpa"].items():
            lines.append(
                f"  {name:<14}{kpa:8.2f} kPa ({1e3 * kpa / PSI_PA:5.2f} psi)  "
                f"F_n {op['normal_forces_n'][name]:7.2f} N  cone {_fmt(op['cone_utilisation'][name], '.2f')}"
            )
    else:
        lines.append(f"operating point: INFEASIBLE — {op['reason']}")
    m = rec["manipulability"]
    lines.append("")
    if m is not None:
        lines.append("manipulability over the pressure ranges:")
        lines.append(
            "  translation semi-axes: "
            + ", ".join(f"{v:.3g}" for v in m["translational_semi_axes_mm"])
            + " mm"
        )
        lines.append(
            "  rotation semi-axes:    "
            + ", ".join(f"{v:.3g}" for v in m["rotational_semi_axes_deg"])
            + " deg"
        )
        lines.append(
            f"  Yoshikawa {_fmt(m['yoshikawa'])}, condition number {_fmt(m['condition_number'])}, "
            f"sigma_min {_fmt(m['sigma_min'])}"
        )
        if m["uncontrollable_dofs"]:
            lines.append("  not controllable: " + "; ".join(m["uncontrollable_dofs"]))
        else:
            lines.append("  all six DOFs controllable")
    i = rec["internal_forces"]
    if i is not None:
        lines.append(
            f"internal forces: null space dim {i['null_space_dim']}, controllable dim {i['controllable_dim']}, "
            f"squeeze {'feasible' if i['squeeze_feasible'] else 'infeasible'} "
            f"(margin {_fmt(i['squeeze_margin'])} N)"
        )
    w = rec["wrench_capacity"]
    lines.append(
        f"wrench capacity: worst force {w['worst_force'][0]} {_fmt(w['worst_force'][1])} N, "
        f"worst moment {w['worst_moment'][0]} {_fmt(w['worst_moment'][1])} N·m "
        f"(head weight {_fmt(w['head_weight_n'])} N)"
    )
    ws = rec["workspace"]
    if ws is not None:
        lines.append(
            f"workspace: required correction box {'fits' if ws['fits'] else 'does NOT fit'} "
            f"(scale {_fmt(ws['box_scale'])}"
            + (
                f"; limited by {', '.join(ws['limiting'])}"
                if ws["limiting"] and not ws["fits"]
                else ""
            )
            + ")"
        )
    return "\n".join(lines)


__all__ = ["analyze", "run_analysis", "summary_text"]


manipulability_app = typer.Typer(help="Manipulability of a layout.", no_args_is_help=True)
app.add_typer(manipulability_app, name="manipulability")


@manipulability_app.command("report")
def manipulability_report(
    layout: Path | None = typer.Argument(
        None, help="layout YAML (default: the bundled paper-8iab.yaml)"
    ),
    out: Path | None = typer.Option(
        None, "-o", "--out", help="output folder (default: reports/<layout name>/)"
    ),
    json_out: bool = typer.Option(False, "--json", help="print the metrics JSON on stdout"),
    force: bool = FORCE_OPTION,
) -> None:
    """Write a self-contained report (index.html, report.md, metrics.json, PNG figures)."""
    from ..layout.model import build_head
    from ..report.manipulability_report import build_report
    from ..report.writer import check_report_dir, write_report
    from ._app import to_json

    if out is not None:
        check_report_dir(out, force=force)  # refuse before the work, not after
    loaded, result, record = run_analysis(layout)
    metrics = to_json(record)
    report = build_report(result, record, build_head(loaded), metrics)
    out_dir = write_report(
        report, out if out is not None else Path("reports") / result.mechanism.name, force=force
    )
    if json_out:
        print_json(record)
    else:
        typer.echo(
            f"wrote {out_dir / 'index.html'}, report.md, metrics.json and "
            f"{sum(len(s.figures) for s in report.sections)} figures"
        )
